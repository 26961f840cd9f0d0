"""The deck's inner-state files of one run: ``inner.txt`` (fix ave/time) and ``inner_depth.txt`` (fix ave/spatial).

Both are written by the block ``inner`` of templates/decks/base.liggghts.j2 (docs/run-json.md), one row (or one block
of depth bins) every ``inner_sample_steps`` steps, each the mean of ``inner_sample_steps / inner_every_steps``
samples ``inner_every_steps`` apart (:func:`postprocess.basal.sample_times_s` gives their mid-times). A last row or block cut short (a run
killed while writing) is left out; anything else that is not what the deck writes raises
:class:`~campaign.errors.ReadError` naming the file and the line.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from campaign.errors import ReadError

#: The columns of inner.txt, as its header (the deck's ``title2``) names them: per half (x < x_c, x >= x_c) the
#: floor's force F_x, F_z (N), the mass (kg), the momentum relative to the tray (kg m/s) and the contact force from
#: outside the half (N); in the core (|x - x_c| < W/4) the sums of -S_xx and -S_zz (N m, stress/atom pair), of
#: z F_z of the floor (N m) and of m z (kg m); m z in the centre band (|x - x_c| < W/16); of the grains touching
#: the floor the mass, momentum and m (v_x - r omega_y); then x_c and W (m).
INNER_COLUMNS = ("TimeStep", "floor_fx_left", "floor_fz_left", "mass_left", "momentum_left", "cross_fx_left",
                 "floor_fx_right", "floor_fz_right", "mass_right", "momentum_right", "cross_fx_right", "core_sxx",
                 "core_szz", "core_floor_zfz", "core_mz", "centre_mz", "base_mass", "base_momentum", "base_slip",
                 "centre_x", "width")
#: The values of inner_depth.txt after ``Bin Coord Ncount``: per-grain means over each depth bin of the core's mass,
#: momentum, -S_xx, -S_zz and z F_z of the floor (grains outside the core count as zeros).
DEPTH_COLUMNS = ("v_inner_core_m", "v_inner_core_p", "v_inner_core_sxx", "v_inner_core_szz", "v_inner_core_wz")

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class InnerSeries:
    """inner.txt: the step each row ends on and its columns (:data:`INNER_COLUMNS` after ``TimeStep``)."""

    step: NDArray[np.int64]
    columns: dict[str, FloatArray]

    def __getitem__(self, name: str) -> FloatArray:
        return self.columns[name]


@dataclass(frozen=True)
class DepthSeries:
    """inner_depth.txt: per row the step, per depth bin its centre ``z_m`` and the grains it held (mean over the
    samples), and the bin sums (per-grain mean times count) of :data:`DEPTH_COLUMNS`, shape (rows, bins, 5)."""

    step: NDArray[np.int64]
    z_m: FloatArray
    count: FloatArray
    sums: FloatArray


def _lines(path: Path) -> list[str]:
    try:
        return Path(path).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ReadError(f"{path}: cannot be read ({exc}); run the run again (campaign run DIR --rerun RUN_ID)") from exc


def _numbers(words: list[str]) -> list[float] | None:
    try:
        values = [float(w) for w in words]
    except ValueError:
        return None
    return values if all(math.isfinite(v) for v in values) else None


def read_inner_series(path: Path) -> InnerSeries:
    """Read inner.txt (module docstring)."""
    lines = _lines(path)
    header = [line[1:].split() for line in lines if line.startswith("#")]
    if not header or tuple(header[-1]) != INNER_COLUMNS:
        raise ReadError(f"{path}: the header {' '.join(header[-1]) if header else '(none)'!r} is not "
                        f"{' '.join(INNER_COLUMNS)!r}: not the inner state of a campaign deck")
    data = [(number, line) for number, line in enumerate(lines, start=1) if line.strip() and not line.startswith("#")]
    rows: list[list[float]] = []
    for position, (number, line) in enumerate(data):
        values = _numbers(line.split())
        if values is None or len(values) != len(INNER_COLUMNS):
            if position == len(data) - 1 and (values is None or len(values) < len(INNER_COLUMNS)):
                break  # the last line, cut short
            raise ReadError(f"{path} line {number}: {line[:80]!r} is not {len(INNER_COLUMNS)} finite numbers; the "
                            f"file is damaged: run the run again (campaign run DIR --rerun RUN_ID)")
        rows.append(values)
    table = np.array(rows, dtype=float).reshape(-1, len(INNER_COLUMNS))
    return InnerSeries(table[:, 0].astype(np.int64),
                       {name: table[:, k] for k, name in enumerate(INNER_COLUMNS) if k > 0})


def read_depth_series(path: Path) -> DepthSeries:
    """Read inner_depth.txt (module docstring). The box's top is shrink-wrapped, so the number of bins may change
    from row to row: every row keeps the bins of the row with the fewest (the upper ones are empty)."""
    lines = _lines(path)
    header = [line[1:].split() for line in lines if line.startswith("#")]
    expected = ("Bin", "Coord", "Ncount", *DEPTH_COLUMNS)
    if not header or tuple(header[-1]) != expected:
        raise ReadError(f"{path}: the header {' '.join(header[-1]) if header else '(none)'!r} is not "
                        f"{' '.join(expected)!r}: not the depth bins of a campaign deck")
    data = [(number, line) for number, line in enumerate(lines, start=1) if line.strip() and not line.startswith("#")]
    steps: list[int] = []
    blocks: list[NDArray[np.float64]] = []
    position = 0
    while position < len(data):
        number, line = data[position]
        head = _numbers(line.split())
        if head is None or len(head) != 2 or not all(float(v).is_integer() and v >= 0 for v in head):
            raise ReadError(f"{path} line {number}: {line[:80]!r} is not 'step bins'; the file is damaged: run the "
                            f"run again (campaign run DIR --rerun RUN_ID)")
        n_bins = int(head[1])
        body = data[position + 1:position + 1 + n_bins]
        values = [_numbers(text.split()) for _, text in body]
        whole = len(body) == n_bins and all(v is not None and len(v) == len(expected) for v in values)
        if not whole:
            if position + 1 + n_bins >= len(data):
                break  # the last block, cut short
            raise ReadError(f"{path} line {number}: the block of {n_bins} bins is damaged; run the run again "
                            f"(campaign run DIR --rerun RUN_ID)")
        steps.append(int(head[0]))
        blocks.append(np.array(values, dtype=float))
        position += 1 + n_bins
    if not blocks:
        return DepthSeries(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros((0, 0)), np.zeros((0, 0, 5)))
    n_bins = min(len(b) for b in blocks)
    table = np.stack([b[:n_bins] for b in blocks])
    count = table[:, :, 2]
    return DepthSeries(np.array(steps, dtype=np.int64), table[0, :, 1], count, table[:, :, 3:] * count[:, :, None])

