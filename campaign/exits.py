"""How a command line ends: an exit code, and one line on stderr for an error that reaches it.

Both command lines (``cli/campaign/``, ``cli/postprocess/``) end through :func:`exit_with`:
1 when a run or a backend failed (:class:`~campaign.errors.RunError`), 2 for bad input (any other
:class:`~campaign.errors.CampaignError`, or a path that cannot be used); a reader that closes the
pipe (``campaign status DIR | head``) ends the command quietly with 0.
"""
from __future__ import annotations

import os
import sys

from campaign.errors import CampaignError, RunError

__all__ = ["exit_with", "reader_went_away"]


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
    where = f" {exc.filename}" if exc.filename else ""  # a path that is a folder, a file, unwritable, a full disk
    print(f"{prog}: error: cannot use{where}: {exc.strerror or exc}; check the path and its permissions",
          file=sys.stderr)
    return 2
