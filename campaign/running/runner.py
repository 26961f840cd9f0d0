"""Running one planned run with LIGGGHTS (:func:`run_one`); N at a time is :mod:`campaign.running.pool`.

:func:`run_one` is the whole life of one run, whoever calls it (a local worker thread, or a SLURM
array task through ``campaign run DIR --task-index I``): claim the run under the campaign lock,
clear the outputs of an earlier attempt, start LIGGGHTS unbuffered in the run folder, follow its
screen output, enforce the timeout, stop it on a stop request, and record ``done`` or ``failed``
with a reason in ``state.json``. Claiming is the only step under the lock, so two runners on one
folder never run the same run and never wait on each other's runs.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import Any

from campaign import shell
from campaign.planning.throughput import write_throughput
from campaign.running.claims import CLAIM_WAIT_S, LockWaitStopped, claim_lock, still_planned
from campaign.running.processes import GRACE_S, stop_orphan, stop_process_group
from campaign.errors import LayoutError, RunError, SpecError
from campaign.layout import CampaignLayout, RunPaths
from campaign.running.thermo import ThermoTail
from campaign.running.recovery import rerun_hint
from campaign.running.state import (DAMAGED, DONE, EDITED_DECK, FAILED, MISSING_DECK, RETAKEN_CAUSES, RUNNING,
                                    missing_input, recorded_state, RunState, write_state)
from campaign.running.hosts import hostname, other_host, own_identity, process_started, stale_reason, utc_now
from campaign.running.recovery import read_state
from campaign.running.verdict import RunScales, Verdict, judge

__all__ = ["CLAIM_WAIT_S", "GRACE_S", "RunOutcome", "StopRequest", "check_programs", "claim_lock", "judge",
           "kept_finished", "run_one", "run_task", "settle_rebuilt", "stop_on_signals", "stop_orphan",
           "stop_process_group"]

#: seconds between two looks at a running run (screen tail, timeout, stop request); the exit itself is seen at once
POLL_S = 1.0
#: seconds to wait for this runner's own stop request after LIGGGHTS died without an ERROR line (a signal for
#: the whole job reaches both at once)
SIGNAL_RACE_S = 2.0
#: what LIGGGHTS writes in its working folder when SIGINT/SIGTERM stops it
FORCED_RESTARTS = "restart_forced_liggghts_*.data"

StepCallback = Callable[[str, int, int], None]


class StopRequest:
    """Set by a signal handler (or a test) to stop every run of this process cleanly."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self.cause = "stop requested"

    def set(self, cause: str = "stop requested") -> None:
        self.cause = cause
        self._event.set()

    def is_set(self) -> bool:
        return self._event.is_set()

    def wait(self, timeout_s: float) -> bool:
        return self._event.wait(timeout_s)


@contextmanager
def stop_on_signals(stop: StopRequest) -> Iterator[StopRequest]:
    """Within the block, SIGINT (Ctrl-C), SIGTERM (kill, scancel) and SIGHUP (terminal closed) set ``stop``
    instead of ending the process, so the runs are stopped and recorded (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    wanted = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    previous = {sig: signal.getsignal(sig) for sig in wanted}
    signals = [sig for sig in wanted if previous[sig] is not signal.SIG_IGN]  # nohup stays nohup

    def handler(signum: int, _frame: Any) -> None:
        stop.set(f"interrupted by {signal.Signals(signum).name}")

    for sig in signals:
        signal.signal(sig, handler)
    try:
        yield stop
    finally:
        for sig in signals:
            signal.signal(sig, previous[sig])


@dataclass
class RunOutcome:
    """What :func:`run_one` did: ``ran`` is False when the run was not this call's to run (``note`` says why)."""

    run_id: str
    ran: bool
    state: RunState
    note: str = ""


# --- claiming ---------------------------------------------------------------------------------------------


def kept_finished(state: RunState, *, retry_failed: bool, rerun_done: bool = False,
                  edited_ok: bool = False) -> str | None:
    """Why a finished run is not to be run again, or None.

    Done and damaged runs are kept unless ``rerun_done`` (the user named the run: ``--rerun RUN_ID``, the
    only way a run's outputs are discarded), failed ones unless ``retry_failed``; a run that was
    interrupted, or could not start (missing deck or program), was not at fault and is always taken up
    again (:data:`~campaign.running.state.RETAKEN_CAUSES`), and one refused for an edited deck is taken up again
    when ``edited_ok`` (its deck is as planned again, or ``--allow-edited``).
    """
    if rerun_done:
        return None
    if state.state == DONE:
        return f"already done; `campaign run DIR --rerun {state.run_id}` discards its results and runs it again"
    if state.state == DAMAGED:
        return state.reason or "its state file is damaged"
    if state.state == FAILED and not (retry_failed or state.cause in RETAKEN_CAUSES
                                      or state.cause == EDITED_DECK and edited_ok):
        return f"failed before ({state.reason}); pass --retry-failed to run it again"
    return None


def edited_ok(paths: RunPaths, allow_edited: bool) -> bool:
    """Whether a run may start with its deck as it is: ``--allow-edited``, or the deck is as planned."""
    return allow_edited or paths.deck_edit() is None


def _edit_refusal(paths: RunPaths, edit: tuple[str, str]) -> str:
    planned, now = edit
    return (f"{paths.deck} is not the deck that was planned (sha256 {now[:12]}..., run.json records "
            f"{planned[:12]}...): it was edited after `campaign plan`; plan again to restore it, or pass --allow-edited to run it as "
            f"it is (the run then records deck_edited)")


def settle_rebuilt(layout: CampaignLayout, run_id: str, stop: StopRequest | None = None) -> str | None:
    """Record the state of a run rebuilt from its outputs (:mod:`campaign.running.recovery`), under the claim lock.

    The damaged state file, if any, is kept as ``state.json.damaged``. Returns a note on what was done,
    or None when the run's state file was sound (or the outputs did not show a finished run).
    """
    paths = layout.run(run_id)
    with claim_lock(layout, stop=stop):
        recorded, problem = recorded_state(paths)
        if recorded is not None or problem is None:
            return None
        rebuilt = read_state(paths)
        if rebuilt.state != DONE:
            return None
        kept = ""
        if paths.state.exists():
            os.replace(paths.state, paths.damaged_state)
            kept = f"; the damaged file is kept as {paths.damaged_state.name}"
        write_state(paths, rebuilt)
    return f"{rebuilt.reason}{kept}"


def _claim(layout: CampaignLayout, paths: RunPaths, *, ranks: int, command: list[str],
           retry_failed: bool, rerun_done: bool, missing: str | None = None, refused_as: str = MISSING_DECK,
           allow_edited: bool = False, deck_sha: str | None = None,
           stop: StopRequest | None = None) -> tuple[RunState | None, RunState, str]:
    """Mark the run ``running`` for this process if it is this process's to run; if it is but ``missing``
    says why it cannot start, mark it ``failed`` (cause ``refused_as``: ``missing_deck``, ``edited_deck``)
    instead. ``deck_sha`` is the hash of a deck that runs although edited (``--allow-edited``). A run the
    manifest no longer holds (a re-plan while this runner worked) is not claimed.

    Returns (new running or failed state, or None; the state found; a note on what was decided).
    """
    with claim_lock(layout, stop=stop):
        found = read_state(paths)
        if not still_planned(layout, paths.run_id):
            return None, found, (f"no longer in the plan of {layout.root} (a re-plan removed it while this runner "
                                 f"worked): not started")
        note = kept_finished(found, retry_failed=retry_failed, rerun_done=rerun_done,
                             edited_ok=missing is None or allow_edited) or ""
        if note:
            return None, found, note
        if found.state == RUNNING and not (rerun_done and other_host(found)):
            if other_host(found):
                return None, found, (f"marked running on host {found.host} (runner pid {found.runner_pid}), which "
                                     f"cannot be checked from {hostname()}; only if that runner is dead, "
                                     f"{rerun_hint(paths)}")
            why = stale_reason(found)
            if why is None:
                return None, found, f"running in another runner (pid {found.runner_pid})"
            note = f"restarted from the start: {why}"
        elif rerun_done and found.state in (DONE, DAMAGED, FAILED):
            note = f"run again as asked (--rerun): its earlier outputs are discarded (it was {found.state})"
        pid, started = own_identity()
        if missing is not None:  # nothing starts: the attempts stay as they were
            mine = RunState(run_id=paths.run_id, state=FAILED, attempt=found.attempt, host=hostname(),
                            runner_pid=pid, runner_started=started, finished_at=utc_now(), cause=refused_as,
                            reason=f"not started: {missing}")
        else:
            mine = RunState(run_id=paths.run_id, state=RUNNING, attempt=found.attempt + 1, host=hostname(),
                            runner_pid=pid, runner_started=started, ranks=ranks, command=command,
                            started_at=utc_now(), deck_edited=True if deck_sha else None, deck_sha256=deck_sha)
        write_state(paths, mine)
    return mine, found, note


def _clear_outputs(paths: RunPaths) -> None:
    """Remove what an earlier attempt of this run wrote (screen, log, dumps, the basal force series, the restart
    LIGGGHTS writes when it is stopped, the temporary file of an atomic write its runner was killed in); nothing
    outside the run's folder."""
    for path in (paths.screen, paths.log, paths.basal, *paths.root.glob(".*.tmp"), *paths.root.glob(FORCED_RESTARTS)):
        path.unlink(missing_ok=True)
    if paths.dumps.is_dir():
        shutil.rmtree(paths.dumps)
    paths.dumps.mkdir(parents=True, exist_ok=True)


# --- one run --------------------------------------------------------------------------------------------------


def _run_numbers(paths: RunPaths) -> tuple[int, int, RunScales | None]:
    """run.json's planned ``derived.n_steps`` and ``derived.n_particles`` and the run's scales; :class:`LayoutError`
    naming the file and the key when run.json is damaged (not JSON, or a count that is not a positive whole number)."""
    record = paths.read_run_json()
    derived = record.get("derived")
    numbers = []
    for key in ("n_steps", "n_particles"):
        value = derived.get(key) if isinstance(derived, dict) else None
        if not (isinstance(value, int) and not isinstance(value, bool) and value > 0):
            raise LayoutError(f"{paths.run_json}: derived.{key} = {json.dumps(value)[:40]} is not a positive whole "
                              f"number; the file is damaged or was edited by hand: plan the campaign again "
                              f"(campaign plan SPEC --out DIR) to write it anew")
        numbers.append(value)
    return numbers[0], numbers[1], RunScales.from_run_json(record)


def _unusable_input(paths: RunPaths) -> str | None:
    """Why the run cannot start: its folder, deck or run.json is missing, or run.json is damaged; or None."""
    missing = missing_input(paths)
    if missing is not None:
        return missing
    try:
        _run_numbers(paths)
    except LayoutError as exc:
        return str(exc)
    return None


def _start_claim(layout: CampaignLayout, paths: RunPaths, *, ranks: int, retry_failed: bool, rerun_done: bool,
                 missing: str | None, allow_edited: bool, stop: StopRequest | None,
                 ) -> tuple[RunState | None, RunState, str, list[str], int | None, int | None, RunScales | None]:
    """The claim of :func:`run_one`: the planned numbers, the edited-deck check, then :func:`_claim`."""
    n_steps, grains_expected, scales = _run_numbers(paths) if missing is None else (None, None, None)
    edit = paths.deck_edit() if missing is None else None
    refused_as = MISSING_DECK
    if edit is not None and not allow_edited:
        missing, refused_as = _edit_refusal(paths, edit), EDITED_DECK
    command = shell.liggghts_command(paths.deck.name, paths.log.name, ranks)
    mine, found, note = _claim(layout, paths, ranks=ranks, command=command, retry_failed=retry_failed,
                               rerun_done=rerun_done, missing=missing, refused_as=refused_as,
                               allow_edited=allow_edited, deck_sha=edit[1] if edit is not None else None, stop=stop)
    return mine, found, note, command, n_steps, grains_expected, scales


def check_programs(ranks: int) -> None:
    """Raise :class:`RunError` naming every program a run needs that is not on PATH (``stdbuf``, ``liggghts``,
    and ``mpirun`` for more than one rank), before any run is claimed: none is then marked failed."""
    missing = shell.missing_programs(shell.liggghts_command("in.liggghts", "log.liggghts", ranks))
    if missing:
        raise RunError(f"{' and '.join(missing)} {'is' if len(missing) == 1 else 'are'} not found on PATH "
                       f"({os.environ.get('PATH', '')}); no run was started and none is marked failed: install "
                       f"{'it' if len(missing) == 1 else 'them'} (make deps) or fix PATH, then run again")


def check_serial(shapes: dict[str, str], ranks: int) -> None:
    """Raise :class:`SpecError` when a run of clumps (``shapes``: run id -> its ``grain_shape``) is to run on more
    than one MPI rank: the public LIGGGHTS 3.8 runs fix multisphere serially only."""
    clumps = sorted(run_id for run_id, shape in shapes.items() if shape not in ("", "sphere"))
    if ranks > 1 and clumps:
        shown = ", ".join(clumps[:3]) + (f" and {len(clumps) - 3} more" if len(clumps) > 3 else "")
        raise SpecError(f"--ranks {ranks}: {len(clumps)} run(s) hold clumps of spheres ({shown}; grain_shape = "
                        f"{shapes[clumps[0]]!r}), and LIGGGHTS 3.8 runs fix multisphere serially only; run them with "
                        f"--ranks 1 (several at a time with --jobs), or select the sphere runs with --only")


def run_one(layout: CampaignLayout, run_id: str, *, ranks: int = 1, timeout_s: float | None = None,
            retry_failed: bool = False, rerun_done: bool = False, stop: StopRequest | None = None,
            on_start: Callable[[RunState], None] | None = None, on_step: StepCallback | None = None,
            poll_s: float = POLL_S, allow_edited: bool = False) -> RunOutcome:
    """Run ``run_id`` to its end unless it is done, failed (without ``retry_failed``) or running elsewhere.

    ``on_start(state)`` is called once LIGGGHTS is started, ``on_step(run_id, step, n_steps)`` whenever a
    new thermo step is read; both from this thread.
    The final state is in ``state.json`` and in the returned :class:`RunOutcome`. A run whose deck or
    run.json is missing or damaged ends ``failed`` with cause ``missing_deck`` without starting; if its
    whole folder is missing, that state is only returned (there is no folder to write it in). A deck that
    differs from the one run.json records is refused (cause ``edited_deck``) unless ``allow_edited``; the
    run then records ``deck_edited`` and the deck's hash.
    """
    paths = layout.run(run_id)
    missing = _unusable_input(paths)
    if missing is None and ranks > 1:
        check_serial({run_id: str(paths.read_run_json().get("si", {}).get("grain_shape", "sphere"))}, ranks)
    if missing is not None and not paths.root.is_dir():
        return RunOutcome(run_id, True, RunState(run_id=run_id, state=FAILED, host=hostname(), cause=MISSING_DECK,
                                                 reason=f"not started: {missing}", finished_at=utc_now()))
    try:
        if not rerun_done and recorded_state(paths)[1] is not None:  # a damaged state file: rebuilt, or set aside
            rebuilt = settle_rebuilt(layout, run_id, stop)
            if rebuilt is not None:
                return RunOutcome(run_id, False, read_state(paths), rebuilt)
        claimed = _start_claim(layout, paths, ranks=ranks, retry_failed=retry_failed, rerun_done=rerun_done,
                               missing=missing, allow_edited=allow_edited, stop=stop)
    except LockWaitStopped as exc:  # asked to stop while waiting for the lock: nothing was claimed
        return RunOutcome(run_id, False, read_state(paths), str(exc))
    mine, found, note, command, n_steps, grains_expected, scales = claimed
    if mine is None:
        return RunOutcome(run_id, False, found, note)
    stop_orphan(found)
    if mine.state == FAILED:  # missing_deck or edited_deck, recorded by _claim
        return RunOutcome(run_id, True, mine, note)
    stop = stop or StopRequest()
    proc: subprocess.Popen | None = None
    try:
        _clear_outputs(paths)
        if stop.is_set():  # stopped while claiming: do not start at all
            verdict = Verdict(FAILED, "interrupted", f"{stop.cause} before the start")
            return RunOutcome(run_id, True, _finish(paths, mine, verdict, ThermoTail(paths.screen), 0.0,
                                                    ranks, grains_expected), note)
        with paths.screen.open("wb") as screen:
            t0 = time.monotonic()
            proc = shell.popen(command, cwd=paths.root, stdout=screen, stderr=subprocess.STDOUT)
        mine.child_pid, mine.child_started = proc.pid, process_started(proc.pid)
        write_state(paths, mine)
        if on_start is not None:
            on_start(mine)
        verdict, tail = _follow(proc, paths, n_steps, grains_expected, timeout_s=timeout_s, stop=stop,
                                on_step=on_step, poll_s=poll_s, scales=scales)
        wall_s = time.monotonic() - t0
    except BaseException as exc:  # a bug or an error of ours: never leave the run marked running
        if proc is not None and proc.poll() is None:
            stop_process_group(proc)
        _finish(paths, mine, Verdict(FAILED, "runner_error", f"the runner failed: {exc!r}"),
                ThermoTail(paths.screen), 0.0, ranks, grains_expected)
        raise
    return RunOutcome(run_id, True, _finish(paths, mine, verdict, tail, wall_s, ranks, grains_expected), note)


def _follow(proc: subprocess.Popen, paths: RunPaths, n_steps: int | None, grains_expected: int | None, *,
            timeout_s: float | None, stop: StopRequest, on_step: StepCallback | None,
            poll_s: float, scales: RunScales | None = None) -> tuple[Verdict, ThermoTail]:
    """Wait for ``proc``, looking at its screen output every ``poll_s``; stop it on timeout or request."""
    exited = threading.Event()
    usage: dict[str, float] = {}

    def wait_for_exit() -> None:
        cpu_s = wait_with_cpu_time(proc)
        if cpu_s is not None:
            usage["cpu_s"] = cpu_s
        exited.set()

    threading.Thread(target=wait_for_exit, name=f"wait-{paths.run_id}", daemon=True).start()
    tail = ThermoTail(paths.screen)
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    timed_out, stopped_by, last_step = False, None, None
    try:
        while not exited.wait(poll_s):
            tail.poll()
            if on_step is not None and tail.step is not None and tail.step != last_step:
                last_step = tail.step
                on_step(paths.run_id, tail.step, n_steps or 0)
            if stop.is_set():
                stopped_by = stop.cause
                break
            if deadline is not None and time.monotonic() > deadline:
                timed_out = True
                break
    finally:
        if not exited.is_set():
            stop_process_group(proc)
        exited.wait(GRACE_S)  # the waiting thread sets the exit code and CPU time
    tail.poll()
    ended_early = (proc.returncode != 0 or tail.signal_caught) and not tail.error_line
    if stopped_by is None and not timed_out and ended_early and (stop.wait(SIGNAL_RACE_S) or stop.is_set()):
        stopped_by = stop.cause  # a signal for the whole job (scancel) reached LIGGGHTS first
    verdict = judge(exit_code=proc.returncode, tail=tail, n_steps=n_steps, grains_expected=grains_expected,
                    timeout_s=timeout_s, timed_out=timed_out, stopped_by=stopped_by, scales=scales)
    verdict.exit_code = proc.returncode
    verdict.cpu_s = usage.get("cpu_s")
    return verdict, tail


def wait_with_cpu_time(proc: subprocess.Popen) -> float | None:
    """Wait for ``proc`` to exit, set its exit code, and return the CPU seconds (user + system) it and the
    descendants it waited for (mpirun's ranks) used, from ``wait4``; None if it was reaped elsewhere.

    CPU time, unlike wall time, hardly depends on how loaded a shared machine is: it is what a run costs.
    """
    try:
        _pid, status, rusage = os.wait4(proc.pid, 0)
    except ChildProcessError:  # already reaped (by Popen.poll from another thread)
        proc.wait()
        return None
    proc.returncode = os.waitstatus_to_exitcode(status)
    return rusage.ru_utime + rusage.ru_stime


def _finish(paths: RunPaths, mine: RunState, verdict: Verdict, tail: ThermoTail, wall_s: float,
            ranks: int, grains_expected: int | None) -> RunState:
    """Write the final state of this attempt (the running state plus how it ended)."""
    core_s = round(wall_s * ranks, 3)
    final = replace(mine, extra=dict(mine.extra), state=verdict.state, cause=verdict.cause,
                    reason=verdict.reason, exit_code=verdict.exit_code, finished_at=utc_now(),
                    wall_s=round(wall_s, 3), core_s=core_s,
                    cpu_s=round(verdict.cpu_s, 3) if verdict.cpu_s is not None else None,
                    steps=tail.step if tail.step is not None else tail.loop_steps, grains_end=tail.grains_end,
                    error_line=tail.error_line, grains_lost=verdict.grains_lost or None,
                    warnings=list(tail.warnings) + list(verdict.warnings) or None,
                    grains_expected=grains_expected)
    if verdict.state == DONE and core_s > 0:
        final.particle_steps_per_core_s = round(tail.loop_particle_steps / core_s, 1)
    write_state(paths, final)
    return final


# --- choosing runs ----------------------------------------------------------------------------------------------


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _int_env(name: str) -> int:
    try:
        return int(os.environ.get(name, "0"))
    except ValueError:
        return 0


def default_jobs(ranks: int) -> int:
    """Runs at a time when not told: the cores divided by the ranks of each run, at least one."""
    return max(1, available_cores() // max(1, ranks))


def check_run_options(*, jobs: int | None, ranks: int, timeout_s: float | None) -> None:
    """Raise :class:`SpecError` for values of --jobs, --ranks, --timeout that cannot work."""
    cores = max(available_cores(), _int_env("SLURM_NTASKS"))  # in a job, mpirun takes its slots from SLURM
    if not 1 <= ranks <= cores:
        raise SpecError(f"--ranks {ranks}: MPI ranks per run must be 1 to {cores}, the cores this process may use "
                        f"(mpirun does not oversubscribe); give fewer ranks")
    if jobs is not None and jobs < 1:
        raise SpecError(f"--jobs {jobs}: runs at a time must be 1 or more (default: cores / ranks = "
                        f"{default_jobs(ranks)}); leave it out for the default")
    if timeout_s is not None and not timeout_s > 0:
        raise SpecError(f"--timeout {timeout_s}: the time limit per run must be above 0 s; "
                        f"leave it out for no limit")


def select_run_ids(layout: CampaignLayout, only: Sequence[str] | None = None) -> list[str]:
    """The planned run ids, in manifest order, restricted to ``only`` (each must be planned)."""
    planned = layout.run_ids()
    if not only:
        return planned
    unknown = [run_id for run_id in only if run_id not in planned]
    if unknown:
        shown = ", ".join(planned[:5]) + (", ..." if len(planned) > 5 else "")
        raise SpecError(f"--only {' '.join(unknown)}: not a run of {layout.root} (its {len(planned)} runs: "
                        f"{shown}); see `campaign status {layout.root}`")
    wanted = set(only)
    return [run_id for run_id in planned if run_id in wanted]


def run_task(layout: CampaignLayout, task_index: int, *, ranks: int = 1, timeout_s: float | None = None,
             retry_failed: bool = False, expect_run_id: str | None = None, allow_edited: bool = False) -> RunOutcome:
    """``campaign run DIR --task-index I``: manifest row I through :func:`run_one`, as a job array task runs it.

    With ``expect_run_id`` (job scripts pass the run each task was submitted for) the run is found by
    its id, so a re-plan while tasks wait in the queue (rows shifted by a new grid value) never makes a
    task run another run; a run no longer planned is refused.
    SIGINT/SIGTERM (``scancel``, the end of the time limit) stop it cleanly: it ends ``failed``, ``interrupted``.
    """
    check_run_options(jobs=None, ranks=ranks, timeout_s=timeout_s)
    run_id = run_id_at(layout, task_index) if expect_run_id is None else expected_run(layout, task_index,
                                                                                     expect_run_id)
    check_programs(ranks)
    with stop_on_signals(StopRequest()) as stop:
        outcome = run_one(layout, run_id, ranks=ranks, timeout_s=timeout_s, retry_failed=retry_failed, stop=stop,
                          allow_edited=allow_edited)
    if outcome.ran:
        write_throughput(layout)
    return outcome


def expected_run(layout: CampaignLayout, task_index: int, run_id: str) -> str:
    """``run_id`` if the current plan still holds it (at row ``task_index`` or any other)."""
    if run_id not in layout.run_ids():
        raise SpecError(f"--task-index {task_index} --expect-run-id {run_id}: that run is no longer in the plan of "
                        f"{layout.root} (the spec changed after submission); nothing was run; submit again")
    return run_id


def run_id_at(layout: CampaignLayout, task_index: int) -> str:
    """The run id of manifest row ``task_index`` (0-based), as a job array task names it."""
    planned = layout.run_ids()
    if not 0 <= task_index < len(planned):
        raise SpecError(f"--task-index {task_index}: the manifest of {layout.root} has rows 0 to "
                        f"{len(planned) - 1}; the job array was submitted for another plan: submit again")
    return planned[task_index]
