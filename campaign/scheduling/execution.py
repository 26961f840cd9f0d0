"""The execution interface: runs sent to a backend, and a handle to follow them, wait for them and cancel them.

A study (a ladder, a calibration) is a loop: plan, run, wait, analyse, plan again. :func:`execute` sends a
campaign's unfinished runs (or some of them) to a backend registered in :mod:`campaign.scheduling.backends`
(``local``: a detached job on this machine; ``slurm``: job arrays) through the same flow as ``campaign
submit`` (:func:`campaign.scheduling.submit.submit_campaign`: which runs, under the scheduler lock, recorded
in ``scheduler.json``), and returns an :class:`Execution`:

* :meth:`Execution.states`: each run's state as ``campaign status`` shows it (the run's own ``state.json``,
  merged with what its scheduler says of it: :func:`campaign.scheduling.status.merge_views`);
* :meth:`Execution.wait`: until every run has ended (done, failed, cancelled, timed out), with progress, and
  obeying SIGINT/SIGTERM: a signal stops the *wait* (:class:`WaitStopped`), never the runs, which go on in
  their jobs and are waited for again by a new handle (:func:`follow`);
* :meth:`Execution.cancel`: every job of the campaign still queued or running (``campaign cancel``).

The runs' own states are read every ``poll_s`` (cheap: a small file each); the scheduler is asked at most
every :attr:`~campaign.scheduling.backends.base.Scheduler.poll_interval_s` (SLURM: 15 s, so a study of
many runs does not hammer ``squeue``). A run that no live job holds any more and that has not ended (its
job was killed, or a submission left it planned) ends the wait too, as ``stalled``: a wait never hangs on
a run nothing will run.
"""
from __future__ import annotations

import signal
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from campaign.errors import RunError
from campaign.layout import CampaignLayout
from campaign.running.hosts import stale_reason
from campaign.running.progress import CampaignSnapshot, Reporter
from campaign.running.recovery import read_state
from campaign.running.state import DAMAGED, DONE, FAILED, MISSING, PLANNED, RUNNING
from campaign.running.thermo import ThermoTail
from campaign.scheduling.backends import get_backend
from campaign.scheduling.backends.base import Scheduler, SchedulerView
from campaign.scheduling.cancel import cancel_campaign
from campaign.scheduling.status import RunStatus, merge_views
from campaign.scheduling.submissions import Submission, read_submissions

__all__ = ["ENDED", "Execution", "WaitStopped", "execute", "follow"]

#: the states in which a run has ended: nothing more will happen to it without a new submission
ENDED = (DONE, FAILED, "cancelled", "timeout", DAMAGED, MISSING, "stalled")
#: seconds between looks at the runs' own state files while waiting
POLL_S = 2.0


class WaitStopped(RunError):
    """A signal (SIGINT, SIGTERM, SIGHUP) or the timeout stopped :meth:`Execution.wait`; the runs go on."""


@dataclass
class Execution:
    """A handle on runs sent to backends: :meth:`states`, :meth:`wait`, :meth:`cancel` (module docstring)."""

    layout: CampaignLayout
    run_ids: list[str]
    #: the job arrays this execution queued (empty when every run had ended already, or was queued before)
    submissions: list[Submission] = field(default_factory=list)
    _views: dict[str, SchedulerView] = field(default_factory=dict, repr=False)
    _views_at: float = field(default=-1e18, repr=False)

    # --- states ------------------------------------------------------------------------------------------
    def _backends(self) -> list[Scheduler]:
        names = sorted({s.backend for s in read_submissions(self.layout)})
        return [get_backend(name) for name in names]

    def _refresh_views(self, force: bool = False) -> None:
        """Ask every backend of the campaign for its view, at most every ``poll_interval_s`` unless ``force``."""
        backends = self._backends()
        interval = max((b.poll_interval_s for b in backends), default=0.0)
        now = time.monotonic()
        if not force and now - self._views_at < interval:
            return
        views: dict[str, SchedulerView] = {}
        for backend in backends:
            views.update(backend.views(self.layout))
        self._views, self._views_at = views, now

    def statuses(self, *, fresh: bool = False) -> dict[str, RunStatus]:
        """Each run's :class:`~campaign.scheduling.status.RunStatus`: its own state merged with its scheduler's
        view (asked again now if ``fresh``, else at most every ``poll_interval_s``)."""
        self._refresh_views(force=fresh)
        own = {run_id: read_state(self.layout.run(run_id)) for run_id in self.run_ids}
        merged = merge_views(own, self._views)
        for run_id, status in merged.items():
            if status.state in (PLANNED, RUNNING) and not self._held(run_id, status):
                status.state = "stalled"
                status.reason = (f"no live job holds it (its job ended or it was never queued); "
                                 f"`campaign submit {self.layout.root}` queues it again")
        return merged

    def _held(self, run_id: str, status: RunStatus) -> bool:
        """Whether something will still run ``run_id``: a live job whose view says queued or running, or a live
        runner of a ``running`` state (a ``campaign run`` in a terminal; one on another host is trusted)."""
        view = self._views.get(run_id)
        if view is not None and view.state in ("queued", "running"):
            return True
        return status.state == RUNNING and status.own is not None and status.own.state == RUNNING \
            and stale_reason(status.own) is None

    def states(self, *, fresh: bool = False) -> dict[str, str]:
        """Each run's state word: planned, queued, running, done, failed, cancelled, timeout, damaged, missing,
        stalled."""
        return {run_id: status.state for run_id, status in self.statuses(fresh=fresh).items()}

    def ended(self) -> bool:
        return all(state in ENDED for state in self.states().values())

    # --- waiting -----------------------------------------------------------------------------------------
    def wait(self, *, timeout_s: float | None = None, poll_s: float = POLL_S,
             reporter: Reporter | None = None) -> dict[str, str]:
        """Wait until every run has ended; return their states. SIGINT, SIGTERM or SIGHUP (in the main thread),
        or ``timeout_s``, raise :class:`WaitStopped`, saying what is left: the runs go on in their jobs."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        started = time.monotonic()
        stop = _Stop()
        with _stop_on_signals(stop):
            while True:
                statuses = self.statuses()
                if reporter is not None:
                    reporter.update(self._snapshot(statuses, started))
                states = {run_id: status.state for run_id, status in statuses.items()}
                if all(state in ENDED for state in states.values()):
                    statuses = self.statuses(fresh=True)  # the last word is the scheduler's as of now
                    states = {run_id: status.state for run_id, status in statuses.items()}
                    if all(state in ENDED for state in states.values()):
                        if reporter is not None:
                            reporter.close(self._snapshot(statuses, started))
                        return states
                why = stop.cause or ("the timeout of {:g} s passed".format(timeout_s)
                                     if deadline is not None and time.monotonic() >= deadline else None)
                if why is not None:
                    left = Counter(s for s in states.values() if s not in ENDED)
                    raise WaitStopped(f"stopped waiting ({why}) with {', '.join(f'{n} {s}' for s, n in sorted(left.items()))} "
                                      f"of {len(states)} runs: they go on in their jobs; `campaign status "
                                      f"{self.layout.root}` shows them, and the same study run again waits for them")
                stop.wait(poll_s if deadline is None else max(0.0, min(poll_s, deadline - time.monotonic())))

    def _snapshot(self, statuses: dict[str, RunStatus], started: float) -> CampaignSnapshot:
        counts = Counter(status.state for status in statuses.values())
        rows = {row["run_id"]: row for row in self.layout.read_manifest() if row["run_id"] in statuses}

        def number(run_id: str, key: str) -> float:
            try:
                return float(rows.get(run_id, {}).get(key) or 0.0)
            except ValueError:
                return 0.0

        work = {run_id: number(run_id, "n_particles") * number(run_id, "n_steps") for run_id in statuses}
        running = {}
        computed = sum(work[r] for r, s in statuses.items() if s.state == DONE)
        for run_id, status in statuses.items():
            if status.state == RUNNING:
                step = ThermoTail.last_bytes(self.layout.run(run_id).screen).step or 0
                n_steps = int(number(run_id, "n_steps"))
                running[run_id] = (step, n_steps)
                computed += work[run_id] * min(1.0, step / n_steps) if n_steps else 0.0
        total = sum(work.values())
        return CampaignSnapshot(total=len(statuses), done=counts.get(DONE, 0),
                                failed=sum(n for s, n in counts.items() if s in ENDED and s != DONE),
                                running=running, work_total=total, work_computed=computed,
                                work_remaining=total - computed, elapsed_s=time.monotonic() - started)

    # --- cancelling --------------------------------------------------------------------------------------
    def cancel(self, *, wait_s: float = 60.0) -> list[Submission]:
        """Cancel every job of the campaign still queued or running (``campaign cancel``); return those arrays."""
        return cancel_campaign(self.layout.root, wait_s=wait_s).cancelled


class _Stop:
    """The cause of a signal that stopped a wait, and an event to sleep on."""

    def __init__(self) -> None:
        self.cause: str | None = None
        self._event = threading.Event()

    def set(self, cause: str) -> None:
        self.cause = cause
        self._event.set()

    def wait(self, seconds: float) -> None:
        self._event.wait(seconds)


@contextmanager
def _stop_on_signals(stop: _Stop) -> Iterator[None]:
    """Within the block (main thread only), SIGINT, SIGTERM and SIGHUP stop the wait instead of the process."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    wanted = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    previous = {sig: signal.getsignal(sig) for sig in wanted}
    signals = [sig for sig in wanted if previous[sig] is not signal.SIG_IGN]

    def handler(signum: int, _frame: Any) -> None:
        stop.set(f"{signal.Signals(signum).name}")

    for sig in signals:
        signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig in signals:
            signal.signal(sig, previous[sig])


def execute(directory: Path, *, backend: str = "local", run_ids: Sequence[str] | None = None,
            report: Callable[[str], None] | None = None, **options: Any) -> Execution:
    """Send the campaign's unfinished runs (``run_ids``, default every planned run) to ``backend`` and return the
    handle. ``options`` are ``campaign submit``'s (``ranks``, ``throttle``, ``partition``, ``time_limit``,
    ``account``, ``extra_args``, ``chunk_size``, ``max_submit_jobs``, ``profile_path``): see
    :func:`campaign.scheduling.submit.submit_campaign`. Done runs are never run again; runs already queued or
    running are not queued twice, and are followed like the others; runs that failed through no fault of theirs
    (``interrupted``) or were cancelled are sent again."""
    from campaign.scheduling.submit import submit_campaign
    layout = CampaignLayout(Path(directory).absolute()).require()
    wanted = list(run_ids) if run_ids is not None else layout.run_ids()
    unknown = sorted(set(wanted) - set(layout.run_ids()))
    if unknown:
        raise RunError(f"{len(unknown)} run(s) are not in the plan of {layout.root}: {', '.join(unknown[:5])}; "
                       f"plan them first (campaign plan)")
    result = submit_campaign(layout.root, scheduler=backend, report=report, only=wanted, retake_cancelled=True,
                             **options)
    return Execution(layout, wanted, list(result.submissions))


def follow(directory: Path, run_ids: Iterable[str] | None = None) -> Execution:
    """A handle on runs sent earlier (by :func:`execute`, ``campaign submit`` or another process): wait for them
    again after a :class:`WaitStopped`, or from a new session."""
    layout = CampaignLayout(Path(directory).absolute()).require()
    return Execution(layout, list(run_ids) if run_ids is not None else layout.run_ids())
