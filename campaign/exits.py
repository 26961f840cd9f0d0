"""How a command line ends: an exit code, and one line on stderr for an error that reaches it.

Both command lines (``cli/campaign/``, ``cli/postprocess/``) end through :func:`exit_with`:
1 when a run or a backend failed (:class:`~campaign.errors.RunError`) or a file could not be written
(:class:`~campaign.atomic.WriteError`: a full disk, a file-size limit), 2 for bad input (any other
:class:`~campaign.errors.CampaignError`, or a path that cannot be used); a reader that closes the
pipe (``campaign status DIR | head``) ends the command quietly with 0. Ctrl-C ends a command with
:func:`stopped` (exit code 130, one line, no traceback).
"""
from __future__ import annotations

import errno
import os
import sys

from campaign.atomic import WriteError
from campaign.errors import CampaignError, RunError

__all__ = ["INTERRUPTED", "exit_with", "reader_went_away", "stopped", "write_failure_words"]

#: the exit code of a command stopped by Ctrl-C (128 + SIGINT, as a shell reports it)
INTERRUPTED = 130
#: what to do when a write fails, by errno
_WRITE_ADVICE = {errno.ENOSPC: "free space on its disk (df -h {folder})",
                 errno.EDQUOT: "free space under your disk quota (quota -s)",
                 errno.EFBIG: "raise the file-size limit of this shell (ulimit -f; it is {limit}) or free space",
                 errno.EACCES: "check the permissions of {folder}", errno.EPERM: "check the permissions of {folder}",
                 errno.EROFS: "the disk of {folder} is read-only: write the campaign on another one"}


def _file_size_limit() -> str:
    import resource

    soft, _hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    return "unlimited" if soft == resource.RLIM_INFINITY else f"{soft:,} bytes"


def write_failure_words(exc: WriteError) -> str:
    """One sentence: which file could not be written, why, that nothing finished is lost, and what to do."""
    folder = os.path.dirname(str(exc.filename)) or "."
    advice = _WRITE_ADVICE.get(exc.errno or 0, "check the free space and the permissions of {folder}")
    if exc.errno == errno.EFBIG:
        advice = advice.format(limit=_file_size_limit())
    return (f"cannot write {exc.filename}: {exc.strerror or exc}; it holds what it held before (every write is "
            f"atomic) and the files written before it are kept: {advice.format(folder=folder)}, then run the "
            f"command again")


def stopped(prog: str, what: str = "") -> int:
    """Say in one line that Ctrl-C stopped ``prog`` (and ``what`` was kept); return :data:`INTERRUPTED`."""
    kept = what or "every file written so far is whole (each write is atomic)"
    print(f"{prog}: stopped (Ctrl-C): {kept}; run the command again to finish", file=sys.stderr)
    return INTERRUPTED


def reader_went_away() -> int:
    """Point stdout at /dev/null (so the interpreter's final flush cannot fail too) and return exit code 0."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    return 0


def exit_with(prog: str, exc: CampaignError | OSError) -> int:
    """Say what ``exc`` means in one line on stderr, prefixed by ``prog``; return the exit code."""
    if isinstance(exc, BrokenPipeError):
        return reader_went_away()
    if isinstance(exc, RunError):
        print(f"{prog}: failed: {exc}", file=sys.stderr)
        return 1
    if isinstance(exc, CampaignError):
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    if isinstance(exc, WriteError):
        print(f"{prog}: failed: {write_failure_words(exc)}", file=sys.stderr)
        return 1
    where = f" {exc.filename}" if exc.filename else ""  # a path that is a folder, a file, unwritable, a full disk
    print(f"{prog}: error: cannot use{where}: {exc.strerror or exc}; check the path and its permissions",
          file=sys.stderr)
    return 2
