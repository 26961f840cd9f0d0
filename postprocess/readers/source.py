"""The bytes of a dump file, decompressed when it is gzip (known by its magic bytes, not its name).

Every reader gets its bytes here: :func:`head` for sniffing the format, :func:`pieces` for one pass
over a file, :func:`read_all` for one-frame files. A gzip file is inflated by ISA-L (python-isal)
where installed, else by zlib, through a decompressor object: a file cut short (a run killed while
writing) gives everything up to the cut instead of an exception, and concatenated members are
followed.

Inflating and parsing overlap: :func:`pieces` inflates in a background thread (ISA-L and zlib
release the GIL) a bounded number of bytes ahead of the parser, and :func:`iter_frames
<postprocess.readers.iter_frames>` calls :func:`prepare` on the next gzip file while the current one
is parsed, so that one-frame-per-file dumps inflate file k + 1 while frame k is parsed. This is what
LPP gets from its ``gunzip -c`` pipe (another process); ``bench/dump_read.py --gzip`` measures it.
"""
from __future__ import annotations

import os
import queue
import threading
from collections.abc import Iterator
from pathlib import Path

from campaign.errors import ReadError

try:  # ISA-L inflates gzip about three times faster than zlib; zlib only where python-isal is missing
    from isal import isal_zlib as _zlib
except ImportError:
    import zlib as _zlib  # type: ignore[no-redef]

GZIP_MAGIC = b"\x1f\x8b"
#: Plain bytes read per call.
CHUNK_BYTES = 1 << 24
#: Compressed bytes inflated per call: the pieces that come out (about 300 kB) stay in the CPU cache,
#: which takes about a third less time than inflating 4 MB per call.
INFLATE_BYTES = 1 << 16
#: Pieces the background inflater may run ahead of the parser: about 40 MB, the memory it may hold.
AHEAD_PIECES = 128
#: A gzip file up to this size (compressed) may be inflated whole into memory (about 4 times as many bytes);
#: a larger one is read in pieces, so that memory holds about one frame.
WHOLE_BYTES = 1 << 24


def is_gzip(path: Path) -> bool:
    """Whether ``path`` starts with the gzip magic bytes (1f 8b)."""
    with open(path, "rb") as handle:
        return handle.read(2) == GZIP_MAGIC


def _not_gzip_error(path: Path, exc: Exception) -> ReadError:
    return ReadError(f"dump {path} is not a readable gzip file ({exc}); decompress it with gunzip to see "
                     f"what it holds")


def _inflate(path: Path, read_bytes: int = INFLATE_BYTES) -> Iterator[bytes]:
    """The decompressed pieces of the gzip file ``path``, ``read_bytes`` compressed bytes at a time.

    Members are followed one after the other; bytes after the last member that do not start another
    (zero padding, garbage) end the stream, as they do for ``gunzip``.
    """
    with open(path, "rb") as raw:
        inflater = _zlib.decompressobj(wbits=31)
        fresh = True  # the inflater has not been given a byte of its member yet
        while compressed := raw.read(read_bytes):
            while compressed:
                if fresh and not GZIP_MAGIC.startswith(compressed[:2]):
                    return
                fresh = False
                try:
                    out = inflater.decompress(compressed)
                except _zlib.error as exc:
                    raise _not_gzip_error(path, exc) from None
                if out:
                    yield out
                if not inflater.eof:
                    break
                compressed = inflater.unused_data
                inflater, fresh = _zlib.decompressobj(wbits=31), True
        if not fresh:
            try:
                tail = inflater.flush()
            except _zlib.error:
                tail = b""
            if tail:
                yield tail


def _plain(path: Path) -> Iterator[bytes]:
    with open(path, "rb") as raw:
        while chunk := raw.read(CHUNK_BYTES):
            yield chunk


class _Inflater:
    """Inflates one gzip file in a background thread, at most :data:`AHEAD_PIECES` ahead of its reader.

    A file of at most :data:`WHOLE_BYTES` is handed over whole, in one piece joined in the thread.
    """

    _END = object()

    def __init__(self, path: Path) -> None:
        self.path = path
        self.key = _key(path)
        self.whole = self.key[0] <= WHOLE_BYTES
        self._queue: queue.Queue = queue.Queue(maxsize=AHEAD_PIECES)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._work, name=f"inflate {path.name}", daemon=True)
        self._thread.start()

    def _put(self, item: object) -> bool:
        while not self._stop.is_set():
            try:
                self._queue.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def _work(self) -> None:
        try:
            if self.whole:
                if not self._put(b"".join(_inflate(self.path))):
                    return
            else:
                for piece in _inflate(self.path):
                    if not self._put(piece):
                        return
        except BaseException as exc:  # handed to the reader, which raises it in its own thread
            self._put(exc)
            return
        self._put(self._END)

    def __iter__(self) -> Iterator[bytes]:
        try:
            while True:
                item = self._queue.get()
                if item is self._END:
                    return
                if isinstance(item, BaseException):
                    raise item
                yield item
        finally:
            self.close()

    def close(self) -> None:
        """Stop the thread (it ends within 0.1 s) and let go of what it inflated."""
        self._stop.set()


_PREPARED: dict[Path, _Inflater] = {}
_LOCK = threading.Lock()


def _key(path: Path) -> tuple[int, int]:
    stat = os.stat(path)
    return stat.st_size, stat.st_mtime_ns


def prepare(path: Path) -> None:
    """Start inflating the gzip file ``path`` in the background for the next :func:`pieces` of it.

    Nothing happens for a plain file, or one already prepared.
    """
    try:
        if not is_gzip(path):
            return
    except OSError:
        return
    with _LOCK:
        if path not in _PREPARED:
            _PREPARED[path] = _Inflater(path)


def forget(path: Path) -> None:
    """Stop and drop what :func:`prepare` started for ``path`` and nobody read."""
    with _LOCK:
        inflater = _PREPARED.pop(path, None)
    if inflater is not None:
        inflater.close()


def pieces(path: Path) -> Iterator[bytes]:
    """The decompressed bytes of ``path`` in pieces (gzip known by its magic bytes).

    A gzip file is inflated in a background thread (the one :func:`prepare` started, if the file has
    not changed since). A damaged gzip stream raises :class:`~campaign.errors.ReadError`; one that is
    only cut short ends where the cut is.
    """
    with _LOCK:
        inflater = _PREPARED.pop(path, None)
    if inflater is not None and inflater.key != _key(path):
        inflater.close()
        inflater = None
    if inflater is None:
        if not is_gzip(path):
            yield from _plain(path)
            return
        inflater = _Inflater(path)
    yield from inflater


def read_all(path: Path) -> bytes:
    """The whole decompressed content of ``path`` (for one-frame files)."""
    parts = list(pieces(path))
    return parts[0] if len(parts) == 1 else b"".join(parts)


def head(path: Path, size: int = 4096) -> bytes:
    """The first ``size`` decompressed bytes of ``path`` (fewer if the file is shorter), for sniffing."""
    with open(path, "rb") as raw:
        start = raw.read(size if size > 2 else 2)
        if start[:2] != GZIP_MAGIC:
            return start[:size]
    out = bytearray()
    try:
        for piece in _inflate(path, read_bytes=1024):
            out += piece
            if len(out) >= size:
                break
    except ReadError:
        if not out:
            raise
    return bytes(out[:size])
