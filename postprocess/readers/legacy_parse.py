"""A parser of legacy VTK files (``# vtk DataFile Version 2.0 ... 5.1``), ASCII and BINARY.

It reads what ``dump custom/vtk`` and ``dump mesh/...`` of LIGGGHTS write (POLYDATA, UNSTRUCTURED_GRID,
RECTILINEAR_GRID) and the rest of the legacy grammar that such files can hold: dataset ``FIELD``
blocks, ``POINT_DATA`` / ``CELL_DATA`` with ``SCALARS`` (and their ``LOOKUP_TABLE``), ``VECTORS``,
``NORMALS``, ``TENSORS``, ``TEXTURE_COORDINATES``, ``COLOR_SCALARS``, ``FIELD`` arrays,
``GLOBAL_IDS`` and ``METADATA``; cells in the old layout and the 5.x one (``OFFSETS`` and
``CONNECTIVITY``). Binary data are big-endian, as the format says.

It is our own, not VTK's (pyvista's), because it is faster on dump files (``bench/dump_read.py --vtk``
measures it against pyvista), it reads gzip and cut-short files from memory, and a damaged file gives a
:class:`~campaign.errors.ReadError`, never a crash or a message on stderr. The tests check it against
pyvista on real LIGGGHTS files.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from campaign.errors import ReadError
from postprocess.readers.base import cells_are_a_mesh

MAGIC = b"# vtk DataFile"
#: Legacy type names and their big-endian numpy types (``long`` is 8 bytes, as VTK writes it on Linux;
#: ``vtkIdType`` is written as a 4-byte int, as VTK's legacy writer and reader do).
TYPES = {"unsigned_char": ">u1", "char": ">i1", "unsigned_short": ">u2", "short": ">i2", "unsigned_int": ">u4",
         "int": ">i4", "unsigned_long": ">u8", "long": ">i8", "float": ">f4", "double": ">f8",
         "vtktypeint64": ">i8", "vtktypeuint64": ">u8", "vtkidtype": ">i4", "vtktypeint32": ">i4",
         "vtktypeuint32": ">u4", "vtktypeint8": ">i1", "vtktypeuint8": ">u1", "vtktypeint16": ">i2",
         "vtktypeuint16": ">u2", "vtktypefloat32": ">f4", "vtktypefloat64": ">f8"}
CELL_SECTIONS = ("VERTICES", "LINES", "POLYGONS", "TRIANGLE_STRIPS", "CELLS")
#: A keyword line: a line whose first word starts with a letter and is not a number (nan, inf).
_WORD_LINE = re.compile(rb"\n[ \t]*([A-Za-z_][^\s]*)")
_NUMBER_WORDS = {b"nan", b"inf", b"infinity"}


class CutShort(Exception):
    """The data end inside a section: the file was cut short (a run killed while writing)."""


@dataclass
class LegacyData:
    """What a legacy VTK file holds: its dataset kind, points, per-point and per-cell arrays, cells."""

    version: str
    title: str
    binary: bool
    dataset: str
    points: np.ndarray | None = None
    point_data: dict[str, np.ndarray] = field(default_factory=dict)
    cell_data: dict[str, np.ndarray] = field(default_factory=dict)
    field_data: dict[str, np.ndarray] = field(default_factory=dict)
    #: cells per section (VERTICES, POLYGONS, CELLS ...), and the VTK cell types of an unstructured grid
    cell_counts: dict[str, int] = field(default_factory=dict)
    cell_types: np.ndarray | None = None
    coordinates: dict[str, np.ndarray] = field(default_factory=dict)
    complete: bool = True

    @property
    def n_points(self) -> int:
        return 0 if self.points is None else len(self.points)

    def is_mesh(self) -> bool:
        """Whether the cells are surfaces or lines (``dump mesh/...``), not one vertex per particle."""
        surfaces = sum(self.cell_counts.get(kind, 0) for kind in ("LINES", "POLYGONS", "TRIANGLE_STRIPS"))
        return cells_are_a_mesh(surfaces, self.cell_types, bool(self.cell_data), bool(self.point_data))


class _Cursor:
    """Walks through the bytes of one file: keyword lines, then ASCII or binary data."""

    def __init__(self, data: bytes, path: Path) -> None:
        self.data = data
        self.path = path
        self.pos = 0
        self.binary = False

    def error(self, what: str) -> ReadError:
        line = self.data.count(b"\n", 0, self.pos) + 1
        return ReadError(f"legacy VTK file {self.path}, line {line}: {what}; the file is damaged or not written "
                         f"by LIGGGHTS' dump custom/vtk")

    def line(self, required: bool = True) -> list[str] | None:
        """The words of the next non-empty line; None (or CutShort, if ``required``) at the end of the data."""
        data, size = self.data, len(self.data)
        while self.pos < size:
            end = data.find(b"\n", self.pos)
            if end < 0:
                if required:  # a last line without its newline: the file was cut inside it
                    raise CutShort
                end = size
            text = data[self.pos:end]
            self.pos = end + 1
            words = text.decode("ascii", "replace").split()
            if words:
                return words
        if required:
            raise CutShort
        return None

    def peek_word(self) -> str | None:
        """The first word of the next non-empty line, without moving."""
        saved = self.pos
        try:
            words = self.line(required=False)
        except CutShort:
            words = None
        self.pos = saved
        return words[0] if words else None

    def values(self, count: int, type_name: str) -> np.ndarray:
        """``count`` numbers of the legacy type ``type_name`` (as native numpy values)."""
        if count < 0:
            raise self.error(f"a negative count {count}")
        dtype_code = TYPES.get(type_name.lower())
        if dtype_code is None:
            raise self.error(f"data type {type_name!r} is not one of {', '.join(sorted(TYPES))}")
        dtype = np.dtype(dtype_code)
        if self.binary:
            return self._binary(count, dtype)
        return self._ascii(count, dtype)

    def _binary(self, count: int, dtype: np.dtype) -> np.ndarray:
        size = count * dtype.itemsize
        if self.pos + size > len(self.data):
            raise CutShort
        values = np.frombuffer(self.data, dtype, count, self.pos)
        self.pos += size
        if self.data[self.pos:self.pos + 1] == b"\n":
            self.pos += 1
        return values

    def _ascii(self, count: int, dtype: np.dtype) -> np.ndarray:
        start, end = self.pos, len(self.data)
        for match in _WORD_LINE.finditer(self.data, self.pos):
            if match.group(1).lower().lstrip(b"+-") not in _NUMBER_WORDS:
                end = match.start()
                break
        text = self.data[start:end]
        kind = np.int64 if dtype.kind in "iu" else np.float64
        try:
            values = np.fromstring(text, dtype=kind, sep=" ") if text.strip() else np.empty(0, kind)
        except ValueError:
            raise self.error(f"a value that is not a number where {count} numbers were expected") from None
        if end == len(self.data) and not text.endswith(b"\n") and len(values) <= count:
            raise CutShort  # VTK ends every data block with a newline: the last number may be cut
        if len(values) < count:
            if end == len(self.data):
                raise CutShort
            raise self.error(f"{len(values)} numbers where {count} were expected")
        if len(values) > count:
            raise self.error(f"{len(values)} numbers where {count} were expected")
        self.pos = end + 1 if end < len(self.data) else end
        return values

    def strings(self, count: int) -> np.ndarray:
        """``count`` strings, one a line (ASCII only: binary string arrays are not read)."""
        if self.binary:
            raise self.error("a string array in a BINARY file (not supported: drop `element` from the "
                             "dump custom/vtk line, or write ASCII)")
        out = []
        for _ in range(count):
            end = self.data.find(b"\n", self.pos)
            if end < 0:
                raise CutShort
            out.append(self.data[self.pos:end].decode("utf-8", "replace").strip())
            self.pos = end + 1
        return np.array(out, dtype=object)


def _int(word: str, cursor: _Cursor, what: str) -> int:
    try:
        value = int(word)
    except ValueError:
        raise cursor.error(f"{what} {word!r} is not a whole number") from None
    if value < 0:
        raise cursor.error(f"{what} {value} is negative")
    return value


def _words(cursor: _Cursor, n: int, keyword: str) -> list[str]:
    words = cursor.line()
    assert words is not None
    if words[0].upper() != keyword or len(words) < n:
        raise cursor.error(f"expected a {keyword} line with {n - 1} value(s), found {' '.join(words)!r}")
    return words


def _cells(cursor: _Cursor, words: list[str], legacy: LegacyData) -> None:
    """A cell section: ``KIND n size``, then the 5.x OFFSETS and CONNECTIVITY, or the old flat list."""
    if len(words) < 3:
        raise cursor.error(f"a {words[0]} line needs a count and a size, found {' '.join(words)!r}")
    n, size = _int(words[1], cursor, "cell count"), _int(words[2], cursor, "cell list size")
    if cursor.peek_word() == "OFFSETS":
        offsets_type = _words(cursor, 2, "OFFSETS")[1]
        cursor.values(n, offsets_type)
        connectivity_type = _words(cursor, 2, "CONNECTIVITY")[1]
        cursor.values(size, connectivity_type)
        legacy.cell_counts[words[0].upper()] = max(0, n - 1)
    else:
        cursor.values(size, "int")
        legacy.cell_counts[words[0].upper()] = n


def _field(cursor: _Cursor, words: list[str], target: dict[str, np.ndarray]) -> None:
    """``FIELD name n``, then n arrays ``name components tuples type`` and their data."""
    if len(words) < 3:
        raise cursor.error(f"a FIELD line needs a name and an array count, found {' '.join(words)!r}")
    for _ in range(_int(words[2], cursor, "field array count")):
        head = cursor.line()
        assert head is not None
        if head[0] == "NULL_ARRAY":
            continue
        if len(head) < 4:
            raise cursor.error(f"a field array needs name, components, tuples and type, found {' '.join(head)!r}")
        name, components = head[0], _int(head[1], cursor, "component count")
        tuples = _int(head[2], cursor, "tuple count")
        if head[3].lower() in ("string", "utf8_string"):
            values = cursor.strings(components * tuples)
        else:
            values = cursor.values(components * tuples, head[3])
        target[name] = values.reshape(tuples, components) if components > 1 else values
        if cursor.peek_word() == "METADATA":
            cursor.line()
            _metadata(cursor)


def _metadata(cursor: _Cursor) -> None:
    """Skip a METADATA block (its METADATA line already read): its lines up to the next empty line."""
    data = cursor.data
    while cursor.pos < len(data):
        end = data.find(b"\n", cursor.pos)
        end = len(data) if end < 0 else end
        text = data[cursor.pos:end].strip()
        cursor.pos = end + 1
        if not text:
            return


#: Attributes of POINT_DATA / CELL_DATA: keyword -> components (None: given on the line).
_ATTRIBUTES = {"VECTORS": 3, "NORMALS": 3, "TENSORS": 9, "TENSORS6": 6, "GLOBAL_IDS": 1, "PEDIGREE_IDS": 1}


def _attributes(cursor: _Cursor, n: int, target: dict[str, np.ndarray]) -> None:
    """The attribute sections after ``POINT_DATA n`` or ``CELL_DATA n``, up to the next such line or the end."""
    while (word := cursor.peek_word()) is not None:
        keyword = word.upper()
        if keyword in ("POINT_DATA", "CELL_DATA"):
            return
        words = cursor.line()
        assert words is not None
        if keyword == "METADATA":
            _metadata(cursor)
        elif keyword == "SCALARS":
            if len(words) < 3:
                raise cursor.error(f"a SCALARS line needs a name and a type, found {' '.join(words)!r}")
            components = _int(words[3], cursor, "component count") if len(words) > 3 else 1
            if cursor.peek_word() == "LOOKUP_TABLE":
                cursor.line()
            values = cursor.values(n * components, words[2])
            target[words[1]] = values.reshape(n, components) if components > 1 else values
        elif keyword == "COLOR_SCALARS":
            if len(words) < 3:
                raise cursor.error(f"a COLOR_SCALARS line needs a name and a count, found {' '.join(words)!r}")
            components = _int(words[2], cursor, "component count")
            values = cursor.values(n * components, "unsigned_char" if cursor.binary else "float")
            target[words[1]] = values.reshape(n, components) if components > 1 else values
        elif keyword == "LOOKUP_TABLE":
            if len(words) < 3:
                raise cursor.error(f"a LOOKUP_TABLE line needs a name and a size, found {' '.join(words)!r}")
            cursor.values(4 * _int(words[2], cursor, "table size"), "unsigned_char" if cursor.binary else "float")
        elif keyword in _ATTRIBUTES:
            if len(words) < 3:
                raise cursor.error(f"a {keyword} line needs a name and a type, found {' '.join(words)!r}")
            components = _ATTRIBUTES[keyword]
            values = cursor.values(n * components, words[2])
            target[words[1]] = values.reshape(n, components) if components > 1 else values
        elif keyword == "TEXTURE_COORDINATES":
            if len(words) < 4:
                raise cursor.error(f"a TEXTURE_COORDINATES line needs a name, a dimension and a type, "
                                   f"found {' '.join(words)!r}")
            components = _int(words[2], cursor, "dimension")
            values = cursor.values(n * components, words[3])
            target[words[1]] = values.reshape(n, components) if components > 1 else values
        elif keyword == "FIELD":
            _field(cursor, words, target)
        else:
            raise cursor.error(f"unknown section {words[0]!r}")


def _header(cursor: _Cursor) -> tuple[str, str, bool, str]:
    """The version, title and mode lines and the DATASET kind."""
    data = cursor.data
    if not data.startswith(MAGIC):
        raise cursor.error(f"it does not start with {MAGIC.decode()!r}")
    lines = []
    for _ in range(3):
        end = data.find(b"\n", cursor.pos)
        if end < 0:
            raise CutShort
        lines.append(data[cursor.pos:end].decode("ascii", "replace").strip())
        cursor.pos = end + 1
    words = cursor.line()
    assert words is not None
    mode = lines[2].upper()
    if mode not in ("ASCII", "BINARY"):
        raise cursor.error(f"the third line says {lines[2]!r}, not ASCII or BINARY")
    if words[0].upper() != "DATASET" or len(words) < 2:
        raise cursor.error(f"expected a DATASET line, found {' '.join(words)!r}")
    return lines[0].split()[-1], lines[1], mode == "BINARY", words[1].upper()


def parse_legacy(data: bytes, path: Path) -> LegacyData:
    """Everything a legacy VTK file holds. A file cut short gives what was read, with ``complete`` False."""
    cursor = _Cursor(data.lstrip(), path)
    try:
        version, title, binary, dataset = _header(cursor)
    except CutShort:
        return LegacyData(version="", title="", binary=False, dataset="", complete=False)
    cursor.binary = binary
    legacy = LegacyData(version=version, title=title, binary=binary, dataset=dataset)
    try:
        _body(cursor, legacy)
    except CutShort:
        legacy.complete = False
    return legacy


def _body(cursor: _Cursor, legacy: LegacyData) -> None:
    while (words := cursor.line(required=False)) is not None:
        keyword = words[0].upper()
        if keyword == "POINTS":
            if len(words) < 3:
                raise cursor.error(f"a POINTS line needs a count and a type, found {' '.join(words)!r}")
            n = _int(words[1], cursor, "point count")
            legacy.points = cursor.values(3 * n, words[2]).reshape(n, 3)
        elif keyword in CELL_SECTIONS:
            _cells(cursor, words, legacy)
        elif keyword == "CELL_TYPES":
            n = _int(words[1], cursor, "cell count") if len(words) > 1 else 0
            legacy.cell_types = cursor.values(n, "int")
        elif keyword == "DIMENSIONS":
            continue
        elif keyword in ("X_COORDINATES", "Y_COORDINATES", "Z_COORDINATES"):
            if len(words) < 3:
                raise cursor.error(f"a {keyword} line needs a count and a type, found {' '.join(words)!r}")
            legacy.coordinates[keyword[0].lower()] = cursor.values(_int(words[1], cursor, "count"), words[2])
        elif keyword == "FIELD":
            _field(cursor, words, legacy.field_data)
        elif keyword == "METADATA":
            _metadata(cursor)
        elif keyword in ("POINT_DATA", "CELL_DATA"):
            n = _int(words[1], cursor, f"{keyword} count") if len(words) > 1 else -1
            if n < 0:
                raise cursor.error(f"a {keyword} line needs a count")
            if keyword == "POINT_DATA" and n != legacy.n_points:
                raise cursor.error(f"POINT_DATA {n} but the file has {legacy.n_points} points")
            _attributes(cursor, n, legacy.point_data if keyword == "POINT_DATA" else legacy.cell_data)
        else:
            raise cursor.error(f"unknown section {words[0]!r}")
