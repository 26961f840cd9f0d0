"""Hosts and processes, as a run's state names them: who wrote a state, whether its runner and its LIGGGHTS
process still live on this machine (a pid and its start time, so that a reused pid is not taken for the
run's), and the UTC time every record is stamped with."""
from __future__ import annotations

import os
import socket
import time
from datetime import datetime, timezone

import psutil

from campaign.running.state import RUNNING, RunState

#: Process start times are compared with this tolerance (psutil rounds to clock ticks).
START_TIME_TOLERANCE_S = 1.0


def utc_now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def hostname() -> str:
    return socket.gethostname()


def process_started(pid: int) -> float | None:
    """The start time (s since epoch) of process ``pid``, or ``None`` if there is no such process."""
    try:
        process = psutil.Process(pid)
        if process.status() == psutil.STATUS_ZOMBIE:  # dead, not yet reaped by its parent
            return None
        return process.create_time()
    except (psutil.NoSuchProcess, psutil.ZombieProcess, psutil.AccessDenied, ValueError):
        return None


def own_identity() -> tuple[int, float]:
    """This process's pid and start time."""
    pid = os.getpid()
    started = process_started(pid)
    return pid, started if started is not None else time.time()


def same_process_alive(pid: int | None, started: float | None) -> bool:
    """Whether ``pid`` is alive and is still the process that started at ``started`` (not a reused pid)."""
    if pid is None:
        return False
    now_started = process_started(pid)
    if now_started is None:
        return False
    if started is None:
        return True
    return abs(now_started - started) <= START_TIME_TOLERANCE_S


def stale_reason(state: RunState) -> str | None:
    """Why a ``running`` state no longer describes a live run on this host, or ``None`` if it may be live.

    A run on another host cannot be checked from here: that gives ``None`` too (see :func:`other_host`).
    """
    if state.state != RUNNING or other_host(state):
        return None
    if state.runner_pid is None:
        return "the running state names no runner process"
    now_started = process_started(state.runner_pid)
    if now_started is None:
        return f"its runner (pid {state.runner_pid}) is gone"
    if state.runner_started is not None and abs(now_started - state.runner_started) > START_TIME_TOLERANCE_S:
        return (f"its runner pid {state.runner_pid} now belongs to another process "
                f"(started {now_started - state.runner_started:+.0f} s later)")
    return None


def other_host(state: RunState) -> bool:
    """Whether ``state`` was written by a runner on another machine (its processes cannot be checked here)."""
    return state.host is not None and state.host != hostname()


def orphan_child_alive(state: RunState) -> bool:
    """Whether the LIGGGHTS process of a stale run on this host still runs (its runner died, it did not)."""
    return not other_host(state) and same_process_alive(state.child_pid, state.child_started)
