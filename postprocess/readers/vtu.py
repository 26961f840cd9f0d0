"""LIGGGHTS ``dump custom/vtk`` XML files (``.vtu``, one frame per file), plain or gzip, via meshio.

LIGGGHTS writes the points (x y z) and one point-data array per attribute; vectors such as the
velocity come as one 3-component array ``v``, which this reader splits into ``vx vy vz``. The time
step is not in the file: it is the number that replaced ``*`` in the file name. The box is in the
companion ``<prefix>boundingBox_<step>.vtr`` file LIGGGHTS writes beside each frame (read when
present, else ``box`` is None; :mod:`postprocess.readers.vtk_boxes`). A ``.vtu`` of triangles (a mesh)
is not a frame of grains.
"""
from __future__ import annotations

import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from campaign.errors import ReadError
from postprocess.readers import source
from postprocess.readers.base import (Frame, FrameRef, NotParticlesError, Select, select_all, split_components,
                                      step_from_name, table_of)
from postprocess.readers.vtk_boxes import companion, read_box

FORMAT = "vtu"
MAGIC = b"<VTKFile"
_AXES = ("x", "y", "z")
_POINT_CELLS = {"vertex", "polyvertex"}


def first_timestep(path: Path) -> int:
    """The time step of the file's one frame (from its name)."""
    return step_from_name(path, "vtu dump")


def _complete(data: bytes) -> bool:
    """A finished .vtu ends with the closing VTKFile tag; a file cut short does not."""
    return data[-64:].rstrip().endswith(b"</VTKFile>")


def _ref(path: Path, complete: bool = True) -> FrameRef:
    return FrameRef(path=path, format=FORMAT, timestep=first_timestep(path), n_atoms=-1, complete=complete,
                    box=read_box(companion(path)))


def _check_type(data: bytes, path: Path) -> None:
    head = data[:400]
    for kind in (b"RectilinearGrid", b"PolyData", b"ImageData", b"StructuredGrid"):
        if b'type="' + kind + b'"' in head:
            if kind == b"RectilinearGrid":
                raise NotParticlesError(f"vtk file {path} is a bounding box (the RectilinearGrid dump custom/vtk "
                                        f"writes beside each frame), not grains; read the frames beside it")
            raise ReadError(f"vtk file {path} is XML VTK {kind.decode()}, which this reader does not read; "
                            f"dump to a .vtu or a legacy .vtk name (dump ... custom/vtk N post/dump*.vtk ...)")


def _read_mesh(data: bytes, path: Path) -> Any:
    import meshio  # imported here: only vtu users pay for it

    try:
        if not source.is_gzip(path):
            return meshio.read(path, file_format="vtu")
        with tempfile.TemporaryDirectory() as tmp:  # meshio's vtu reader takes a file name only
            plain = Path(tmp) / "frame.vtu"
            plain.write_bytes(data)
            return meshio.read(plain, file_format="vtu")
    except ReadError:
        raise
    except Exception as exc:  # meshio raises many types for a damaged file
        reason = str(exc).strip().splitlines()[0][:200] if str(exc).strip() else ""
        raise ReadError(f"vtu dump {path} cannot be read by meshio ({type(exc).__name__}: {reason}); "
                        f"the file is damaged or not XML VTK: rerun, or dump to a .vtu name") from None


def _arrays(mesh: Any, path: Path) -> dict[str, np.ndarray]:
    cells = {block.type for block in mesh.cells}
    if cells - _POINT_CELLS:
        raise NotParticlesError(f"vtu file {path} holds {', '.join(sorted(cells - _POINT_CELLS))} cells (a mesh), "
                                f"not grains; leave it out and read the dump custom/vtk frames")
    points = np.asarray(mesh.points, dtype=float)
    if points.ndim != 2 or points.shape[1] < 3:
        raise ReadError(f"vtu dump {path} has points of shape {points.shape}, not (n, 3); the file is damaged")
    table: dict[str, np.ndarray] = {axis: points[:, k] for k, axis in enumerate(_AXES)}
    for name, values in mesh.point_data.items():
        values = np.asarray(values)
        if values.shape[:1] != (len(points),):
            raise ReadError(f"vtu dump {path}: array {name!r} holds {values.shape[:1]} values for {len(points)} "
                            f"points; the file is damaged")
        for column, part in split_components(name, values.reshape(len(points), -1)).items():
            table.setdefault(column, part)
    return table


def _read(ref: FrameRef, data: bytes, columns: list[str] | None) -> Frame:
    _check_type(data, ref.path)
    table = _arrays(_read_mesh(data, ref.path), ref.path)
    return Frame(timestep=ref.timestep, time_s=None, box=ref.box, data=table_of(table, columns, ref.path),
                 path=ref.path)


def index_frames(path: Path) -> list[FrameRef]:
    """The one frame of a ``.vtu`` file (columns are known only once it is read)."""
    return [_ref(path, complete=_complete(source.read_all(path)))]


def read_frame(ref: FrameRef, columns: list[str] | None) -> Frame:
    """Read one ``.vtu`` frame and return the asked columns."""
    data = source.read_all(ref.path)
    if not _complete(data):
        raise ReadError(f"frame at step {ref.timestep} of {ref.path} is cut short; rerun the run or delete that file")
    return _read(ref, data, columns)


def iter_file(path: Path, columns: list[str] | None,
              select: Select = select_all) -> Iterator[tuple[FrameRef, Frame | None]]:
    """The one frame of ``path`` as ``(ref, frame)``; ``frame`` None if not selected or cut short."""
    ref = _ref(path)
    if not select(ref):
        yield ref, None
        return
    data = source.read_all(path)
    if not _complete(data):
        yield _ref(path, complete=False), None
        return
    yield ref, _read(ref, data, columns)
