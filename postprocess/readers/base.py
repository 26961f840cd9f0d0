"""What every dump reader shares: the frame types, the reader contract and a few helpers.

A reader is a module (one per dump format) that provides the four functions of :class:`DumpReader`
and a ``FORMAT`` name; :mod:`postprocess.readers` registers each one with one explicit line.
``tests/test_readers.py`` holds the one contract test every registered reader passes, over plain and
gzip copies of the same real frames.
"""
from __future__ import annotations

import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
import pandas as pd

from campaign.errors import ReadError


class TruncatedFrameWarning(UserWarning):
    """A frame was cut short (its file ends early) and was left out."""


class NotParticlesError(ReadError):
    """The file is a dump, but of no grains: a bounding box or a surface mesh written beside the frames.

    :func:`~postprocess.readers.iter_frames` leaves such files out when a pattern or a folder matched
    them, and raises this when one was named on its own.
    """


@dataclass(frozen=True)
class Box:
    """The simulation box of one frame, metres; ``boundary`` holds LIGGGHTS' flags (``ff pp ff``)."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    boundary: str = ""

    @property
    def lengths(self) -> tuple[float, float, float]:
        """Box edge lengths along x, y, z, metres."""
        return (self.hi[0] - self.lo[0], self.hi[1] - self.lo[1], self.hi[2] - self.lo[2])


@dataclass(frozen=True)
class FrameRef:
    """Where one frame lives: a file, and for multi-frame files the byte span of the frame.

    Offsets count bytes of the decompressed stream for gzip files. ``complete`` is False
    when the file ends inside this frame. ``n_atoms`` is -1 where it is known only once read.
    """

    path: Path
    format: str
    timestep: int
    n_atoms: int
    offset: int = 0
    length: int = -1
    columns: tuple[str, ...] = ()
    box: Box | None = None
    complete: bool = True
    extra: dict = field(default_factory=dict, compare=False, hash=False)


@dataclass
class Frame:
    """One frame: time step, time since the origin (s, when known), box and the asked columns."""

    timestep: int
    time_s: float | None
    box: Box | None
    data: pd.DataFrame
    path: Path


#: Which frames of a file to parse: called once per frame, in file order.
Select = Callable[[FrameRef], bool]


def select_all(ref: FrameRef) -> bool:
    """Parse every frame."""
    return True


@runtime_checkable
class DumpReader(Protocol):
    """The contract of a dump format module.

    ``first_timestep`` is cheap (it orders files); ``iter_file`` reads one file in one pass and yields
    ``(ref, frame)`` for each of its frames, ``frame`` None when ``select(ref)`` is False or the frame
    is cut short (then ``ref.complete`` is False); ``index_frames`` lists the frames without parsing
    them; ``read_frame`` parses one indexed frame. Damaged content raises
    :class:`~campaign.errors.ReadError` naming the file, never another exception.
    """

    FORMAT: str

    def first_timestep(self, path: Path) -> int: ...

    def iter_file(self, path: Path, columns: list[str] | None,
                  select: Select = select_all) -> Iterator[tuple[FrameRef, Frame | None]]: ...

    def index_frames(self, path: Path) -> list[FrameRef]: ...

    def read_frame(self, ref: FrameRef, columns: list[str] | None) -> Frame: ...


#: Columns LIGGGHTS writes as integers; every other column is read as float64.
INTEGER_COLUMNS = frozenset({"id", "type", "mol", "id_multisphere", "ix", "iy", "iz", "proc", "procp1"})
_AXES = ("x", "y", "z")
_RANGE = re.compile(r"^(.*)\[(\d+)-(\d+)\]$")


#: VTK cell types of one particle each: VTK_VERTEX, VTK_POLY_VERTEX
POINT_CELL_TYPES = frozenset({1, 2})


def cells_are_a_mesh(surface_cells: int, cell_types: np.ndarray | None, has_cell_data: bool,
                     has_point_data: bool) -> bool:
    """Whether a VTK file's cells are lines or surfaces (``dump mesh/...``), not one vertex per particle: it has
    surface or line cells, or cell types other than vertices, or data on its cells and none on its points."""
    if surface_cells:
        return True
    if cell_types is not None and len(cell_types):
        return not set(np.unique(cell_types).tolist()) <= POINT_CELL_TYPES
    return has_cell_data and not has_point_data


def column_dtype(column: str) -> type:
    """int64 for LIGGGHTS' integer columns (``id``, ``type``, image flags ...), float64 for the others."""
    return np.int64 if column in INTEGER_COLUMNS else np.float64


def point_columns(points: np.ndarray | None, point_data: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The columns of one VTK frame: x y z from the points, then every point array, vectors split
    (:func:`split_components`); a name met twice keeps its first column."""
    points = points if points is not None else np.empty((0, 3))
    columns: dict[str, np.ndarray] = {axis: points[:, k] for k, axis in enumerate(_AXES)}
    for name, values in point_data.items():
        for column, part in split_components(name, values).items():
            columns.setdefault(column, part)
    return columns


def split_components(name: str, values: np.ndarray) -> dict[str, np.ndarray]:
    """One VTK point array as the columns a text dump would hold.

    ``custom/vtk`` joins vectors: ``vx vy vz`` become one 3-component array ``v`` (also ``i``, ``f``,
    ``omega``, ``tq``, ...), and three columns of a compute or fix ``c_ID[1] c_ID[2] c_ID[3]`` one
    array ``c_ID[1-3]``. They are split back here; any other array of k components gives
    ``name[1]`` ... ``name[k]``.
    """
    if values.ndim == 1 or (values.ndim == 2 and values.shape[1] == 1):
        return {name: values.reshape(-1)}
    n_components = values.shape[1]
    ranged = _RANGE.match(name)
    if ranged and int(ranged.group(3)) - int(ranged.group(2)) + 1 == n_components:
        first = int(ranged.group(2))
        return {f"{ranged.group(1)}[{first + k}]": values[:, k] for k in range(n_components)}
    if n_components == 3:
        return {f"{name}{axis}": values[:, k] for k, axis in enumerate(_AXES)}
    return {f"{name}[{k + 1}]": values[:, k] for k in range(n_components)}


def table_of(arrays: dict[str, np.ndarray], columns: Sequence[str] | None, path: Path) -> pd.DataFrame:
    """The asked ``columns`` of ``arrays`` (every one when None) as a DataFrame of writable copies.

    Integer columns become int64 and the others float64, whatever the file's own types.
    """
    names = list(arrays) if columns is None else list(columns)
    for name in names:
        if name not in arrays:
            raise missing_column_error(name, path, list(arrays))
    data = {}
    for name in names:
        dtype = column_dtype(name)
        values = arrays[name]
        if dtype is np.int64 and values.dtype.kind == "f":
            if not np.all(np.isfinite(values)) or np.any(values != np.round(values)):
                raise ReadError(f"dump {path}: column {name!r} should hold whole numbers but holds "
                                f"{float(values[~(np.isfinite(values) & (values == np.round(values)))][0]):.6g}; "
                                f"the file is damaged")
        data[name] = np.array(values, dtype=dtype)  # a copy the frame owns, native byte order
    return pd.DataFrame(data, copy=False)


def missing_column_error(column: str, path: Path, available: Sequence[str]) -> ReadError:
    """The error for a column the dump does not hold, naming the `dump custom` keyword that adds it."""
    if column.startswith(("c_", "f_", "v_")):
        how = (f"define the compute, fix or variable behind {column!r} in the deck and add {column} "
               f"to its `dump custom` line")
    else:
        how = (f"add the keyword `{column}` to the deck's `dump custom` line "
               f"(e.g. `dump d all custom N dump.*.txt ... {column}`) and run again")
    return ReadError(f"column {column!r} is not in dump {path} (it holds {' '.join(available)}); {how}")


def step_in_name(path: Path) -> tuple[str, int, str] | None:
    """``(before, step, after)`` around the last run of digits in the file name (``.gz`` left out).

    LIGGGHTS puts the time step where the dump name has ``*`` (``post/packing_*.vtk`` writes
    ``packing_350.vtk``); None when the name holds no digit.
    """
    name = path.name[:-3] if path.name.endswith(".gz") else path.name
    matches = list(re.finditer(r"\d+", name))
    if not matches:
        return None
    last = matches[-1]
    return name[: last.start()], int(last.group()), name[last.end():]


def step_from_name(path: Path, what: str = "dump") -> int:
    """The time step in the name of a one-frame-per-file dump, or a ReadError saying to keep the names."""
    parts = step_in_name(path)
    if parts is None:
        raise ReadError(f"{what} {path}: no time step in the file name; LIGGGHTS writes one file per frame "
                        f"with the step in place of '*' (dump ... custom/vtk N post/dump*.vtk ...): keep those "
                        f"names")
    return parts[1]
