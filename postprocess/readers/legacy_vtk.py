"""LIGGGHTS ``dump custom/vtk`` legacy VTK files (``post/name_*.vtk``, one frame per file), ASCII or BINARY.

What LIGGGHTS writes (every tutorial under ``Tutorials_public`` does) is a POLYDATA: the grains as
points (x y z) with one vertex each, and per-point arrays in a ``FIELD``. Vectors come as one
3-component array (``v``, ``f``, ``omega``, ``i`` for the image flags), split here into ``vx vy vz`` as
the ``.vtu`` reader does, so that the columns are those of a text dump. The time step is not in the
file: it is the number that replaced ``*`` in the file name. The box is in the
``name_boundingBox_<step>.vtk`` file beside each frame (:mod:`postprocess.readers.vtk_boxes`).

A surface mesh (``dump mesh/vtk``, ``mesh/gran/VTK``: polygons with cell data) or a box is not a frame
of grains: :class:`~postprocess.readers.base.NotParticlesError`. A file cut short (a run killed while
writing) is a frame with ``complete`` False. The files are parsed by
:mod:`postprocess.readers.legacy_parse`.
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np

from campaign.errors import ReadError
from postprocess.readers import source
from postprocess.readers.base import (Frame, FrameRef, NotParticlesError, Select, point_columns, select_all,
                                      step_from_name, table_of)
from postprocess.readers.legacy_parse import LegacyData, parse_legacy
from postprocess.readers.vtk_boxes import companion, read_box

FORMAT = "legacy_vtk"


def first_timestep(path: Path) -> int:
    """The time step of the file's one frame (from its name)."""
    return step_from_name(path, "legacy VTK dump")


def _check_particles(legacy: LegacyData, path: Path) -> None:
    if legacy.dataset == "RECTILINEAR_GRID":
        raise NotParticlesError(f"legacy VTK file {path} is a bounding box (a RECTILINEAR_GRID that dump custom/vtk "
                                f"writes beside each frame), not grains; read the frames beside it")
    if legacy.dataset not in ("POLYDATA", "UNSTRUCTURED_GRID"):
        raise NotParticlesError(f"legacy VTK file {path} holds a {legacy.dataset}, not grains: LIGGGHTS' dump "
                                f"custom/vtk writes a POLYDATA of points")
    if legacy.is_mesh():
        kinds = ", ".join(f"{n} {k}" for k, n in legacy.cell_counts.items() if n) or "cells"
        raise NotParticlesError(f"legacy VTK file {path} holds a surface mesh ({kinds}), as dump mesh/vtk or "
                                f"mesh/gran/VTK write, not grains; leave it out (e.g. read post/name_*.vtk of "
                                f"the dump custom/vtk line)")
    if legacy.points is None:
        raise ReadError(f"legacy VTK file {path} has no POINTS section; it is not a dump custom/vtk frame")


def _arrays(legacy: LegacyData) -> dict[str, np.ndarray]:
    return point_columns(legacy.points, legacy.point_data)


def _parse(path: Path) -> LegacyData:
    return parse_legacy(source.read_all(path), path)


def _ref(path: Path, legacy: LegacyData | None = None, ref: FrameRef | None = None) -> FrameRef:
    """The ref of the frame ``path``, from what ``legacy`` holds when it was parsed (box read once, in ``ref``)."""
    if ref is None:
        ref = FrameRef(path=path, format=FORMAT, timestep=first_timestep(path), n_atoms=-1,
                       box=read_box(companion(path)))
    if legacy is None:
        return ref
    if not legacy.complete:
        return replace(ref, complete=False, n_atoms=legacy.n_points)
    _check_particles(legacy, path)
    return replace(ref, n_atoms=legacy.n_points, columns=tuple(_arrays(legacy)))


def _frame(ref: FrameRef, legacy: LegacyData, columns: list[str] | None) -> Frame:
    data = table_of(_arrays(legacy), columns, ref.path)
    return Frame(timestep=ref.timestep, time_s=None, box=ref.box, data=data, path=ref.path)


#: Keyword lines that only a mesh or a box has (a particle dump has POINTS, VERTICES and POINT_DATA).
_NOT_PARTICLES = (b"POLYGONS ", b"LINES ", b"TRIANGLE_STRIPS ", b"CELL_DATA ", b"CELL_TYPES ", b"DATASET RECTILINEAR",
                  b"DATASET STRUCTURED", b"DATASET FIELD")


def _may_not_be_particles(data: bytes) -> bool:
    """Whether the file has a keyword line only a mesh or a box has (or is BINARY, which parses fast anyway).

    The numbers of an ASCII file hold no capital letter, so a one-byte search (memchr) for each
    keyword's first letter crosses them at memory speed and stops only at keyword lines.
    """
    if b"BINARY" in data[:256]:
        return True
    for word in _NOT_PARTICLES:
        start = 0
        while (at := data.find(word[:1], start)) >= 0:
            if data.startswith(word, at) and (at == 0 or data[at - 1:at] == b"\n"):
                return True
            start = at + 1
    return False


def iter_file(path: Path, columns: list[str] | None,
              select: Select = select_all) -> Iterator[tuple[FrameRef, Frame | None]]:
    """The one frame of ``path`` as ``(ref, frame)``: ``frame`` None if not selected (then it is not parsed)
    or cut short (then ``ref.complete`` is False).

    A file that may be a mesh or a box (it has one of their keyword lines, or is BINARY) is parsed
    before ``select`` is asked, so that frames left out by ``every`` are counted among frames of grains only.
    """
    data = source.read_all(path)
    legacy = parse_legacy(data, path) if _may_not_be_particles(data) else None
    ref = _ref(path, legacy)
    if not select(ref):
        yield ref, None
        return
    if legacy is None:
        legacy = parse_legacy(data, path)
        ref = _ref(path, legacy, ref)
    yield ref, (_frame(ref, legacy, columns) if ref.complete else None)


def index_frames(path: Path) -> list[FrameRef]:
    """The one frame of a legacy VTK file (read once, to know its columns and whether it is whole)."""
    return [_ref(path, _parse(path))]


def read_frame(ref: FrameRef, columns: list[str] | None) -> Frame:
    """Read one frame and return the asked columns."""
    legacy = _parse(ref.path)
    fresh = _ref(ref.path, legacy)
    if not fresh.complete:
        raise ReadError(f"frame at step {ref.timestep} of {ref.path} is cut short; rerun the run or delete that file")
    return _frame(fresh, legacy, columns)
