"""The claim lock of a campaign folder, who holds it, and whether a run is still in the plan.

Runners claim runs under ``DIR/.campaign.lock`` (held for milliseconds: a state read and written), and
``campaign plan`` replaces the manifest under it too, so a runner that finds a run in the manifest while
holding the lock knows no re-plan has removed it (:func:`still_planned`). Whoever takes the lock records
itself in ``DIR/.campaign.lock.holder``; a process that has to wait says, once, what it waits for and who
holds it, and stops waiting as soon as it is asked to stop (SIGINT, SIGTERM: :class:`LockWaitStopped`).
"""
from __future__ import annotations

import json
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Protocol

from filelock import FileLock, Timeout

from campaign import atomic
from campaign.errors import RunError
from campaign.layout import CampaignLayout
from campaign.running.hosts import hostname, utc_now

#: seconds a runner waits for the claim lock at most (it is held only while a run's state is read and written)
CLAIM_WAIT_S = 120.0
#: seconds between two tries, and so the longest a stop request waits to be seen
LOCK_POLL_S = 0.2
#: seconds of waiting after which the wait is announced
LOCK_NOTICE_S = 1.0

#: the claim lock of each campaign folder, shared by the threads of this process
_THREAD_LOCK = threading.Lock()


class Stopping(Protocol):
    """Anything with ``is_set()`` (:class:`campaign.running.runner.StopRequest`)."""

    def is_set(self) -> bool: ...


class LockWaitStopped(RunError):
    """A stop was requested while waiting for the claim lock: nothing was claimed."""


def holder_path(layout: CampaignLayout) -> Path:
    return layout.root / f"{layout.lock.name}.holder"


def _holder_words(layout: CampaignLayout) -> str:
    try:
        holder = json.loads(holder_path(layout).read_text(encoding="utf-8"))
        return (f"held by pid {holder['pid']} on {holder['host']} ({holder['command']}, since "
                f"{holder['since']})")
    except (OSError, ValueError, KeyError, TypeError):
        return "held by another process (it recorded no name)"


def _notice(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


@contextmanager
def claim_lock(layout: CampaignLayout, *, stop: Stopping | None = None, what: str = "campaign run",
               notice: Callable[[str], None] = _notice) -> Iterator[None]:
    """Hold the campaign's claim lock (``layout.lock``), across processes and this process's threads.

    Waits at most :data:`CLAIM_WAIT_S` (then :class:`RunError`), says after :data:`LOCK_NOTICE_S` what it
    waits for and who holds it, and gives up within :data:`LOCK_POLL_S` of ``stop`` being set
    (:class:`LockWaitStopped`). ``what`` names the holder in the holder record.
    """
    lock = FileLock(str(layout.lock))
    start = time.monotonic()
    noticed = False
    while not _THREAD_LOCK.acquire(timeout=LOCK_POLL_S):
        noticed = _check_wait(layout, start, stop, noticed, notice)
    try:
        while True:
            try:
                lock.acquire(timeout=LOCK_POLL_S)
                break
            except Timeout:
                noticed = _check_wait(layout, start, stop, noticed, notice)
        try:
            holder = holder_path(layout)
            for stale in holder.parent.glob(f".{holder.name}.*.tmp"):  # a holder killed in its write (kill -9)
                stale.unlink(missing_ok=True)  # under the lock: no one else writes the record now
            atomic.write_json(holder, {"pid": os.getpid(), "host": hostname(), "command": what, "since": utc_now()})
            yield
        finally:
            lock.release()
    finally:
        _THREAD_LOCK.release()


def _check_wait(layout: CampaignLayout, start: float, stop: Stopping | None, noticed: bool,
                notice: Callable[[str], None]) -> bool:
    waited = time.monotonic() - start
    if stop is not None and stop.is_set():
        raise LockWaitStopped(f"stopped while waiting {waited:.0f} s for {layout.lock} ({_holder_words(layout)}); "
                              f"nothing was claimed")
    if waited > CLAIM_WAIT_S:
        raise RunError(f"{layout.lock} was {_holder_words(layout)} for over {CLAIM_WAIT_S:g} s, yet a claim takes "
                       f"milliseconds; if that process is stuck, stop it, or remove the lock file if it is gone, and "
                       f"run again")
    if not noticed and waited > LOCK_NOTICE_S:
        notice(f"{what_waits()}: waiting for the claim lock {layout.lock}, {_holder_words(layout)}; Ctrl-C or "
               f"SIGTERM stops waiting")
        return True
    return noticed


def what_waits() -> str:
    return f"campaign (pid {os.getpid()})"


_PLANNED: dict[str, tuple[tuple[int, int, int], frozenset[str]]] = {}


def still_planned(layout: CampaignLayout, run_id: str) -> bool:
    """Whether the manifest holds ``run_id`` now (call it under :func:`claim_lock`); the ids are read again only
    when the manifest file changed (inode, size, modification time), so a large plan is read once."""
    try:
        info = layout.manifest.stat()
    except FileNotFoundError:
        return False
    key = (info.st_ino, info.st_size, info.st_mtime_ns)
    cached = _PLANNED.get(str(layout.manifest))
    if cached is None or cached[0] != key:
        cached = (key, frozenset(layout.run_ids()))
        _PLANNED[str(layout.manifest)] = cached
    return run_id in cached[1]


__all__ = ["CLAIM_WAIT_S", "LockWaitStopped", "claim_lock", "holder_path", "still_planned"]
