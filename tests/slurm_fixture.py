"""A real one-node SLURM for the ``slurm`` tests, started once per session by ``.ci/slurm-up``.

``slurm_cluster`` starts munge, slurmctld and slurmd from Debian's packages in a scratch folder
(``$CAMPAIGN_SLURM_DIR``, default ``/tmp/campaign-slurm``), points ``SLURM_CONF`` at its config for
the session (sbatch passes it on to the tasks), and stops it at the end with ``.ci/slurm-down``
(a cluster that was already up before the session is left up). In CI (``CI=true``) a SLURM that
cannot start is a test failure; elsewhere the tests skip, saying why.
"""
from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from campaign import shell
from campaign.errors import RunError

REPO = Path(__file__).resolve().parents[1]
PROGRAMS = ("sbatch", "squeue", "scontrol", "scancel", "sinfo", "munge", "unmunge", "runuser")
DAEMONS = ("/usr/sbin/slurmctld", "/usr/sbin/slurmd", "/usr/sbin/munged")


@dataclass(frozen=True)
class SlurmCluster:
    """The running test cluster: its config file and scratch folder."""

    conf: Path
    root: Path


def _unavailable(reason: str) -> None:
    if os.environ.get("CI") == "true":
        pytest.fail(f"SLURM must run in CI but cannot: {reason}", pytrace=False)
    pytest.skip(f"no one-node SLURM here: {reason}")


def _tail(text: str, lines: int = 8) -> str:
    return "\n".join(text.strip().splitlines()[-lines:])


@pytest.fixture(scope="session")
def slurm_cluster() -> Iterator[SlurmCluster]:
    """Start the one-node SLURM for the session (see the module docstring)."""
    if os.geteuid() != 0:
        _unavailable("the test cluster needs root (slurmd starts job steps as their owner)")
    missing = [p for p in PROGRAMS if shutil.which(p) is None] + [d for d in DAEMONS if not os.access(d, os.X_OK)]
    if missing:
        _unavailable(f"{', '.join(missing)} missing; install them with `make debs`")
    try:
        up = shell.run(["bash", str(REPO / ".ci" / "slurm-up")], timeout=120)
    except RunError as exc:
        _unavailable(f".ci/slurm-up did not finish: {exc}")
        raise
    if up.returncode != 0:
        _unavailable(f".ci/slurm-up exited with {up.returncode}:\n{_tail(up.stderr or up.stdout)}")
    conf_lines = [line for line in up.stdout.splitlines() if line.startswith("SLURM_CONF=")]
    if not conf_lines:
        _unavailable(f".ci/slurm-up printed no SLURM_CONF line:\n{_tail(up.stdout)}")
    conf = Path(conf_lines[-1].split("=", 1)[1])
    was_up = "already up" in (up.stderr or "")
    patch = pytest.MonkeyPatch()
    patch.setenv("SLURM_CONF", str(conf))
    try:
        yield SlurmCluster(conf=conf, root=conf.parent.parent)
    finally:
        patch.undo()
        if not was_up:
            shell.run(["bash", str(REPO / ".ci" / "slurm-down")], timeout=120)
