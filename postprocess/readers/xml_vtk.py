"""LIGGGHTS ``dump custom/vtk`` XML files (``.vtu``, ``.vtp``; one frame per file), plain or gzip.

LIGGGHTS writes the points (x y z) and one point-data array per attribute, as ASCII or (``dump_modify
binary yes``) base64, optionally zlib-compressed; vectors such as the velocity come as one
3-component array ``v``, which this reader splits into ``vx vy vz`` as the legacy reader does. The
time step is not in the file: it is the number that replaced ``*`` in the file name. The box is in
the companion ``<prefix>boundingBox_<step>.vtr`` file LIGGGHTS writes beside each frame (read when
present, else ``box`` is None; :mod:`postprocess.readers.vtk_boxes`). A file of lines or surfaces (a
mesh) or a box is not a frame of grains. The files are parsed by :mod:`postprocess.readers.xml_parse`.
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
from postprocess.readers.vtk_boxes import companion, read_box
from postprocess.readers.xml_parse import XmlData, parse_xml

FORMAT = "xml_vtk"


def first_timestep(path: Path) -> int:
    """The time step of the file's one frame (from its name)."""
    return step_from_name(path, "XML VTK dump")


def _complete(data: bytes) -> bool:
    """A finished file ends with the closing VTKFile tag; a file cut short does not."""
    return data[-64:].rstrip().endswith(b"</VTKFile>")


def _check_particles(xml: XmlData, path: Path) -> None:
    if xml.dataset == "RectilinearGrid":
        raise NotParticlesError(f"XML VTK file {path} is a bounding box (the RectilinearGrid dump custom/vtk writes "
                                f"beside each frame), not grains; read the frames beside it")
    if xml.is_mesh():
        raise NotParticlesError(f"XML VTK file {path} holds a mesh (lines or surfaces), not grains; leave it out "
                                f"and read the dump custom/vtk frames")


def _arrays(xml: XmlData) -> dict[str, np.ndarray]:
    return point_columns(xml.points, xml.point_data)


def _frame(ref: FrameRef, data: bytes, columns: list[str] | None) -> tuple[FrameRef, Frame]:
    xml = parse_xml(data, ref.path)
    _check_particles(xml, ref.path)
    arrays = _arrays(xml)
    ref = replace(ref, n_atoms=len(arrays["x"]), columns=tuple(arrays))
    return ref, Frame(timestep=ref.timestep, time_s=None, box=ref.box, data=table_of(arrays, columns, ref.path),
                      path=ref.path)


def _ref(path: Path, complete: bool = True) -> FrameRef:
    return FrameRef(path=path, format=FORMAT, timestep=first_timestep(path), n_atoms=-1, complete=complete,
                    box=read_box(companion(path)))


def index_frames(path: Path) -> list[FrameRef]:
    """The one frame of an XML VTK file (columns are known only once it is read)."""
    return [_ref(path, complete=_complete(source.read_all(path)))]


def read_frame(ref: FrameRef, columns: list[str] | None) -> Frame:
    """Read one frame and return the asked columns."""
    data = source.read_all(ref.path)
    if not _complete(data):
        raise ReadError(f"frame at step {ref.timestep} of {ref.path} is cut short; rerun the run or delete that file")
    return _frame(ref, data, columns)[1]


def iter_file(path: Path, columns: list[str] | None,
              select: Select = select_all) -> Iterator[tuple[FrameRef, Frame | None]]:
    """The one frame of ``path`` as ``(ref, frame)``; ``frame`` None if not selected or cut short."""
    ref = _ref(path)
    head = source.head(path, 512)
    if b'type="RectilinearGrid"' in head:
        _check_particles(XmlData(dataset="RectilinearGrid"), path)
    if not select(ref):
        yield ref, None
        return
    data = source.read_all(path)
    if not _complete(data):
        yield replace(ref, complete=False), None
        return
    yield _frame(ref, data, columns)
