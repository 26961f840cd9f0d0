"""Stopping a run's processes: the launcher's process group, MPI ranks in their own groups, and the LIGGGHTS
processes a dead runner left behind (this host only; matched by process start time, never by a reused id).
"""
from __future__ import annotations

import os
import signal
import subprocess
import time

import psutil

from campaign.running.state import RunState
from campaign.running.hosts import START_TIME_TOLERANCE_S, orphan_child_alive, other_host, same_process_alive

#: seconds a stopped run gets between SIGTERM and SIGKILL
GRACE_S = 5.0


def _signal_group(pgid: int, sig: int) -> bool:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        return False
    return True


def _session_members(sid: int, not_before: float | None = None) -> list[psutil.Process]:
    """The processes of session ``sid`` (a run's launcher and its MPI ranks, which get process groups of their
    own), started no earlier than ``not_before`` (so a reused id never names someone else's processes)."""
    members = []
    for process in psutil.process_iter():
        try:
            if os.getsid(process.pid) != sid or process.status() == psutil.STATUS_ZOMBIE:
                continue
            if not_before is not None and process.create_time() < not_before - START_TIME_TOLERANCE_S:
                continue
        except (ProcessLookupError, PermissionError, psutil.Error):
            continue
        members.append(process)
    return members


def _kill_session(sid: int, not_before: float | None) -> None:
    """SIGKILL every process left in session ``sid``, and wait until they are gone."""
    members = _session_members(sid, not_before)
    for process in members:
        try:
            process.kill()
        except psutil.Error:
            pass
    psutil.wait_procs(members, timeout=GRACE_S)


def stop_process_group(proc: subprocess.Popen, grace_s: float = GRACE_S, started: float | None = None) -> None:
    """SIGTERM the launcher's process group (mpirun passes it to its ranks), SIGKILL the session after ``grace_s``."""
    _signal_group(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        _signal_group(proc.pid, signal.SIGKILL)
        proc.wait()
    _kill_session(proc.pid, started)  # ranks that outlived their launcher


def stop_orphan(state: RunState, grace_s: float = GRACE_S) -> None:
    """Stop the LIGGGHTS processes a dead runner left behind (this host; same process start times only)."""
    if state.child_pid is None or other_host(state):
        return
    if orphan_child_alive(state):
        _signal_group(state.child_pid, signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        while time.monotonic() < deadline and same_process_alive(state.child_pid, state.child_started):
            time.sleep(0.1)
    _kill_session(state.child_pid, state.child_started)


__all__ = ["GRACE_S", "stop_orphan", "stop_process_group"]
