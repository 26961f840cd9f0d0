"""Atomic file writes: a reader sees the old file or the new one, never half of one.

Every file campaign writes goes through here (write to a temporary file in the same folder,
fsync, then ``os.replace``), so a crash or Ctrl-C never leaves a half-written manifest, deck,
state or result. A write that fails (a full disk, a file-size limit, no permission) raises
:class:`WriteError` naming the file it was writing; that file is as it was before, and the temporary
file is removed.
"""
from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from contextlib import nullcontext
from pathlib import Path
from typing import Any, ContextManager


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: Files get the mode an ordinary open() would give (0666 less the umask), not mkstemp's 0600, so a
#: group sharing a campaign folder on a cluster can read its manifest, decks and results.
FILE_MODE = 0o666 & ~_current_umask()


class WriteError(OSError):
    """A file could not be written (``filename`` is the file meant, never the temporary one): it holds what it held
    before, or does not exist."""


def _failed(path: Path, exc: OSError) -> WriteError:
    """``exc`` as a :class:`WriteError` naming ``path`` (the file being written, not its temporary copy)."""
    if isinstance(exc, WriteError):
        return exc
    return WriteError(exc.errno, exc.strerror or str(exc), str(path))


def _discard(tmp: str) -> None:
    """Remove the temporary file of a write that failed (it may be gone already)."""
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass


def write_bytes(path: Path, payload: bytes) -> None:
    """Write ``payload`` to ``path`` atomically, creating parent folders."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise _failed(path, exc) from exc
    try:
        os.fchmod(fd, FILE_MODE)
        with os.fdopen(fd, "wb") as handle:
            handle.write(payload)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        _discard(tmp)
        raise _failed(path, exc) from exc
    except BaseException:
        _discard(tmp)
        raise


def write_with(path: Path, write: Callable[[Path], None]) -> None:
    """Let ``write(tmp)`` write a file (a library that wants a path: meshio, polars), then move it to ``path``."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
        os.close(fd)
    except OSError as exc:
        raise _failed(path, exc) from exc
    try:
        write(Path(tmp))
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except OSError as exc:
        _discard(tmp)
        raise _failed(path, exc) from exc
    except BaseException:
        _discard(tmp)
        raise


def write_text(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))


def write_json(path: Path, obj: Any) -> None:
    """Write ``obj`` as indented, key-sorted JSON atomically (stable bytes for stable input)."""
    write_text(path, json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n")


def write_if_changed(path: Path, text: str) -> bool:
    """Write ``text`` atomically unless ``path`` already holds exactly it; return whether it wrote."""
    path = Path(path)
    if path.is_file() and path.read_text(encoding="utf-8") == text:
        return False
    write_text(path, text)
    return True


class Replacement:
    """A text file written line by line and put in place atomically at the end (a large manifest, streamed).

    ``with Replacement(path) as handle: handle.write(...)``; on success the new text replaces ``path``,
    unless ``path`` already holds exactly it (then nothing changes: :attr:`changed` is False); on an
    error the temporary file is removed and ``path`` stays as it was.
    """

    def __init__(self, path: Path, guard: Callable[[], ContextManager[Any]] | None = None) -> None:
        self.path = Path(path)
        self.guard = guard  # held while the file is put in place (campaign plan: the claim lock)
        self.changed = False
        self._tmp: str | None = None
        self._handle: Any = None

    def __enter__(self) -> Any:
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd, self._tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.", suffix=".tmp")
        except OSError as exc:
            raise _failed(self.path, exc) from exc
        os.fchmod(fd, FILE_MODE)
        self._handle = os.fdopen(fd, "w", encoding="utf-8", newline="")
        return self._handle

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        assert self._tmp is not None
        try:
            if exc_type is None:
                self._handle.flush()
                os.fsync(self._handle.fileno())
            self._handle.close()
            if exc_type is None and not _same_bytes(Path(self._tmp), self.path):
                with self.guard() if self.guard is not None else nullcontext():
                    os.replace(self._tmp, self.path)
                self.changed = True
        except OSError as error:
            raise _failed(self.path, error) from error
        finally:
            if os.path.exists(self._tmp):
                os.unlink(self._tmp)


def _same_bytes(a: Path, b: Path, chunk: int = 1 << 20) -> bool:
    try:
        if a.stat().st_size != b.stat().st_size:
            return False
        with a.open("rb") as left, b.open("rb") as right:
            while True:
                one, two = left.read(chunk), right.read(chunk)
                if one != two:
                    return False
                if not one:
                    return True
    except FileNotFoundError:
        return False
