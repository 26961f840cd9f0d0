"""The one place that starts external programs (liggghts, mpirun, sbatch, squeue, scancel, ...).

Tests that need a failure the real program cannot produce on demand replace :data:`RUNNER`
(``monkeypatch.setattr(campaign.shell, "RUNNER", fake)``); everything else calls the real programs.
"""
from __future__ import annotations

import os
import shutil
import subprocess
from functools import lru_cache
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from campaign.errors import RunError


def _run(argv: Sequence[str], *, cwd: Path | None = None, env: Mapping[str, str] | None = None,
         timeout: float | None = None, input_text: str | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(list(argv), cwd=cwd, env=None if env is None else dict(env), timeout=timeout,
                          input=input_text, capture_output=True, text=True, check=False)


#: The function every blocking call goes through; replace it in tests to fake a failure.
RUNNER: Callable[..., subprocess.CompletedProcess[str]] = _run


def run(argv: Sequence[str], *, cwd: Path | None = None, env: Mapping[str, str] | None = None,
        timeout: float | None = None, input_text: str | None = None,
        check: bool = False) -> subprocess.CompletedProcess[str]:
    """Run ``argv`` to completion and capture its output.

    Raises :class:`RunError` if the program is missing, or, with ``check``, if it exits non-zero
    (the message holds the command, the exit code and the last lines of stderr).
    """
    if shutil.which(argv[0]) is None and not Path(argv[0]).is_file():
        raise RunError(f"program {argv[0]!r} not found on PATH; install it (make deps) or fix PATH")
    try:
        done = RUNNER(argv, cwd=cwd, env=env, timeout=timeout, input_text=input_text)
    except subprocess.TimeoutExpired as exc:
        raise RunError(f"{' '.join(argv)} did not finish within {timeout} s") from exc
    if check and done.returncode != 0:
        tail = "\n".join((done.stderr or done.stdout or "").strip().splitlines()[-5:])
        raise RunError(f"{' '.join(argv)} exited with {done.returncode}: {tail}")
    return done


def popen(argv: Sequence[str], *, cwd: Path | None = None, env: Mapping[str, str] | None = None,
          stdout=None, stderr=None) -> subprocess.Popen:
    """Start ``argv`` without waiting, in its own process group (so a Ctrl-C can stop it and its children)."""
    if shutil.which(argv[0]) is None and not Path(argv[0]).is_file():
        raise RunError(f"program {argv[0]!r} not found on PATH; install it (make deps) or fix PATH")
    return subprocess.Popen(list(argv), cwd=cwd, env=None if env is None else dict(env),
                            stdout=stdout, stderr=stderr, start_new_session=True)


def missing_programs(argv: Sequence[str]) -> list[str]:
    """The programs of a launcher command line (``stdbuf -o0 -e0 mpirun -np 2 liggghts ...``) not found on PATH."""
    programs = [argv[0]] + [word for word in argv[1:] if word in ("mpirun", "liggghts")]
    return [name for name in programs if shutil.which(name) is None and not Path(name).is_file()]


def mpi_prefix(ranks: int) -> list[str]:
    """The launcher words for ``ranks`` MPI ranks (empty for one rank: no mpirun start-up cost)."""
    if ranks <= 1:
        return []
    words = ["mpirun"]
    if os.geteuid() == 0:
        words.append("--allow-run-as-root")
    return words + ["-np", str(ranks)]


def liggghts_command(deck: str, log: str, ranks: int = 1) -> list[str]:
    """The full command line running ``deck`` unbuffered (errors survive the MPI abort), logging to ``log``."""
    return ["stdbuf", "-o0", "-e0", *mpi_prefix(ranks), "liggghts", "-in", deck, "-log", log]


@lru_cache(maxsize=1)
def liggghts_version() -> str:
    """The version line LIGGGHTS prints at start, e.g. ``LIGGGHTS-PUBLIC 3.8.0``; ``unknown`` if absent."""
    if shutil.which("liggghts") is None:
        return "unknown"
    try:
        done = RUNNER(["liggghts", "-log", "none"], cwd=None, env=None, timeout=30, input_text="")
    except (subprocess.TimeoutExpired, OSError):
        return "unknown"
    for line in (done.stdout or "").splitlines():
        if "Version" in line and "(" in line:
            return line.split("Version", 1)[1].split(",", 1)[0].strip()
    return "unknown"
