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

The index is one pass over the (decompressed) bytes in large chunks: ``bytes.find`` locates each
``ITEM: TIMESTEP``, only the few header lines are decoded, and ``bytes.count`` counts the atom
lines so a frame cut short by a killed run is known before anyone parses it. Reading a frame is
one ``read`` of its byte span and pandas' C parser with ``usecols`` on the asked columns only.
"""
from __future__ import annotations

import gzip
import io
import re
import zlib
from collections.abc import Iterator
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
                        f"expected ITEM: TIMESTEP / NUMBER OF ATOMS / BOX BOUNDS / ATOMS lines of `dump custom`") from None
    for key in ("timestep", "n_atoms", "columns"):
        if key not in fields:
            raise ReadError(f"dump {path}: the frame header at byte {offset} has no {key} item; "
                            f"this is not a LIGGGHTS `dump custom` text file")
    return fields


def index_frames(path: Path) -> list[FrameRef]:
    """Every frame of one text dump file, with byte offsets of the decompressed stream."""
    refs: list[FrameRef] = []
    current: dict | None = None
    buf = b""
    base = 0  # offset in the stream of buf[0]

    def close(end: int) -> None:
        nonlocal current
        assert current is not None
        refs.append(FrameRef(path=path, format=FORMAT, timestep=current["timestep"], n_atoms=current["n_atoms"],
                             offset=current["atoms_offset"], length=end - current["atoms_offset"],
                             columns=current["columns"], box=current["box"],
                             complete=current["newlines"] >= current["n_atoms"],
                             extra={"frame_offset": current["frame_offset"], "time_s": current["time_s"]}))
        current = None

    for chunk in _chunks(path):
        eof = not chunk
        buf += chunk
        i = 0
        while True:
            j = buf.find(MARK, i)
            if j < 0:
                end = len(buf) if eof else max(i, len(buf) - len(MARK) + 1)
                if current is not None:
                    current["newlines"] += buf.count(b"\n", i, end)
                i = end
                break
            if current is not None:
                current["newlines"] += buf.count(b"\n", i, j)
                close(base + j)
            k = buf.find(ATOMS, j)
            line_end = buf.find(b"\n", k) if k >= 0 else -1
            if line_end < 0:
                if not eof:
                    i = j  # header split by the chunk boundary: read on
                    break
                seen = re.match(rb"ITEM: TIMESTEP\s*\n\s*(\d+)\s*\n", buf[j:])
                step = int(seen.group(1)) if seen else (refs[-1].timestep if refs else _step_from_name(path))
                refs.append(FrameRef(path=path, format=FORMAT, timestep=step, n_atoms=0,
                                     offset=base + j, complete=False))
                i = len(buf)
                break
            fields = _parse_header(buf[j:line_end].decode("ascii", "replace"), path, base + j)
            current = {**fields, "frame_offset": base + j, "atoms_offset": base + line_end + 1, "newlines": 0}
            i = line_end + 1
        buf = buf[i:]
        base += i
    if current is not None:
        close(base + len(buf))
    if not refs:
        raise ReadError(f"dump {path} holds no frame (no 'ITEM: TIMESTEP' line); is it a `dump custom` text file?")
    return refs


class _HandleCache:
    """Keeps the last file open so frames of one multi-frame (gzip) file are read in one pass."""

    def __init__(self) -> None:
        self.path: Path | None = None
        self.handle: IO[bytes] | None = None

    def get(self, path: Path, offset: int) -> IO[bytes]:
        if self.handle is None or self.path != path or (path.name.endswith(".gz") and self.handle.tell() > offset):
            self.close()
            self.handle, self.path = _open(path), path
        return self.handle

    def close(self) -> None:
        if self.handle is not None:
            self.handle.close()
        self.handle, self.path = None, None


_HANDLES = _HandleCache()


def _read_bytes(ref: FrameRef) -> bytes:
    handle = _HANDLES.get(ref.path, ref.offset)
    try:
        handle.seek(ref.offset)
        data = handle.read(ref.length)
    finally:
        if not ref.path.name.endswith(".gz"):
            _HANDLES.close()
    return data


def read_frame(ref: FrameRef, columns: list[str] | None) -> Frame:
    """Parse the asked columns of one indexed frame with pandas' C parser."""
    names = list(ref.columns) if columns is None else columns
    for name in names:
        if name not in ref.columns:
            raise missing_column_error(name, ref.path, ref.columns)
    positions = [ref.columns.index(name) for name in names]
    order = sorted(set(positions))
    data = _read_bytes(ref)
    if ref.n_atoms == 0:
        table = pd.DataFrame({name: np.empty(0, dtype=np.int64 if name in INTEGER_COLUMNS else np.float64)
                              for name in names})
    else:
        first = data[: data.find(b"\n")]
        separator = " " if first[:1] != b" " and b"  " not in first and b"\t" not in first else r"\s+"
        dtypes = {p: (np.int64 if ref.columns[p] in INTEGER_COLUMNS else np.float64) for p in order}
        try:
            table = pd.read_csv(io.BytesIO(data), sep=separator, header=None, usecols=order, dtype=dtypes,
                                engine="c", nrows=ref.n_atoms)
        except (ValueError, pd.errors.ParserError) as exc:
            raise ReadError(f"dump {ref.path}, frame at step {ref.timestep}: atom lines cannot be parsed "
                            f"({exc}); the file is damaged or not written by `dump custom`") from None
        if len(table) != ref.n_atoms:
            raise ReadError(f"dump {ref.path}, frame at step {ref.timestep}: {len(table)} atom lines where the header "
                            f"says {ref.n_atoms}; the file is damaged: rerun the run")
        table.columns = [ref.columns[p] for p in order]
        table = table[names]
    return Frame(timestep=ref.timestep, time_s=ref.extra.get("time_s"), box=ref.box, data=table, path=ref.path)
