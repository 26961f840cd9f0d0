"""LIGGGHTS ``dump custom/vtk`` XML files (``.vtu``, one frame per file), plain or ``.gz``, via meshio.

LIGGGHTS writes the points (x y z) and one point-data array per attribute; vectors such as the
velocity come as one 3-component array ``v``, which this reader splits into ``vx vy vz``. The time
step is not in the file: it is the number that replaced ``*`` in the file name. The box is in the
companion ``<prefix>boundingBox_<step>.vtr`` file LIGGGHTS writes beside each frame (read when
present, else ``box`` is None). Legacy ``.vtk`` files are not supported: meshio cannot read what
LIGGGHTS writes there; dump to a ``.vtu`` name instead.
"""
from __future__ import annotations

import gzip
import re
import shutil
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pandas as pd

from campaign.errors import ReadError
from postprocess.readers import Box, Frame, FrameRef, missing_column_error

FORMAT = "vtu"
_AXES = ("x", "y", "z")


def _split_name(path: Path) -> tuple[str, int, str]:
    name = path.name[:-3] if path.name.endswith(".gz") else path.name
    matches = list(re.finditer(r"\d+", name))
    if not matches:
        raise ReadError(f"vtu dump {path}: no time step in the file name; LIGGGHTS writes one file per frame "
                        f"with the step in place of '*' (dump ... custom/vtk N dump.*.vtu ...): keep those names")
    last = matches[-1]
    return name[: last.start()], int(last.group()), name[last.end():]


def _box_file(path: Path) -> Path | None:
    prefix, step, _ = _split_name(path)
    for candidate in (f"{prefix}boundingBox_{step}.vtr", f"{prefix}boundingBox{step}.vtr"):
        for name in (candidate, candidate + ".gz"):
            if (path.parent / name).is_file():
                return path.parent / name
    return None


def _read_box(path: Path | None) -> Box | None:
    if path is None:
        return None
    try:
        opener = gzip.open if path.name.endswith(".gz") else open
        with opener(path, "rb") as handle:
            root = ET.parse(handle).getroot()
        arrays = [np.array(a.text.split(), dtype=float) for a in root.iter("DataArray")
                  if a.text and a.text.strip()]
    except (ET.ParseError, OSError, ValueError, EOFError):
        return None
    if len(arrays) < 3:
        return None
    lo = tuple(float(a.min()) for a in arrays[:3])
    hi = tuple(float(a.max()) for a in arrays[:3])
    return Box(lo=lo, hi=hi)  # type: ignore[arg-type]


def _complete(path: Path) -> bool:
    """A finished .vtu ends with the closing VTKFile tag; a file cut short does not."""
    try:
        if path.name.endswith(".gz"):
            with gzip.open(path, "rb") as handle:
                tail = b""
                while block := handle.read(1 << 20):
                    tail = (tail + block)[-64:]
        else:
            with open(path, "rb") as handle:
                size = handle.seek(0, 2)
                handle.seek(max(0, size - 64))
                tail = handle.read()
    except (OSError, EOFError):
        return False
    return tail.rstrip().endswith(b"</VTKFile>")


def index_frames(path: Path) -> list[FrameRef]:
    """The one frame of a ``.vtu`` file (columns are known only once it is read)."""
    _, step, _ = _split_name(path)
    return [FrameRef(path=path, format=FORMAT, timestep=step, n_atoms=-1, complete=_complete(path),
                     box=_read_box(_box_file(path)))]


def _read_mesh(path: Path):
    import meshio  # imported here: only vtu users pay for it

    try:
        if not path.name.endswith(".gz"):
            return meshio.read(path, file_format="vtu")
        with tempfile.TemporaryDirectory() as tmp, gzip.open(path, "rb") as src:
            plain = Path(tmp) / path.name[:-3]
            with open(plain, "wb") as dst:
                shutil.copyfileobj(src, dst)
            return meshio.read(plain, file_format="vtu")
    except ReadError:
        raise
    except Exception as exc:  # meshio raises many types for a damaged file
        raise ReadError(f"vtu dump {path} cannot be read by meshio ({type(exc).__name__}: {exc}); "
                        f"the file is damaged or not XML VTK: rerun, or dump to a .vtu name") from None


def read_frame(ref: FrameRef, columns: list[str] | None) -> Frame:
    """Read one ``.vtu`` frame and return the asked columns."""
    mesh = _read_mesh(ref.path)
    table: dict[str, np.ndarray] = {axis: mesh.points[:, k] for k, axis in enumerate(_AXES)}
    for name, values in mesh.point_data.items():
        values = np.asarray(values)
        if values.ndim == 2 and values.shape[1] == 3:
            for k, axis in enumerate(_AXES):
                table[f"{name}{axis}"] = values[:, k]
        elif values.ndim == 1 or values.shape[1] == 1:
            table[name] = values.reshape(-1)
        else:
            for k in range(values.shape[1]):
                table[f"{name}[{k + 1}]"] = values[:, k]
    available = list(table)
    names = available if columns is None else columns
    for name in names:
        if name not in table:
            raise missing_column_error(name, ref.path, available).with_traceback(None)
    data = pd.DataFrame({name: table[name].astype(np.int64 if name in ("id", "type") else np.float64)
                         for name in names})
    return Frame(timestep=ref.timestep, time_s=None, box=ref.box, data=data, path=ref.path)


def first_timestep(path: Path) -> int:
    """The time step of the file's one frame (from its name)."""
    return _split_name(path)[1]


def iter_file(path: Path, columns: list[str] | None,
              select: Callable[[FrameRef], bool] = lambda ref: True) -> Iterator[tuple[FrameRef, Frame | None]]:
    """The one frame of ``path`` as ``(ref, frame)``; ``frame`` None if not selected or cut short."""
    for ref in index_frames(path):
        yield ref, (read_frame(ref, columns) if ref.complete and select(ref) else None)
