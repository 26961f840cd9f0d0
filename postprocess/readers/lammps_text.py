"""LIGGGHTS / LAMMPS text ``dump custom`` files: one or many frames per file, plain or ``.gz``.

A frame is::

    ITEM: TIMESTEP
    10500
    ITEM: NUMBER OF ATOMS
    60
    ITEM: BOX BOUNDS ff pp ff
    -0.003 0.003
    0 0.0012
    0 0.004
    ITEM: ATOMS id type x y z vx vy vz radius mass
    27 1 -0.000747339 0.000306903 ...

Reading is one pass per file. A plain file is memory-mapped: a one-byte search locates each
``ITEM: TIMESTEP`` (the index of frames by byte offset), only the few header lines are decoded,
and the frame's atom lines are copied out of the map once and parsed. A gzip file (known by its
magic bytes, whatever its name) is inflated once, in pieces, by :mod:`postprocess.readers.source`
(ISA-L where python-isal is installed, in a background thread), and each frame is parsed as soon as
the next header (or the end) closes it. The file name is free: LIGGGHTS users write
``post/dump*.liggghts``, ``dump.packing`` or ``dump.*.txt`` alike.

Atom lines split by single spaces, as LIGGGHTS writes them, are parsed by polars' CSV reader: it
skips the fields it is not asked for without converting them and converts the asked ones to int64
or float64. Any other layout (aligned columns, tabs) goes to pandas' C parser with a whitespace
separator. A frame is complete when it has its ``NUMBER OF ATOMS`` lines and ends with a newline;
a frame cut short by a killed run (the last of its file) is reported as such (``complete=False``)
and never parsed into half a table. A frame holding more atom lines than its ``NUMBER OF ATOMS``, or
fewer when another frame follows it, is a :class:`~campaign.errors.ReadError` naming both counts:
it is never read as the count says. The DataFrames own writable copies of the numbers.
"""
from __future__ import annotations

import io
import mmap
import re
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import polars as pl

from campaign.errors import ReadError
from postprocess.readers import source
from postprocess.readers.base import (INTEGER_COLUMNS, Box, Frame, FrameRef, Select, column_dtype,
                                      missing_column_error, select_all, step_in_name)

FORMAT = "lammps_text"
MARK = b"ITEM: TIMESTEP"
ATOMS = b"ITEM: ATOMS"


def _find_mark(view: bytes | bytearray | mmap.mmap, start: int) -> int:
    """Offset of the next ``ITEM: TIMESTEP`` at or after ``start``, or -1.

    LIGGGHTS writes numbers in atom lines (``%g``: ``nan`` and ``inf`` in lower case), which hold no
    capital I, so a search for that one byte (memchr) crosses them at memory speed and stops at the
    ``ITEM:`` lines, where the whole mark is compared (a stop anywhere else only costs a compare).
    A search for the whole mark is about seven times slower over a frame of 50,000 atoms.
    """
    while (i := view.find(b"I", start)) >= 0:
        if view[i:i + len(MARK)] == MARK:
            return i
        start = i + 1
    return -1


def _count_lines(view: bytes | bytearray | mmap.mmap, start: int, end: int) -> int:
    """The number of newlines in ``view[start:end]``, counted without copying the span."""
    if end <= start:
        return 0
    return int(np.count_nonzero(np.frombuffer(view, np.uint8, end - start, start) == 0x0A))


def _step_from_name(path: Path) -> int:
    parts = step_in_name(path)
    return parts[1] if parts else -1


def _parse_header(text: str, path: Path, offset: int) -> dict:
    """Fields of one frame header (everything from ITEM: TIMESTEP to the ITEM: ATOMS line)."""
    lines = text.splitlines()
    fields: dict = {"box": None, "time_s": None}
    i = 0
    try:
        while i < len(lines):
            line = lines[i].strip()
            if line == "ITEM: TIMESTEP":
                fields["timestep"] = int(lines[i + 1].split()[0])
                i += 2
            elif line == "ITEM: TIME":
                fields["time_s"] = float(lines[i + 1].split()[0])
                i += 2
            elif line == "ITEM: NUMBER OF ATOMS":
                fields["n_atoms"] = int(lines[i + 1].split()[0])
                i += 2
            elif line.startswith("ITEM: BOX BOUNDS"):
                words = line.split()[3:]
                flags = [w for w in words if w not in ("xy", "xz", "yz")]
                bounds = [[float(v) for v in lines[i + 1 + k].split()[:2]] for k in range(3)]
                fields["box"] = Box(lo=(bounds[0][0], bounds[1][0], bounds[2][0]),
                                    hi=(bounds[0][1], bounds[1][1], bounds[2][1]), boundary=" ".join(flags))
                i += 4
            elif line.startswith("ITEM: ATOMS"):
                fields["columns"] = tuple(line.split()[2:])
                i += 1
            else:
                i += 1
    except (IndexError, ValueError) as exc:
        raise ReadError(f"dump {path}: the frame header at byte {offset} cannot be read ({exc}); "
                        f"expected ITEM: TIMESTEP / NUMBER OF ATOMS / BOX BOUNDS / ATOMS lines of `dump custom`"
                        ) from None
    for key in ("timestep", "n_atoms", "columns"):
        if key not in fields:
            raise ReadError(f"dump {path}: the frame header at byte {offset} has no {key} item; "
                            f"this is not a LIGGGHTS `dump custom` text file")
    if fields["n_atoms"] < 0:
        raise ReadError(f"dump {path}: the frame at step {fields['timestep']} says NUMBER OF ATOMS "
                        f"{fields['n_atoms']}, a negative count; the file is damaged")
    return fields


def first_timestep(path: Path) -> int:
    """The time step of the first frame of ``path``, from its first bytes only (for ordering files)."""
    head = source.head(path, 4096)
    seen = re.match(rb"\s*ITEM: TIMESTEP\s*\n\s*(\d+)", head)
    return int(seen.group(1)) if seen else _step_from_name(path)


def _columns_to_read(ref: FrameRef, columns: list[str] | None) -> list[str]:
    names = list(ref.columns) if columns is None else columns
    for name in names:
        if name not in ref.columns:
            raise missing_column_error(name, ref.path, ref.columns)
    return names


def _numpy_type(column: str) -> type:
    return column_dtype(column)


def _read_single_spaced(block: bytes, n_fields: int, order: list[int], ref: FrameRef) -> list[np.ndarray]:
    """Columns ``order`` of atom lines whose fields are split by one space, read by polars.

    polars finds the separators without tokenising the fields it is not asked for and converts only
    the asked ones: on four of LIGGGHTS' ten columns about twice as fast as pandas' C parser, whose
    tokeniser alone takes longer than that. ``n_fields`` counts LIGGGHTS' trailing space as an empty
    last field, typed as text and never read. Fields are named after the dump's columns, so that
    polars' messages name the column of a value it cannot parse. One line more than
    ``NUMBER OF ATOMS`` is read, to see whether the frame holds more.
    """
    names = list(ref.columns) if len(set(ref.columns)) == len(ref.columns) else [f"column {i + 1}" for i in
                                                                                  range(len(ref.columns))]
    names += [f"(trailing field {i + 1})" for i in range(n_fields - len(names))]
    schema = {name: (pl.String if i >= len(ref.columns) else
                     pl.Int64 if ref.columns[i] in INTEGER_COLUMNS else pl.Float64) for i, name in enumerate(names)}
    table = pl.read_csv(block, has_header=False, separator=" ", quote_char=None, columns=order, schema=schema,
                        n_rows=ref.n_atoms + 1)
    arrays = []
    for position in order:
        series = table.get_column(names[position])
        if series.null_count():
            raise ValueError(f"{series.null_count()} atom line(s) with no value in column {ref.columns[position]}")
        arrays.append(series.to_numpy(writable=True))
    return arrays


def _read_whitespace(block: bytes, order: list[int], ref: FrameRef) -> list[np.ndarray]:
    """Columns ``order`` of atom lines split by any run of blanks (aligned columns, tabs), by pandas."""
    table = pd.read_csv(io.BytesIO(block), sep=r"\s+", header=None, usecols=order, engine="c",
                        nrows=ref.n_atoms + 1, dtype={p: _numpy_type(ref.columns[p]) for p in order},
                        na_filter=False)
    return [table[p].to_numpy() for p in order]


def _atom_lines(block: bytes | bytearray | mmap.mmap, start: int = 0, end: int | None = None) -> int:
    """The number of non-blank lines in ``block[start:end]`` (for messages: it is slow)."""
    return sum(1 for line in bytes(block[start:end]).splitlines() if line.strip())


def count_error(ref: FrameRef, n_lines: int) -> ReadError:
    """The error for a frame whose atom lines disagree with its ``NUMBER OF ATOMS``."""
    return ReadError(f"dump {ref.path}, frame at step {ref.timestep}: ITEM: NUMBER OF ATOMS says {ref.n_atoms} "
                     f"but the frame holds {n_lines} atom lines; the file is damaged or was edited: rerun the "
                     f"run, or correct the count")


def _parse_atoms(block: bytes, ref: FrameRef, names: list[str]) -> pd.DataFrame | None:
    """The columns ``names`` of the atom lines ``block`` (ending with a newline); None if it holds fewer
    than ``ref.n_atoms`` lines, a ReadError if it holds more."""
    if ref.n_atoms == 0 or len(block) < 2 or not block[:64].strip():
        if block.strip():  # only for a frame of no atoms, or one whose first 64 bytes are blank
            if ref.n_atoms == 0:
                raise count_error(ref, _atom_lines(block))
        elif ref.n_atoms:
            return None
        else:
            return pd.DataFrame({name: np.empty(0, dtype=_numpy_type(name)) for name in names})
    first = block[:block.find(b"\n")]
    n_values = len(first.split())
    if n_values != len(ref.columns):
        raise ReadError(f"dump {ref.path}, frame at step {ref.timestep}: the first atom line holds {n_values} "
                        f"values but the ITEM: ATOMS line names {len(ref.columns)} columns "
                        f"({' '.join(ref.columns)}); the file is damaged or not written by `dump custom`")
    order = sorted({ref.columns.index(name) for name in names}) or [0]
    try:
        if first[:1] != b" " and b"  " not in first and b"\t" not in first:
            arrays = _read_single_spaced(block, first.count(b" ") + 1, order, ref)
        else:
            arrays = _read_whitespace(block, order, ref)
    except (ValueError, OverflowError, pd.errors.ParserError, pl.exceptions.PolarsError) as exc:
        reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise ReadError(f"dump {ref.path}, frame at step {ref.timestep}: atom lines cannot be parsed "
                        f"({reason}); the file is damaged or not written by `dump custom`") from None
    if len(arrays[0]) > ref.n_atoms:
        raise count_error(ref, _atom_lines(block))
    if len(arrays[0]) < ref.n_atoms:
        return None
    by_position = dict(zip(order, arrays))
    return pd.DataFrame({name: by_position[ref.columns.index(name)] for name in names}, copy=False)


def _parse_span(view: bytes | bytearray | mmap.mmap, start: int, end: int, ref: FrameRef,
                names: list[str]) -> pd.DataFrame | None:
    """Parse the atom lines ``view[start:end]``, copied out once; None if the frame is cut short."""
    if ref.n_atoms and (end <= start or view[end - 1] != 0x0A):  # the file ends inside an atom line
        return None
    block = bytes(memoryview(view)[start:end]) if isinstance(view, bytearray) else view[start:end]
    return _parse_atoms(block, ref, names)


def _frame_at(view: bytes | bytearray | mmap.mmap, atoms: int, end: int, ref: FrameRef, fields: dict,
              columns: list[str] | None, select: Select, last_in_file: bool) -> tuple[FrameRef, Frame | None]:
    """One frame whose atom lines are ``view[atoms:end]``: parsed when selected, else its lines counted.

    A frame with fewer lines than it says is cut short when it is the last of its file (a killed run),
    and an error when another frame follows it.
    """
    frame = None
    if select(ref):
        table = _parse_span(view, atoms, end, ref, _columns_to_read(ref, columns))
        if table is not None:
            return ref, Frame(timestep=ref.timestep, time_s=fields["time_s"], box=ref.box, data=table, path=ref.path)
    else:
        ends_a_line = end == atoms or view[end - 1] == 0x0A
        n_lines = _count_lines(view, atoms, end)
        if n_lines > ref.n_atoms:
            raise count_error(ref, _atom_lines(view, atoms, end))
        if ends_a_line and n_lines == ref.n_atoms:
            return ref, frame
    if not last_in_file:
        raise count_error(ref, _atom_lines(view, atoms, end))
    return replace(ref, complete=False, extra={**ref.extra, "atom_lines": _atom_lines(view, atoms, end)}), None


def _cut_header(view: bytes | bytearray | mmap.mmap, j: int, path: Path, offset: int) -> FrameRef:
    """The ref of a frame whose header the file ends inside."""
    seen = re.match(rb"ITEM: TIMESTEP\s*\n\s*(\d+)\s*\n", bytes(view[j:j + 64]))
    step = int(seen.group(1)) if seen else _step_from_name(path)
    return FrameRef(path=path, format=FORMAT, timestep=step, n_atoms=0, offset=offset, complete=False)


def iter_file(path: Path, columns: list[str] | None,
              select: Select = select_all) -> Iterator[tuple[FrameRef, Frame | None]]:
    """Every frame of one file in one pass: ``(ref, frame)``, ``frame`` parsed when ``select(ref)``.

    A frame cut short comes with ``ref.complete`` False and ``frame`` None. The (decompressed) bytes
    are read once, in large pieces; a frame is parsed as soon as the next ``ITEM: TIMESTEP`` or the
    end of the file closes it, so memory holds about one frame.
    """
    if not source.is_gzip(path):
        yield from _iter_plain_file(path, columns, select)
        return
    if path.stat().st_size <= source.WHOLE_BYTES:  # inflated whole: parsed as a plain file's map is
        data = source.read_all(path)
        yield from _iter_view(data, len(data), path, columns, select)
        return
    buf = bytearray()
    base = 0  # offset in the stream of buf[0]
    fields: dict | None = None  # header of the frame being read
    atoms = 0  # index in buf where its atom lines start
    search_from = 0
    pieces = source.pieces(path)
    eof = False
    while not eof:
        chunk = next(pieces, b"")
        eof = not chunk
        buf += chunk
        while True:
            if fields is None:
                j = _find_mark(buf, search_from)
                if j < 0:
                    if eof:
                        break
                    drop = max(0, len(buf) - len(MARK) + 1)
                    del buf[:drop]
                    base += drop
                    search_from = 0
                    break
                k = buf.find(ATOMS, j)
                line_end = buf.find(b"\n", k) if k >= 0 else -1
                if line_end < 0:  # the header is not all here
                    if eof:
                        yield _cut_header(buf, j, path, base + j), None
                        break
                    del buf[:j]
                    base += j
                    search_from = 0
                    break
                fields = _parse_header(buf[j:line_end].decode("ascii", "replace"), path, base + j)
                fields["frame_offset"] = base + j
                atoms = search_from = line_end + 1
            j = _find_mark(buf, search_from)
            if j < 0 and not eof:
                search_from = max(atoms, len(buf) - len(MARK) + 1)
                break
            end = len(buf) if j < 0 else j
            ref = FrameRef(path=path, format=FORMAT, timestep=fields["timestep"], n_atoms=fields["n_atoms"],
                           offset=base + atoms, length=end - atoms, columns=fields["columns"], box=fields["box"],
                           extra={"frame_offset": fields["frame_offset"], "time_s": fields["time_s"]})
            yield _frame_at(buf, atoms, end, ref, fields, columns, select, last_in_file=j < 0)
            del buf[:end]
            base += end
            fields, search_from = None, 0
            if j < 0:
                break


def _iter_plain_file(path: Path, columns: list[str] | None,
                     select: Select) -> Iterator[tuple[FrameRef, Frame | None]]:
    """:func:`iter_file` for an uncompressed file: frames found in a memory map, each copied out once and parsed."""
    with open(path, "rb") as handle:
        size = handle.seek(0, 2)
        if size == 0:
            return
        with mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ) as view:
            yield from _iter_view(view, size, path, columns, select)


def _iter_view(view: bytes | mmap.mmap, size: int, path: Path, columns: list[str] | None,
               select: Select) -> Iterator[tuple[FrameRef, Frame | None]]:
    """:func:`iter_file` over the whole (decompressed) content ``view`` of a file."""
    position = 0
    while (j := _find_mark(view, position)) >= 0:
        k = view.find(ATOMS, j)
        line_end = view.find(b"\n", k) if k >= 0 else -1
        if line_end < 0:  # the header is cut short
            yield _cut_header(view, j, path, j), None
            return
        fields = _parse_header(view[j:line_end].decode("ascii", "replace"), path, j)
        atoms = line_end + 1
        following = _find_mark(view, atoms)
        end = size if following < 0 else following
        ref = FrameRef(path=path, format=FORMAT, timestep=fields["timestep"], n_atoms=fields["n_atoms"],
                       offset=atoms, length=end - atoms, columns=fields["columns"], box=fields["box"],
                       extra={"frame_offset": j, "time_s": fields["time_s"]})
        yield _frame_at(view, atoms, end, ref, fields, columns, select, last_in_file=following < 0)
        position = end


def index_frames(path: Path) -> list[FrameRef]:
    """Every frame of one text dump file, with byte offsets in the decompressed stream."""
    refs = [ref for ref, _ in iter_file(path, None, select=lambda ref: False)]
    if not refs:
        raise ReadError(f"dump {path} holds no frame (no 'ITEM: TIMESTEP' line); is it a `dump custom` text file?")
    return refs


def _span(path: Path, offset: int, length: int) -> bytes:
    """``length`` bytes of the decompressed stream of ``path`` from ``offset``."""
    if not source.is_gzip(path):
        with open(path, "rb") as handle:
            handle.seek(offset)
            return handle.read(length)
    out = bytearray()
    position = 0
    for piece in source.pieces(path):
        if position + len(piece) > offset:
            out += piece[max(0, offset - position):]
            if len(out) >= length:
                break
        position += len(piece)
    return bytes(out[:length])


def read_frame(ref: FrameRef, columns: list[str] | None) -> Frame:
    """Parse the asked columns of one indexed frame (random access by byte offset)."""
    data = _span(ref.path, ref.offset, ref.length)
    table = _parse_span(data, 0, len(data), ref, _columns_to_read(ref, columns))
    if table is None:
        raise ReadError(f"frame at step {ref.timestep} of {ref.path} is cut short; rerun the run or delete that file")
    return Frame(timestep=ref.timestep, time_s=ref.extra.get("time_s"), box=ref.box, data=table, path=ref.path)
