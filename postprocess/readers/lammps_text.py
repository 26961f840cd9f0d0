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

Reading is one pass per file. A plain file is memory-mapped: ``find`` locates each
``ITEM: TIMESTEP`` (the index of frames by byte offset), only the few header lines are decoded, and
pandas' C parser reads the asked columns (``usecols``, fixed dtypes, no NA detection) straight from
the file at the frame's offset. A ``.gz`` file is inflated once, in large chunks, and each frame is
parsed as soon as the next header (or the end) closes it. A frame is complete when it has its
``NUMBER OF ATOMS`` lines and ends with a newline; a frame cut short by a killed run is reported
as such (``complete=False``) and never parsed into half a table.
"""
from __future__ import annotations

import gzip
import io
import mmap
import re
import zlib
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import IO

import numpy as np
import pandas as pd

from campaign.errors import ReadError
from postprocess.readers import Box, Frame, FrameRef, missing_column_error

FORMAT = "lammps_text"
MARK = b"ITEM: TIMESTEP"
ATOMS = b"ITEM: ATOMS"
CHUNK_BYTES = 1 << 24
#: Columns LIGGGHTS writes as integers; every other column is read as float64.
INTEGER_COLUMNS = frozenset({"id", "type", "mol", "id_multisphere", "ix", "iy", "iz", "proc", "procp1"})


def _open(path: Path) -> IO[bytes]:
    if path.name.endswith(".gz"):
        return gzip.open(path, "rb")  # type: ignore[return-value]
    return open(path, "rb")


def _chunks(path: Path) -> Iterator[bytes]:
    """The decompressed bytes of ``path`` in large chunks, then one empty chunk.

    A ``.gz`` file is decompressed with zlib directly, so a file cut short (a killed run)
    yields everything up to the cut instead of raising; concatenated gzip members are followed.
    """
    with open(path, "rb") as raw:
        if not path.name.endswith(".gz"):
            while chunk := raw.read(CHUNK_BYTES):
                yield chunk
            yield b""
            return
        inflater = zlib.decompressobj(wbits=31)
        while compressed := raw.read(CHUNK_BYTES // 4):
            try:
                while compressed:
                    out = inflater.decompress(compressed)
                    if out:
                        yield out
                    compressed = inflater.unused_data if inflater.eof else b""
                    if inflater.eof:
                        inflater = zlib.decompressobj(wbits=31)
            except zlib.error as exc:
                raise ReadError(f"dump {path} is not a readable gzip file ({exc}); "
                                f"decompress it with gunzip to see what it holds") from None
        tail = inflater.flush()
        if tail:
            yield tail
        yield b""


def _step_from_name(path: Path) -> int:
    digits = re.findall(r"\d+", path.name)
    return int(digits[-1]) if digits else -1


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
    return fields


def first_timestep(path: Path) -> int:
    """The time step of the first frame of ``path``, from its first bytes only (for ordering files)."""
    with (gzip.open(path, "rb") if path.name.endswith(".gz") else open(path, "rb")) as handle:
        try:
            head = handle.read(4096)
        except (OSError, EOFError):
            head = b""
    seen = re.match(rb"\s*ITEM: TIMESTEP\s*\n\s*(\d+)", head)
    return int(seen.group(1)) if seen else _step_from_name(path)


def _columns_to_read(ref: FrameRef, columns: list[str] | None) -> list[str]:
    names = list(ref.columns) if columns is None else columns
    for name in names:
        if name not in ref.columns:
            raise missing_column_error(name, ref.path, ref.columns)
    return names


def _parse_atoms(source: IO[bytes], first_line: bytes, ref: FrameRef, names: list[str]) -> pd.DataFrame | None:
    """The columns ``names`` of the next ``ref.n_atoms`` lines of ``source``; None if there are fewer."""
    if ref.n_atoms == 0:
        return pd.DataFrame({name: np.empty(0, dtype=np.int64 if name in INTEGER_COLUMNS else np.float64)
                             for name in names})
    order = sorted({ref.columns.index(name) for name in names})
    plain = first_line[:1] != b" " and b"  " not in first_line and b"\t" not in first_line
    dtypes = {p: (np.int64 if ref.columns[p] in INTEGER_COLUMNS else np.float64) for p in order}
    try:
        table = pd.read_csv(source, sep=" " if plain else r"\s+", header=None, usecols=order, dtype=dtypes,
                            engine="c", nrows=ref.n_atoms, na_filter=False)
    except (ValueError, pd.errors.ParserError) as exc:
        raise ReadError(f"dump {ref.path}, frame at step {ref.timestep}: atom lines cannot be parsed "
                        f"({exc}); the file is damaged or not written by `dump custom`") from None
    if len(table) < ref.n_atoms:
        return None
    table.columns = [ref.columns[p] for p in order]
    return table if list(table.columns) == names else table[names]


def _parse_span(view: bytes | bytearray | mmap.mmap, start: int, end: int, ref: FrameRef,
                names: list[str]) -> pd.DataFrame | None:
    """Parse the atom lines ``view[start:end]``; None if the frame is cut short."""
    if ref.n_atoms and (end <= start or view[end - 1] != 0x0A):  # the file ends inside an atom line
        return None
    newline = view.find(b"\n", start, end)
    return _parse_atoms(io.BytesIO(view[start:end]), bytes(view[start:newline]), ref, names)


Select = Callable[[FrameRef], bool]


def iter_file(path: Path, columns: list[str] | None,
              select: Select = lambda ref: True) -> Iterator[tuple[FrameRef, Frame | None]]:
    """Every frame of one file in one pass: ``(ref, frame)``, ``frame`` parsed when ``select(ref)``.

    A frame cut short comes with ``ref.complete`` False and ``frame`` None. The (decompressed) bytes
    are read once, in large chunks; a frame is parsed as soon as the next ``ITEM: TIMESTEP`` or the
    end of the file closes it, so memory holds about one frame.
    """
    if not path.name.endswith(".gz"):
        yield from _iter_plain_file(path, columns, select)
        return
    buf = bytearray()
    base = 0  # offset in the stream of buf[0]
    fields: dict | None = None  # header of the frame being read
    atoms = 0  # index in buf where its atom lines start
    search_from = 0
    for chunk in _chunks(path):
        eof = not chunk
        buf += chunk
        while True:
            if fields is None:
                j = buf.find(MARK, search_from)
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
                        seen = re.match(rb"ITEM: TIMESTEP\s*\n\s*(\d+)\s*\n", bytes(buf[j:j + 64]))
                        step = int(seen.group(1)) if seen else _step_from_name(path)
                        yield FrameRef(path=path, format=FORMAT, timestep=step, n_atoms=0, offset=base + j,
                                       complete=False), None
                        break
                    del buf[:j]
                    base += j
                    search_from = 0
                    break
                fields = _parse_header(buf[j:line_end].decode("ascii", "replace"), path, base + j)
                fields["frame_offset"] = base + j
                atoms = search_from = line_end + 1
            j = buf.find(MARK, search_from)
            if j < 0 and not eof:
                search_from = max(atoms, len(buf) - len(MARK) + 1)
                break
            end = len(buf) if j < 0 else j
            ref = FrameRef(path=path, format=FORMAT, timestep=fields["timestep"], n_atoms=fields["n_atoms"],
                           offset=base + atoms, length=end - atoms, columns=fields["columns"], box=fields["box"],
                           extra={"frame_offset": fields["frame_offset"], "time_s": fields["time_s"]})
            frame = None
            if select(ref):
                table = _parse_span(buf, atoms, end, ref, _columns_to_read(ref, columns))
                if table is None:
                    ref = replace(ref, complete=False)
                else:
                    frame = Frame(timestep=ref.timestep, time_s=fields["time_s"], box=ref.box, data=table, path=path)
            elif buf.count(b"\n", atoms, end) < ref.n_atoms:
                ref = replace(ref, complete=False)
            yield ref, frame
            del buf[:end]
            base += end
            fields, search_from = None, 0
            if j < 0:
                break
        if eof:
            break


def _iter_plain_file(path: Path, columns: list[str] | None,
                     select: Select) -> Iterator[tuple[FrameRef, Frame | None]]:
    """:func:`iter_file` for an uncompressed file: frames found in a memory map, parsed from the file."""
    with open(path, "rb") as handle:
        size = handle.seek(0, 2)
        if size == 0:
            return
        with mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ) as view:
            position = 0
            while (j := view.find(MARK, position)) >= 0:
                k = view.find(ATOMS, j)
                line_end = view.find(b"\n", k) if k >= 0 else -1
                if line_end < 0:  # the header is cut short
                    seen = re.match(rb"ITEM: TIMESTEP\s*\n\s*(\d+)\s*\n", view[j:j + 64])
                    step = int(seen.group(1)) if seen else _step_from_name(path)
                    yield FrameRef(path=path, format=FORMAT, timestep=step, n_atoms=0, offset=j, complete=False), None
                    return
                fields = _parse_header(view[j:line_end].decode("ascii", "replace"), path, j)
                atoms = line_end + 1
                following = view.find(MARK, atoms)
                end = size if following < 0 else following
                ref = FrameRef(path=path, format=FORMAT, timestep=fields["timestep"], n_atoms=fields["n_atoms"],
                               offset=atoms, length=end - atoms, columns=fields["columns"], box=fields["box"],
                               extra={"frame_offset": j, "time_s": fields["time_s"]})
                frame = None
                ends_a_line = end == atoms or view[end - 1] == 0x0A
                if select(ref):
                    names = _columns_to_read(ref, columns)
                    table = None
                    if ends_a_line:
                        handle.seek(atoms)
                        table = _parse_atoms(handle, view[atoms:view.find(b"\n", atoms, end)], ref, names)
                    if table is None:
                        ref = replace(ref, complete=False)
                    else:
                        frame = Frame(timestep=ref.timestep, time_s=fields["time_s"], box=ref.box, data=table,
                                      path=path)
                elif not ends_a_line or view[atoms:end].count(b"\n") < ref.n_atoms:
                    ref = replace(ref, complete=False)
                yield ref, frame
                position = end


def index_frames(path: Path) -> list[FrameRef]:
    """Every frame of one text dump file, with byte offsets in the decompressed stream."""
    refs = [ref for ref, _ in iter_file(path, None, select=lambda ref: False)]
    if not refs:
        raise ReadError(f"dump {path} holds no frame (no 'ITEM: TIMESTEP' line); is it a `dump custom` text file?")
    return refs


def read_frame(ref: FrameRef, columns: list[str] | None) -> Frame:
    """Parse the asked columns of one indexed frame (random access by byte offset)."""
    with _open(ref.path) as handle:
        handle.seek(ref.offset)
        data = handle.read(ref.length)
    table = _parse_span(data, 0, len(data), ref, _columns_to_read(ref, columns))
    if table is None:
        raise ReadError(f"frame at step {ref.timestep} of {ref.path} is cut short; rerun the run or delete that file")
    return Frame(timestep=ref.timestep, time_s=ref.extra.get("time_s"), box=ref.box, data=table, path=ref.path)
