"""A parser of the XML VTK files ``dump custom/vtk`` writes: ``.vtu`` (UnstructuredGrid), ``.vtp``
(PolyData) and the ``.vtr`` boxes (RectilinearGrid).

LIGGGHTS writes every DataArray inline, ``format="ascii"`` by default, ``format="binary"`` (base64,
optionally zlib-compressed in blocks) with ``dump_modify binary yes`` / ``compressor zlib``. Appended
base64 data are read too. It is our own and not meshio's, because meshio calls ``sys.exit`` and prints
to stderr on a damaged file; here a damaged file is a :class:`~campaign.errors.ReadError`. The tests
check it against meshio on LIGGGHTS files.
"""
from __future__ import annotations

import base64
import binascii
import xml.etree.ElementTree as ET
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from campaign.errors import ReadError
from postprocess.readers.base import cells_are_a_mesh

MAGIC = b"<VTKFile"
_TYPES = {"Int8": "i1", "UInt8": "u1", "Int16": "i2", "UInt16": "u2", "Int32": "i4", "UInt32": "u4", "Int64": "i8",
          "UInt64": "u8", "Float32": "f4", "Float64": "f8"}


@dataclass
class XmlData:
    """What an XML VTK file holds: its dataset type, points, per-point and per-cell arrays, cells."""

    dataset: str
    points: np.ndarray | None = None
    point_data: dict[str, np.ndarray] = field(default_factory=dict)
    cell_data: dict[str, np.ndarray] = field(default_factory=dict)
    coordinates: list[np.ndarray] = field(default_factory=list)
    cell_types: np.ndarray | None = None
    surface_cells: int = 0

    def is_mesh(self) -> bool:
        """Whether the cells are lines or surfaces (a mesh), not one vertex per particle."""
        return cells_are_a_mesh(self.surface_cells, self.cell_types, bool(self.cell_data), bool(self.point_data))


class _Decoder:
    """Turns the text of one DataArray into numbers, by the file's byte order, header type and compressor."""

    def __init__(self, root: ET.Element, path: Path) -> None:
        self.path = path
        order = root.get("byte_order", "LittleEndian")
        self.endian = "<" if order == "LittleEndian" else ">"
        header = root.get("header_type", "UInt32")
        if header not in ("UInt32", "UInt64"):
            raise self.error(f"header_type {header!r} is not UInt32 or UInt64")
        self.header = np.dtype(self.endian + _TYPES[header])
        compressor = root.get("compressor", "")
        if compressor not in ("", "vtkZLibDataCompressor"):
            raise self.error(f"the compressor {compressor} is not read (dump_modify ... compressor zlib or none is)")
        self.compressed = bool(compressor)
        self.appended = b""
        block = root.find("AppendedData")
        if block is not None:
            if block.get("encoding", "base64") != "base64":
                raise self.error("raw appended data are not read (LIGGGHTS writes inline ascii or binary arrays)")
            text = (block.text or "").strip()
            self.appended = text.removeprefix("_").encode("ascii", "replace")

    def error(self, what: str) -> ReadError:
        return ReadError(f"XML VTK file {self.path}: {what}; the file is damaged or not written by LIGGGHTS' "
                         f"dump custom/vtk")

    def array(self, element: ET.Element, n_tuples: int) -> np.ndarray:
        """The values of ``element`` as ``n_tuples`` rows (of its components, when more than one)."""
        values, components = self.values(element)
        if len(values) != n_tuples * components:
            name = element.get("Name", "(no name)")
            raise self.error(f"array {name!r} holds {len(values)} values for {n_tuples} tuples of {components}")
        return values.reshape(n_tuples, components) if components > 1 else values

    def values(self, element: ET.Element) -> tuple[np.ndarray, int]:
        """All the values of ``element``, flat, and its number of components."""
        name = element.get("Name", "(no name)")
        type_name = element.get("type", "")
        if type_name not in _TYPES:
            if type_name == "String":
                raise self.error(f"array {name!r} holds strings, which are not read (drop `element` from the dump)")
            raise self.error(f"array {name!r} has the type {type_name!r}, not one of {', '.join(_TYPES)}")
        dtype = np.dtype(self.endian + _TYPES[type_name])
        try:
            components = int(element.get("NumberOfComponents", "1") or "1")
        except ValueError:
            raise self.error(f"array {name!r} has NumberOfComponents {element.get('NumberOfComponents')!r}") from None
        if components < 1:
            raise self.error(f"array {name!r} has NumberOfComponents {components}")
        kind = element.get("format", "ascii")
        text = (element.text or "").strip()
        if kind == "ascii":
            values = self._ascii(text, dtype, name)
        elif kind == "binary":
            values = self._binary(text.encode("ascii", "replace"), dtype, name)
        elif kind == "appended":
            values = self._appended(element, dtype, name)
        else:
            raise self.error(f"array {name!r} has format {kind!r}, not ascii, binary or appended")
        return values, components

    def _ascii(self, text: str, dtype: np.dtype, name: str) -> np.ndarray:
        kind = np.int64 if dtype.kind in "iu" else np.float64
        if not text:
            return np.empty(0, kind)
        try:
            return np.fromstring(text, dtype=kind, sep=" ")
        except ValueError:
            raise self.error(f"array {name!r} holds a value that is not a number") from None

    def _decode(self, text: bytes, name: str) -> bytes:
        try:
            return base64.b64decode(text, validate=False)
        except (binascii.Error, ValueError):
            raise self.error(f"array {name!r} is not valid base64") from None

    def _binary(self, text: bytes, dtype: np.dtype, name: str) -> np.ndarray:
        size = self.header.itemsize
        if self.compressed:
            return self._blocks(text, dtype, name)
        raw = self._decode(text, name)
        if len(raw) < size:
            raise self.error(f"array {name!r} is shorter than its header")
        n_bytes = int(np.frombuffer(raw[:size], self.header)[0])
        if len(raw) == size:  # header and data were encoded apart (padding ended the first part)
            raw = raw + self._decode(text[len(base64.b64encode(raw)):], name)
        data = raw[size:size + n_bytes]
        return self._frombuffer(data, n_bytes, dtype, name)

    def _frombuffer(self, data: bytes, n_bytes: int, dtype: np.dtype, name: str) -> np.ndarray:
        if len(data) != n_bytes or n_bytes % dtype.itemsize:
            raise self.error(f"array {name!r} says {n_bytes} bytes but holds {len(data)}")
        return np.frombuffer(data, dtype)

    def _blocks(self, text: bytes, dtype: np.dtype, name: str) -> np.ndarray:
        """zlib-compressed binary: a header (blocks, block size, last block size, compressed sizes), then blocks."""
        size = self.header.itemsize
        first = self._decode(text[:((size + 2) // 3) * 4], name)
        if len(first) < size:
            raise self.error(f"array {name!r} is shorter than its header")
        n_blocks = int(np.frombuffer(first[:size], self.header)[0])
        if n_blocks > len(text):
            raise self.error(f"array {name!r} says {n_blocks} compressed blocks")
        header_chars = ((size * (3 + n_blocks) + 2) // 3) * 4
        header = np.frombuffer(self._decode(text[:header_chars], name)[:size * (3 + n_blocks)], self.header)
        if len(header) != 3 + n_blocks:
            raise self.error(f"array {name!r} has a cut compression header")
        raw = self._decode(text[header_chars:], name)
        out, position = [], 0
        for length in header[3:].tolist():
            try:
                out.append(zlib.decompress(raw[position:position + length]))
            except zlib.error:
                raise self.error(f"array {name!r} holds a damaged zlib block") from None
            position += length
        data = b"".join(out)
        return self._frombuffer(data, len(data), dtype, name)

    def _appended(self, element: ET.Element, dtype: np.dtype, name: str) -> np.ndarray:
        try:
            offset = int(element.get("offset", ""))
        except ValueError:
            raise self.error(f"appended array {name!r} has no offset") from None
        if not self.appended or offset < 0 or offset >= len(self.appended):
            raise self.error(f"appended array {name!r} has offset {offset} outside the AppendedData")
        rest = self.appended[offset:]
        if self.compressed:
            return self._blocks(rest, dtype, name)
        return self._binary(rest, dtype, name)


def parse_xml(data: bytes, path: Path) -> XmlData:
    """Everything an XML VTK file of ``dump custom/vtk`` holds."""
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise ReadError(f"XML VTK file {path} is not well-formed XML ({exc}); it is damaged or cut short") from None
    if root.tag != "VTKFile":
        raise ReadError(f"XML VTK file {path}: the root element is <{root.tag}>, not <VTKFile>")
    dataset = root.get("type", "")
    decoder = _Decoder(root, path)
    grid = root.find(dataset) if dataset else None
    if grid is None:
        raise decoder.error(f"no <{dataset or '(type)'}> element under <VTKFile type={dataset!r}>")
    pieces = grid.findall("Piece")
    if len(pieces) != 1:
        raise decoder.error(f"{len(pieces)} <Piece> elements where dump custom/vtk writes one")
    return _piece(pieces[0], dataset, decoder)


def _count(piece: ET.Element, key: str, decoder: _Decoder) -> int:
    try:
        value = int(piece.get(key, "0"))
    except ValueError:
        raise decoder.error(f"{key} is {piece.get(key)!r}, not a whole number") from None
    if value < 0:
        raise decoder.error(f"{key} is {value}")
    return value


def _piece(piece: ET.Element, dataset: str, decoder: _Decoder) -> XmlData:
    out = XmlData(dataset=dataset)
    if dataset == "RectilinearGrid":
        coordinates = piece.find("Coordinates")
        if coordinates is not None:
            out.coordinates = [decoder.values(element)[0] for element in coordinates.findall("DataArray")]
        return out
    n_points = _count(piece, "NumberOfPoints", decoder)
    points = piece.find("Points/DataArray")
    if points is None:
        raise decoder.error("no <Points> array")
    out.points = decoder.array(points, n_points).reshape(n_points, -1)
    if out.points.shape[1] != 3:
        raise decoder.error(f"points of {out.points.shape[1]} components, not 3")
    for element in piece.findall("PointData/DataArray"):
        out.point_data[element.get("Name", f"array {len(out.point_data) + 1}")] = decoder.array(element, n_points)
    if dataset == "UnstructuredGrid":
        n_cells = _count(piece, "NumberOfCells", decoder)
        for element in piece.findall("Cells/DataArray"):
            if element.get("Name") == "types":
                out.cell_types = decoder.array(element, n_cells)
        for element in piece.findall("CellData/DataArray"):
            out.cell_data[element.get("Name", "")] = decoder.array(element, n_cells)
    elif dataset == "PolyData":
        out.surface_cells = sum(_count(piece, key, decoder) for key in ("NumberOfLines", "NumberOfStrips",
                                                                         "NumberOfPolys"))
    else:
        raise decoder.error(f"the dataset type {dataset!r} is not a dump of grains (UnstructuredGrid or PolyData)")
    return out
