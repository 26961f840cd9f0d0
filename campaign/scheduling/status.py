"""``campaign status``: the state of every run, from the runs' own state files and the scheduler's view.

The seam for schedulers is :func:`merge_views`: a run's own ``state.json`` is the record when it
says done, and when it says failed unless the scheduler has the run queued again or says the task
was cancelled or timed out (see :data:`SHOWN_OVER_FAILED`); otherwise what a scheduler says of a
queued, running, cancelled, timed-out or failed task shows through. :func:`scheduler_views` asks
each backend named in ``scheduler.json`` (``campaign.scheduling.submissions``' record: the ``backend`` of each of
its ``submissions``) for its ``views(layout)``.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from campaign.scheduling.backends import get_backend
from campaign.scheduling.backends.base import SchedulerView
from campaign.errors import CampaignError
from campaign.layout import CampaignLayout
from campaign.running.progress import format_seconds
from campaign.running.thermo import ThermoTail
from campaign.running.state import DONE, FAILED, MISSING, PLANNED, RUNNING, missing_input, RunState
from campaign.running.hosts import other_host, stale_reason
from campaign.running.recovery import read_state

#: scheduler states that show through a run's own state when that is not done/failed
SHOWN_THROUGH = ("queued", "running", "cancelled", "timeout", "failed")
#: scheduler states that end a ``running`` state whose runner never wrote its end
ENDS_RUNNING = ("cancelled", "timeout", "failed")
#: scheduler states that show through a ``failed`` own state: a resubmitted task still queued, or the
#: scancel / time limit that ended the task which ran it. A task whose run fails on its own ends FAILED,
#: never CANCELLED or TIMEOUT; SLURM signals the runner and LIGGGHTS at once, so the runner may record
#: LIGGGHTS's exit code rather than ``interrupted``. (``running`` does not: the task that wrote
#: ``failed`` shows RUNNING until its process ends, and a resubmitted one writes ``running`` at once.)
SHOWN_OVER_FAILED = ("queued", "cancelled", "timeout")


@dataclass
class RunStatus:
    """One row of ``campaign status``."""

    run_id: str
    state: str
    reason: str | None = None
    source: str = "state.json"
    job_id: str = ""
    step: int | None = None
    n_steps: int | None = None
    own: RunState | None = None

    @property
    def progress(self) -> float | None:
        if self.state == DONE:
            return 1.0
        if self.step is None or not self.n_steps:
            return None
        return min(1.0, self.step / self.n_steps)

    def to_json(self) -> dict[str, Any]:
        own = self.own or RunState(run_id=self.run_id)
        return {"run_id": self.run_id, "state": self.state, "reason": self.reason, "cause": own.cause,
                "source": self.source, "job_id": self.job_id or None, "step": self.step,
                "n_steps": self.n_steps, "progress": self.progress, "wall_s": own.wall_s,
                "attempt": own.attempt, "host": own.host, "started_at": own.started_at,
                "finished_at": own.finished_at, "particle_steps_per_core_s": own.particle_steps_per_core_s}


def _own_row(state: RunState) -> RunStatus:
    """A row from the run's own state alone (a stale ``running`` state says so in its reason)."""
    reason = state.reason
    if state.state == RUNNING:
        why = stale_reason(state)
        if why is not None:
            reason = f"stale: {why}; the next `campaign run` restarts it"
        elif other_host(state):
            reason = f"on host {state.host}, pid {state.runner_pid}"
    return RunStatus(run_id=state.run_id, state=state.state, reason=reason, own=state)


def merge_views(own_states: dict[str, RunState], views: dict[str, SchedulerView]) -> dict[str, RunStatus]:
    """Merge the runs' own states with a scheduler's views, run by run (the rule is in the module docstring).

    A ``running`` own state is ended by a scheduler ``cancelled``/``timeout``/``failed`` (its runner died
    without writing); a ``planned`` one shows any of ``queued``/``running``/``cancelled``/``timeout``/``failed``;
    a ``failed`` one shows a resubmitted task that is ``queued``, or the ``cancelled``/``timeout`` that
    ended its task. ``done`` always stays.
    """
    merged: dict[str, RunStatus] = {}
    for run_id, own in own_states.items():
        row = _own_row(own)
        view = views.get(run_id)
        if view is not None:
            row.job_id = view.job_id
            shows = (own.state == PLANNED and view.state in SHOWN_THROUGH) or \
                    (own.state == RUNNING and view.state in ENDS_RUNNING) or \
                    (own.state == FAILED and view.state in SHOWN_OVER_FAILED)
            if shows:
                row.state, row.source = view.state, "scheduler"
                row.reason = view.detail or f"the scheduler says {view.state}"
                if own.state == RUNNING:
                    row.reason += " (the run's own state still said running: its runner never wrote the end)"
        merged[run_id] = row
    return merged


def scheduler_views(layout: CampaignLayout) -> tuple[dict[str, SchedulerView], list[str]]:
    """The views of the backends named in ``scheduler.json`` (none without it), and notes on those that failed."""
    try:
        record = json.loads(layout.scheduler.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return {}, []
    except json.JSONDecodeError as exc:
        return {}, [f"{layout.scheduler} is not valid JSON ({exc}); scheduler views left out"]
    if isinstance(record, dict) and isinstance(record.get("submissions"), list):  # campaign.scheduling.submissions' record
        names = sorted({str(s.get("backend", "slurm")) for s in record["submissions"] if isinstance(s, dict)})
    elif isinstance(record, dict):
        names = record.get("backends") or [record.get("backend", "slurm")]
    else:
        names = ["slurm"]
    views: dict[str, SchedulerView] = {}
    notes: list[str] = []
    for name in names:
        try:
            views.update(get_backend(name).views(layout))
        except (CampaignError, ImportError, OSError) as exc:
            notes.append(f"the {name} backend's view is left out: {exc}")
    return views, notes


def collect_status(layout: CampaignLayout) -> tuple[list[RunStatus], list[str]]:
    """Every planned run's status, in manifest order, and notes on views that could not be read.

    A run that has no state of its own and that no scheduler shows, whose folder, deck or run.json is
    missing, shows ``missing`` with what is missing (a run that tried to start records ``failed`` itself,
    unless its whole folder is gone).
    """
    rows = layout.read_manifest()
    own = {row["run_id"]: read_state(layout.run(row["run_id"])) for row in rows}
    views, notes = scheduler_views(layout)
    merged = merge_views(own, views)
    statuses = []
    for row in rows:
        status = merged[row["run_id"]]
        if status.state == PLANNED and status.source == "state.json":
            why = missing_input(layout.run(row["run_id"]))
            if why is not None:  # a damaged state file of a run that never wrote output says so too
                status.state, status.reason = MISSING, "; ".join(w for w in (status.reason, why) if w)
        try:
            status.n_steps = int(float(row.get("n_steps") or 0)) or None
        except ValueError:
            status.n_steps = None
        if status.state in (RUNNING, FAILED) or status.own is not None and status.own.state == RUNNING:
            tail = ThermoTail.last_bytes(layout.run(row["run_id"]).screen)
            status.step = tail.step
        statuses.append(status)
    return statuses, notes


def _progress_words(status: RunStatus) -> str:
    if status.state == DONE:
        return "100%"
    if status.step is None:
        return "-"
    fraction = status.progress
    return f"{status.step}/{status.n_steps} {fraction:.0%}" if fraction is not None else str(status.step)


def format_table(statuses: list[RunStatus], notes: list[str] | None = None) -> str:
    """The status table: run, state, progress, wall time, attempt, reason; then counts and notes."""
    header = ("run", "state", "progress", "wall", "try", "reason")
    lines = [header]
    for s in statuses:
        own = s.own or RunState(run_id=s.run_id)
        wall = "-" if own.wall_s is None else f"{own.wall_s:.1f} s" if own.wall_s < 60 else format_seconds(own.wall_s)
        lines.append((s.run_id, s.state, _progress_words(s), wall, str(own.attempt or "-"), s.reason or ""))
    widths = [max(len(line[i]) for line in lines) for i in range(len(header) - 1)]
    text = ["  ".join(cell.ljust(width) for cell, width in zip(line[:-1], widths)) + "  " + line[-1]
            for line in lines]
    counts: dict[str, int] = {}
    for s in statuses:
        counts[s.state] = counts.get(s.state, 0) + 1
    text.append(f"{len(statuses)} runs: " + ", ".join(f"{n} {state}" for state, n in sorted(counts.items())))
    text.extend(f"note: {note}" for note in notes or [])
    return "\n".join(line.rstrip() for line in text)


def status_json(statuses: list[RunStatus]) -> str:
    """``campaign status --json``: a JSON array, one object per run (``run_id``, ``state``, ``reason``, ...)."""
    return json.dumps([s.to_json() for s in statuses], indent=2)
