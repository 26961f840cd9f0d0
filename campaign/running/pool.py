"""``campaign run DIR``: the local pool runs a campaign on this machine, N runs at a time.

Each run goes through :func:`campaign.running.runner.run_one`, the same code a SLURM array task runs, in a
:class:`concurrent.futures.ThreadPoolExecutor` of ``jobs`` workers, longest run first (by
``est_core_seconds``, which shortens the campaign when runs differ in size). The main thread only
watches: it turns SIGINT/SIGTERM/SIGHUP into a stop request (runs not yet started then never start)
and shows progress. All state handling is in :func:`campaign.running.runner.run_one`.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor, wait
from dataclasses import dataclass, field

from campaign.planning.throughput import write_throughput
from campaign.errors import LayoutError
from campaign.layout import CampaignLayout
from campaign.running.progress import CampaignSnapshot, PlainReporter, Reporter
from campaign.running.runner import (POLL_S, RunOutcome, StopRequest, check_programs, check_run_options, check_serial,
                                     default_jobs, edited_ok, kept_finished, run_one, select_run_ids, settle_rebuilt,
                                     stop_on_signals)
from campaign.running.state import DAMAGED, DONE, EDITED_DECK, FAILED, RunState
from campaign.running.hosts import hostname, utc_now
from campaign.running.recovery import read_state

#: the main thread wakes at least this often (s), so a signal that reached another thread is handled at once
MAIN_WAKE_S = 0.2


@dataclass
class CampaignResult:
    """What one ``campaign run`` did, run by run."""

    outcomes: list[RunOutcome] = field(default_factory=list)
    stopped_by: str | None = None
    #: runs set aside because their state file is damaged and their outputs do not show a finished run
    damaged: list[str] = field(default_factory=list)

    def ran(self, state: str) -> list[RunOutcome]:
        return [o for o in self.outcomes if o.ran and o.state.state == state]

    @property
    def skipped(self) -> list[RunOutcome]:
        return [o for o in self.outcomes if not o.ran]


def _number(row: dict[str, str], key: str) -> float:
    try:
        return float(row.get(key) or 0.0)
    except ValueError:
        return 0.0


class _Watch:
    """The shared tally of a campaign in progress; every method takes the lock."""

    def __init__(self, total: int, done: int, failed: int, work: dict[str, float],
                 n_steps: dict[str, int], reporter: Reporter) -> None:
        self.lock = threading.Lock()
        self.snapshot = CampaignSnapshot(total=total, done=done, failed=failed,
                                         work_total=sum(work.values()), work_remaining=sum(work.values()))
        self.work, self.n_steps, self.reporter = work, n_steps, reporter
        self.steps: dict[str, int] = {}
        self.t0 = time.monotonic()

    def _partial(self, run_id: str) -> float:
        n = self.n_steps.get(run_id) or 0
        return self.work[run_id] * min(1.0, self.steps.get(run_id, 0) / n) if n else 0.0

    def _refresh(self) -> CampaignSnapshot:
        snap = self.snapshot
        snap.elapsed_s = time.monotonic() - self.t0
        snap.running = {rid: (step, self.n_steps.get(rid, 0)) for rid, step in self.steps.items()}
        return snap

    def started(self, state: RunState) -> None:
        with self.lock:
            self.steps[state.run_id] = 0
            note = f"attempt {state.attempt}, pid {state.child_pid}"
            self.reporter.event("start", state.run_id, note, self._refresh())

    def step(self, run_id: str, step: int, _n_steps: int) -> None:
        with self.lock:
            before = self._partial(run_id)
            self.steps[run_id] = step
            gained = self._partial(run_id) - before
            self.snapshot.work_computed += gained
            self.snapshot.work_remaining -= gained

    def finished(self, outcome: RunOutcome) -> None:
        with self.lock:
            snap = self.snapshot
            run_id, state = outcome.run_id, outcome.state
            done_part = self._partial(run_id)
            self.steps.pop(run_id, None)
            snap.work_remaining -= self.work[run_id] - done_part
            if not outcome.ran:
                snap.skipped += 1
                snap.work_total -= self.work[run_id]
                self.reporter.event("skipped", run_id, outcome.note, self._refresh())
                return
            if state.state == DONE:
                snap.done += 1
                snap.work_computed += self.work[run_id] - done_part
                words = f"{state.wall_s:.1f} s wall, {state.steps} steps, {state.grains_end} grains"
                if state.particle_steps_per_core_s:
                    words += f", {state.particle_steps_per_core_s / 1e6:.2f} M particle-steps/core-s"
            else:
                snap.failed += 1
                words = state.reason or "failed"
            self.reporter.event(state.state, run_id, words, self._refresh())

    def update(self) -> None:
        with self.lock:
            self.reporter.update(self._refresh())

    def close(self) -> None:
        with self.lock:
            self.reporter.close(self._refresh())


def run_campaign(layout: CampaignLayout, *, jobs: int | None = None, ranks: int = 1,
                 only: Sequence[str] | None = None, retry_failed: bool = False, timeout_s: float | None = None,
                 reporter: Reporter | None = None, stop: StopRequest | None = None,
                 poll_s: float = POLL_S, rerun: Sequence[str] = (), allow_edited: bool = False) -> CampaignResult:
    """Run the campaign's unfinished runs, ``jobs`` at a time with ``ranks`` MPI ranks each.

    Done runs are left alone, failed ones too unless ``retry_failed`` (interrupted runs are always
    taken up again), and runs that another live runner holds are skipped. A run whose state file is
    damaged is recorded ``done`` again when its outputs show it finished (the damaged file kept beside),
    else it is left alone as ``damaged``; the runs named in ``rerun`` (done, damaged or failed) have
    their outputs discarded and run again: nothing else ever discards a run's outputs. A deck edited since
    it was planned is refused (cause ``edited_deck``) unless ``allow_edited``. SIGINT/SIGTERM stop every
    run of this call cleanly (they end ``failed``, cause ``interrupted``) and no further run starts. A run
    whose files are missing or damaged fails on its own (cause ``missing_deck``, or ``runner_error``
    naming the file), as does one whose folder cannot be written, and the others go on; a bug in one run stops the others and is raised. Writes
    throughput.json.
    """
    check_run_options(jobs=jobs, ranks=ranks, timeout_s=timeout_s)
    layout.require()
    run_ids = select_run_ids(layout, only)
    named = set(select_run_ids(layout, rerun)) if rerun else set()
    run_ids += [run_id for run_id in layout.run_ids() if run_id in named and run_id not in run_ids]
    rows = {row["run_id"]: row for row in layout.read_manifest()}
    states = {run_id: read_state(layout.run(run_id)) for run_id in run_ids}
    result = CampaignResult()
    reporter = reporter or PlainReporter()
    for run_id, state in states.items():
        if run_id in named or not (state.rebuilt or state.state == DAMAGED):
            continue
        note = settle_rebuilt(layout, run_id) if state.state == DONE else None
        states[run_id] = read_state(layout.run(run_id))
        if note:
            reporter.event("rebuilt", run_id, note, CampaignSnapshot(total=len(run_ids)))
        elif states[run_id].state == DAMAGED:
            result.damaged.append(run_id)
            reporter.event(DAMAGED, run_id, states[run_id].reason or "", CampaignSnapshot(total=len(run_ids)))
    todo = [run_id for run_id in run_ids
            if kept_finished(states[run_id], retry_failed=retry_failed, rerun_done=run_id in named,
                             edited_ok=states[run_id].cause == EDITED_DECK  # the deck is hashed only then
                             and edited_ok(layout.run(run_id), allow_edited)) is None]
    check_serial({run_id: rows.get(run_id, {}).get("grain_shape", "sphere") for run_id in todo}, ranks)
    if todo:  # a missing liggghts or mpirun is said once, before any run is claimed (none is marked failed)
        check_programs(ranks)
    todo.sort(key=lambda run_id: -_number(rows[run_id], "est_core_seconds"))
    work = {rid: _number(rows[rid], "n_particles") * _number(rows[rid], "n_steps") for rid in todo}
    n_steps = {rid: int(_number(rows[rid], "n_steps")) for rid in todo}
    left_alone = [states[rid] for rid in run_ids if rid not in work]
    watch = _Watch(len(run_ids), sum(s.state == DONE for s in left_alone), sum(s.state == FAILED for s in left_alone),
                   work, n_steps, reporter)
    stop = stop or StopRequest()
    errors: list[BaseException] = []

    def one_run(run_id: str) -> None:
        if stop.is_set():  # stopped before this run's turn came: it never starts
            return
        try:
            outcome = run_one(layout, run_id, ranks=ranks, timeout_s=timeout_s, retry_failed=retry_failed,
                              rerun_done=run_id in named, stop=stop, on_start=watch.started, on_step=watch.step,
                              poll_s=poll_s, allow_edited=allow_edited)
        except LayoutError as exc:  # a damaged file of this run only: it fails, the others go on
            outcome = RunOutcome(run_id, True, RunState(run_id=run_id, state=FAILED, host=hostname(),
                                                        cause="runner_error", reason=str(exc), finished_at=utc_now()))
        except OSError as exc:  # its folder cannot be written (permissions, a full disk): it fails, the others go on
            where = exc.filename or layout.run(run_id).root
            outcome = RunOutcome(run_id, True, RunState(
                run_id=run_id, state=FAILED, host=hostname(), cause="runner_error", finished_at=utc_now(),
                reason=f"cannot write {where}: {exc.strerror or exc}; check the permissions of "
                       f"{layout.run(run_id).root} and the free space of its disk (nothing could be recorded "
                       f"there, so the next campaign run takes the run up again)"))
        except BaseException as exc:  # a bug: run_one recorded it in the run's state; stop the other runs too
            with watch.lock:
                errors.append(exc)
            stop.set(f"stopped because another run raised {exc!r}")
            return
        with watch.lock:
            result.outcomes.append(outcome)
        watch.finished(outcome)

    with stop_on_signals(stop), ThreadPoolExecutor(max_workers=max(1, min(jobs or default_jobs(ranks), len(todo))),
                                                   thread_name_prefix="campaign-worker") as pool:
        pending = {pool.submit(one_run, run_id) for run_id in todo}  # queued, and so started, longest first
        last_update = time.monotonic()
        while pending:  # signal handlers run when this thread wakes
            _, pending = wait(pending, timeout=min(poll_s, MAIN_WAKE_S))
            if time.monotonic() - last_update >= poll_s:
                last_update = time.monotonic()
                watch.update()
    watch.close()
    write_throughput(layout)
    if errors:
        raise errors[0]
    result.stopped_by = stop.cause if stop.is_set() else None
    return result
