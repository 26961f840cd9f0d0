"""What a frame of a run must be before it is measured: grains LIGGGHTS can have written, and the run's own frames.

Every check raises :class:`DamagedDump` naming the file, the step, the value and what to do; the pipeline
then flags the run ``damaged_dump`` and fits none of its frames.

* :func:`check_grains` (any dump): finite positions, a positive radius, among the run's planned sizes
  (run.json ``derived.grain_diameters_m``; a clump run's spheres are ``2 derived.sphere_radius_over_diameter``
  times them: :func:`planned_sphere_diameters`), inside the simulation box (``derived.domain_m``), and no two
  grains in one place; :func:`check_clump_shares` a clump sphere's share of its clump's volume.
* :class:`RunFrames` (a campaign run's dumps, against its run.json): the step in the file name is the step in
  the file, on the run's dump cadence (every ``derived.dump_every_steps`` from ``derived.shake_start_step`` to
  ``derived.n_steps``) and after the previous frame; every frame holds the grains of the run's first frame (the
  same count, the same ids, each once), and the first frame holds the grains run.json planned (``n_particles``,
  within :data:`GRAIN_COUNT_TOLERANCE`; for clumps ``n_particles`` counts the spheres LIGGGHTS integrates, each
  atom of the dump, and a frame holds whole clumps: a multiple of ``derived.spheres_per_grain``). A done run keeps every grain (a lost grain fails the run), so a
  frame with fewer or other grains was damaged, cut or copied from another run after the run.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from campaign.errors import ReadError
from campaign.running.verdict import GRAINS_SHORT_TOLERANCE
from postprocess.readers.base import step_in_name

#: radii are written with 6 significant digits: a planned size matches within this (relative)
RADIUS_TOLERANCE = 1e-3
#: the first frame's grains may differ from run.json's n_particles by this share (rounding gives ~0.5%)
GRAIN_COUNT_TOLERANCE = GRAINS_SHORT_TOLERANCE
#: two grain centres closer than this share of the smallest radius (an overlap of 3/4 of a grain) are one place
SAME_PLACE_RADII = 0.25
AGAIN = "the dump is damaged: run the run again (campaign run DIR --rerun RUN_ID) or restore the file"


class DamagedDump(ReadError):
    """A dump that LIGGGHTS cannot have written (a non-finite number, a grain outside the box, a step twice, a frame
    whose grains are not the run's)."""


def number(value: Any) -> str:
    """A number as a message shows it: ``nan``, ``1.5``, ``0.00012`` (never ``np.float64(nan)``)."""
    return f"{float(value):.6g}"


def _first(bad: np.ndarray) -> int:
    return int(np.flatnonzero(bad)[0])


def planned_sphere_diameters(derived: Mapping[str, Any]) -> list[float] | None:
    """The diameters (m) of the spheres a run's dumps hold, from run.json's ``derived`` block: its planned grain
    sizes ``grain_diameters_m`` (volume-equivalent), each times ``2 sphere_radius_over_diameter`` (1 for spheres,
    less for a clump's overlapping spheres; missing in an older plan: spheres). None when they are not known."""
    sizes = derived.get("grain_diameters_m")
    ratio = derived.get("sphere_radius_over_diameter", 0.5)
    if not (isinstance(sizes, list) and sizes and isinstance(ratio, (int, float)) and not isinstance(ratio, bool)
            and 0.0 < ratio <= 0.5):
        return None
    return [2.0 * float(ratio) * float(d) for d in sizes]


#: where the planned sizes come from, as a message names them (spheres; a clump's spheres)
SIZES_SOURCE = "run.json derived.grain_diameters_m"
CLUMP_SIZES_SOURCE = "run.json derived.grain_diameters_m times 2 sphere_radius_over_diameter: a clump's spheres"


def check_grains(frame_path: Path, step: int, columns: dict[str, np.ndarray], domain_m: Mapping[str, float] | None,
                 diameter_m: float, diameters_m: list[float] | None = None, sizes_source: str = SIZES_SOURCE) -> None:
    """Raise :class:`DamagedDump` unless every grain has finite ``x, z`` (and ``y`` if given) and a positive radius,
    one of the planned ``diameters_m`` (the spheres' of :func:`planned_sphere_diameters`, named in messages as
    ``sizes_source``) when known, inside the simulation box of run.json (``derived.domain_m``) within one grain
    diameter, and no two grains share a place.

    LIGGGHTS writes neither NaN nor a grain beyond a fixed boundary (it drops a grain that leaves one, and the
    run then fails as grains_lost), nor a grain of a size it was not given: one grain 1 m away would make W ten
    times larger, and one of radius 1 cm would stop the binning of h(x).
    """
    where = f"dump {frame_path} step {step}"
    for name, values in columns.items():
        bad = ~np.isfinite(values) if name != "radius" else ~(np.isfinite(values) & (values > 0))
        if bad.any():
            first = _first(bad)
            raise DamagedDump(f"{where}: {int(bad.sum())} grain(s) with {name} = {number(values[first])} (first at "
                              f"atom line {first + 1}); LIGGGHTS never writes that for a grain it integrates: {AGAIN}")
    radius = columns["radius"]
    if diameters_m:
        low, high = min(diameters_m) / 2.0, max(diameters_m) / 2.0
        bad = (radius < low * (1.0 - RADIUS_TOLERANCE)) | (radius > high * (1.0 + RADIUS_TOLERANCE))
        if bad.any():
            first = _first(bad)
            raise DamagedDump(f"{where}: {int(bad.sum())} grain(s) with radius = {number(radius[first])} m (first at "
                              f"atom line {first + 1}), not one of the run's sizes: radii {number(low)} to "
                              f"{number(high)} m ({sizes_source}); LIGGGHTS only inserts the "
                              f"sizes it was given: {AGAIN}")
    if domain_m:
        for name, lo, hi in (("x", "xlo", "xhi"), ("z", "zlo", None)):
            values = columns[name]
            low = float(domain_m[lo]) - diameter_m
            high = float(domain_m[hi]) + diameter_m if hi else math.inf
            out = (values < low) | (values > high)
            if out.any():
                first = _first(out)
                span = f"{name} from {low:.4g} to {high:.4g} m" if hi else f"{name} above {low:.4g} m"
                raise DamagedDump(f"{where}: {int(out.sum())} grain(s) outside the simulation box (first: {name} = "
                                  f"{values[first]:.6g} m at atom line {first + 1}; the box holds {span}, run.json "
                                  f"derived.domain_m); LIGGGHTS drops a grain that leaves it: {AGAIN}")
    _check_places(where, columns, float(radius.min()) if radius.size else 0.0)


def check_clump_shares(frame_path: Path, step: int, share_radius_m: np.ndarray) -> None:
    """Raise :class:`DamagedDump` unless every clump sphere's share of its clump (the radius of its share of the
    volume, from the dump's ``mass`` and ``f_volumeweight_ms``) is a finite positive number, as fix multisphere
    writes it."""
    bad = ~(np.isfinite(share_radius_m) & (share_radius_m > 0))
    if bad.any():
        first = _first(bad)
        raise DamagedDump(f"dump {frame_path} step {step}: {int(bad.sum())} clump sphere(s) whose mass x "
                          f"f_volumeweight_ms is not a positive volume (first at atom line {first + 1}); fix "
                          f"multisphere writes each clump's mass and each sphere's share of it: {AGAIN}")


def _check_places(where: str, columns: dict[str, np.ndarray], smallest_radius_m: float) -> None:
    """Refuse grains whose centres coincide (within :data:`SAME_PLACE_RADII` of the smallest radius)."""
    axes = [columns[a] for a in ("x", "y", "z") if a in columns]
    if columns["x"].size < 2 or smallest_radius_m <= 0:
        return
    cell = SAME_PLACE_RADII * smallest_radius_m
    places = np.floor(np.column_stack(axes) / cell).astype(np.int64)
    order = np.lexsort(places.T[::-1])
    same = np.all(places[order][1:] == places[order][:-1], axis=1)
    if same.any():
        first = int(order[1:][same][0])
        where_words = ", ".join(f"{a} = {number(columns[a][first])}" for a in ("x", "y", "z") if a in columns)
        raise DamagedDump(f"{where}: {int(same.sum())} grain(s) in the place of another (first at atom line "
                          f"{first + 1}: {where_words} m); grains LIGGGHTS integrates never overlap by three "
                          f"quarters of a grain, so these were written over: {AGAIN}")


@dataclass(frozen=True)
class RunExpectation:
    """What run.json says a run's frames hold: the planned grain count and the steps dumped."""

    n_particles: int | None = None
    first_step: int | None = None
    every_steps: int | None = None
    last_step: int | None = None
    #: whether each file is one frame with its step in the name (LIGGGHTS' ``dump ... dump.*.txt``)
    steps_in_names: bool = True
    #: atoms per grain: 1 for spheres, the spheres of a clump (``n_particles`` then counts spheres)
    spheres_per_grain: int = 1

    @classmethod
    def from_derived(cls, derived: Mapping[str, Any]) -> "RunExpectation":
        """From run.json's ``derived`` block; a key missing (an older plan) leaves its check out."""
        def whole(key: str) -> int | None:
            value = derived.get(key)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            return int(value) if ok and float(value).is_integer() and value >= 0 else None

        every = whole("dump_every_steps")
        return cls(n_particles=whole("n_particles"), first_step=whole("shake_start_step"),
                   every_steps=every if every else None, last_step=whole("n_steps"),
                   spheres_per_grain=whole("spheres_per_grain") or 1)


class RunFrames:
    """The frames of one run checked one by one against the run (see the module docstring); :meth:`check` each
    frame in time order."""

    def __init__(self, expect: RunExpectation) -> None:
        self.expect = expect
        self.last: tuple[int, Path] | None = None
        self.first: tuple[Path, int, np.ndarray] | None = None  # path, step, sorted ids

    def check(self, path: Path, step: int, ids: np.ndarray | None) -> None:
        """Raise :class:`DamagedDump` unless the frame at ``step`` of ``path``, grains ``ids``, is one of the run's."""
        if self.last is not None and step <= self.last[0]:
            raise DamagedDump(f"dump step {step} of {path} comes after step {self.last[0]} of {self.last[1]}: frames "
                              f"must follow each other in time, once each; keep one file per step (a .txt and a "
                              f".txt.gz of the same step are two copies)")
        self.last = (step, path)
        self._check_step(path, step)
        if ids is not None:
            self._check_ids(path, step, np.asarray(ids))

    def _check_step(self, path: Path, step: int) -> None:
        expect = self.expect
        named = step_in_name(path) if expect.steps_in_names else None
        if named is not None and named[1] != step:
            raise DamagedDump(f"dump {path} holds step {step} but its name says step {named[1]}: a file renamed, or "
                              f"copied from another run; LIGGGHTS names each frame by its step: restore the run's "
                              f"own file or remove this one")
        if expect.every_steps and expect.first_step is not None:
            last = expect.last_step if expect.last_step is not None else math.inf
            if step < expect.first_step or step > last or (step - expect.first_step) % expect.every_steps:
                until = f" to {expect.last_step}" if expect.last_step is not None else ""
                raise DamagedDump(f"dump {path} holds step {step}, which this run never dumps (every "
                                  f"{expect.every_steps} steps from {expect.first_step}{until}, run.json derived."
                                  f"dump_every_steps, shake_start_step, n_steps): a frame of another run? remove it "
                                  f"or restore the run's own dumps")

    def _check_ids(self, path: Path, step: int, ids: np.ndarray) -> None:
        where = f"dump {path} step {step}"
        ordered = np.sort(ids)
        twice = ordered[1:] == ordered[:-1]
        if twice.any():
            raise DamagedDump(f"{where}: grain id {int(ordered[1:][twice][0])} appears more than once "
                              f"({int(twice.sum())} repeated id(s)); LIGGGHTS writes each grain once: {AGAIN}")
        if self.first is None:
            planned, per_grain = self.expect.n_particles, self.expect.spheres_per_grain
            atoms = "grains" if per_grain == 1 else f"spheres (clumps of {per_grain})"
            if planned and abs(ids.size - planned) > max(1.0, GRAIN_COUNT_TOLERANCE * planned):
                raise DamagedDump(f"{where}: {ids.size} {atoms}, where run.json plans {planned} (derived.n_particles; "
                                  f"LIGGGHTS places them within {GRAIN_COUNT_TOLERANCE:.0%}) and this is the run's "
                                  f"first frame: {AGAIN}")
            if ids.size % per_grain:
                raise DamagedDump(f"{where}: {ids.size} spheres, not whole clumps of {per_grain} (run.json "
                                  f"derived.spheres_per_grain); LIGGGHTS inserts and removes whole clumps: {AGAIN}")
            self.first = (path, step, ordered)
            return
        first_path, first_step, first_ids = self.first
        if ids.size != first_ids.size:
            raise DamagedDump(f"{where}: {ids.size} grains, where the run's first frame ({first_path}, step "
                              f"{first_step}) holds {first_ids.size}; a done run keeps every grain (a lost grain "
                              f"fails the run): {AGAIN}")
        if not np.array_equal(ordered, first_ids):
            other = ordered[~np.isin(ordered, first_ids)]
            raise DamagedDump(f"{where}: {other.size} grain id(s) that the run's first frame ({first_path}, step "
                              f"{first_step}) does not hold (first: id {int(other[0])}): the grains of another run? "
                              f"{AGAIN}")


__all__ = ["AGAIN", "CLUMP_SIZES_SOURCE", "DamagedDump", "GRAIN_COUNT_TOLERANCE", "RADIUS_TOLERANCE", "RunExpectation",
           "RunFrames", "SAME_PLACE_RADII", "SIZES_SOURCE", "check_clump_shares", "check_grains", "number",
           "planned_sphere_diameters"]
