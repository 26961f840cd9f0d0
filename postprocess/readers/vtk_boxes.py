"""The bounding-box companions that ``dump custom/vtk`` writes beside each frame.

For a dump named ``post/packing_*.vtk`` LIGGGHTS writes ``post/packing_350.vtk`` and
``post/packing_boundingBox_350.vtk``: ``boundingBox_`` goes where the ``*`` was (``_boundingBox``
before the suffix for a dump without ``*``). Legacy frames get a legacy RECTILINEAR_GRID, ``.vtu`` and
``.vtp`` frames an XML ``.vtr``; a triclinic box is a hexahedron (UNSTRUCTURED_GRID, ``.vtu``), whose
bounds are taken. These files give the frame's box and are never frames themselves.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from campaign.errors import ReadError
from postprocess.readers import source
from postprocess.readers.base import Box
from postprocess.readers.legacy_parse import MAGIC, parse_legacy
from postprocess.readers.xml_parse import parse_xml

_BOX_NAME = re.compile(r"boundingBox_?\d|_boundingBox\.")


def is_box_name(path: Path) -> bool:
    """Whether ``path`` is named as LIGGGHTS names a bounding-box companion."""
    return bool(_BOX_NAME.search(path.name))


def is_box_head(head: bytes) -> bool:
    """Whether the first bytes of a file are those of a bounding box (a rectilinear grid)."""
    start = head[:400]
    return b"DATASET RECTILINEAR_GRID" in start or b'type="RectilinearGrid"' in start


def companion(path: Path) -> Path | None:
    """The bounding-box file beside the frame ``path`` (plain or gzip), or None when there is none."""
    name = path.name[:-3] if path.name.endswith(".gz") else path.name
    matches = list(re.finditer(r"\d+", name))
    if matches:
        last = matches[-1]
        before, digits, after = name[:last.start()], last.group(), name[last.end():]
        stems = [f"{before}boundingBox_{digits}", f"{before}boundingBox{digits}"]
    else:
        dot = name.rfind(".")
        before, after = (name, "") if dot < 0 else (name[:dot], name[dot:])
        stems = [f"{before}_boundingBox"]
    suffixes = [after]
    if after.endswith((".vtu", ".vtp")):
        suffixes = [after[:-1] + "r", after[:-1] + "u"]
    for stem in stems:
        for suffix in suffixes:
            for candidate in (stem + suffix, stem + suffix + ".gz"):
                if (path.parent / candidate).is_file():
                    return path.parent / candidate
    return None


def _bounds(arrays: list[np.ndarray]) -> Box | None:
    if len(arrays) < 3 or any(a.size == 0 or not np.all(np.isfinite(a)) for a in arrays[:3]):
        return None
    lo = tuple(float(a.min()) for a in arrays[:3])
    hi = tuple(float(a.max()) for a in arrays[:3])
    return Box(lo=lo, hi=hi)  # type: ignore[arg-type]


def _xml_box(data: bytes, path: Path) -> Box | None:
    xml = parse_xml(data, path)
    if xml.coordinates:  # RectilinearGrid: one array per axis
        return _bounds(xml.coordinates)
    if xml.points is not None:  # a triclinic box: the corners of a hexahedron
        return _bounds([xml.points[:, k] for k in range(3)])
    return None


def read_box(path: Path | None) -> Box | None:
    """The box a companion file describes, metres; None without a file, or when it cannot be read.

    Only the bounds are kept (a triclinic box becomes the box around it).
    """
    if path is None:
        return None
    try:
        data = source.read_all(path)
        if data.lstrip().startswith(MAGIC):
            legacy = parse_legacy(data, path)
            if legacy.coordinates:
                return _bounds([legacy.coordinates.get(axis, np.empty(0)) for axis in "xyz"])
            if legacy.points is not None:
                return _bounds([legacy.points[:, k] for k in range(3)])
            return None
        return _xml_box(data, path)
    except (ReadError, OSError, ValueError):
        return None
