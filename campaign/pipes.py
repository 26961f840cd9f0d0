"""Command lines piped into ``head`` or ``less`` end quietly when the reader closes the pipe."""
from __future__ import annotations

import os
import sys


def reader_went_away() -> int:
    """Point stdout at /dev/null (so the interpreter's final flush cannot fail too) and return exit code 0."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    return 0
