"""``campaign submit``: pick the unfinished runs, and queue them with a scheduler.

The pieces, each small and tested on its own:

* :func:`campaign_rows` / :func:`campaign_states`: each run's state as ``campaign status`` shows it
  (own record merged with the scheduler's view); :func:`select_runs` picks the runs a submission
  takes from those states; :func:`settle_ended_tasks` records the end a killed task could not.
* :func:`submit_campaign`: the whole command, called by the CLI. The scheduler
  (:class:`campaign.scheduling.backends.base.Scheduler`) does the rest: job arrays under the site's limits with
  the throttle across them (:mod:`campaign.scheduling.chunks`), their scripts (:mod:`campaign.scheduling.jobscript`),
  queueing, and the record in ``scheduler.json`` (:mod:`campaign.scheduling.submissions`).
"""
from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from contextlib import nullcontext
from dataclasses import dataclass, replace
from pathlib import Path

from filelock import FileLock, Timeout

from campaign.scheduling.backends import get_backend
from campaign.scheduling.backends.base import Scheduler
from campaign.scheduling.profile import find_profile, resolve_options, with_scheduler
from campaign.errors import RunError
from campaign.layout import CampaignLayout
from campaign.running.claims import claim_lock
from campaign.running.state import FAILED, RETAKEN_CAUSES, RUNNING, write_state
from campaign.running.hosts import utc_now
from campaign.running.recovery import read_state
from campaign.scheduling.status import RunStatus, merge_views
from campaign.scheduling.submissions import Submission

#: Runs ``--only-failed`` takes: they ended without success, by their own account or the scheduler's.
RETRYABLE = ("failed", "cancelled", "timeout")


# --- which runs to submit ----------------------------------------------------------------------------

def select_runs(run_ids: Iterable[str], states: Mapping[str, str], only_failed: bool,
                causes: Mapping[str, str | None] | None = None, retake_cancelled: bool = False) -> list[str]:
    """The runs a submission takes: ``planned`` ones and the ``failed`` ones whose own ``causes`` say they
    were not at fault (``interrupted``, ``missing_deck``: the rule of a local ``campaign run``,
    :data:`campaign.running.state.RETAKEN_CAUSES`), with ``retake_cancelled`` (a study sending its runs again)
    the ``cancelled`` ones too, or with ``only_failed`` the failed, cancelled and timed-out ones. Never a done,
    running or queued run."""
    if only_failed:
        return [r for r in run_ids if states.get(r, "planned") in RETRYABLE]
    causes = causes or {}
    return [r for r in run_ids if states.get(r, "planned") == "planned"
            or states.get(r) == "failed" and causes.get(r) in RETAKEN_CAUSES
            or retake_cancelled and states.get(r) == "cancelled"]


def campaign_rows(layout: CampaignLayout, backend: Scheduler | None) -> dict[str, RunStatus]:
    """Every planned run as ``campaign status`` shows it (its own record merged with the scheduler's
    view by :func:`campaign.scheduling.status.merge_views`): run id -> ``RunStatus``, in manifest order."""
    own = {r: read_state(layout.run(r)) for r in layout.run_ids()}
    views = backend.views(layout) if backend is not None else {}
    return merge_views(own, views)


def campaign_states(layout: CampaignLayout, backend: Scheduler | None) -> dict[str, str]:
    """:func:`campaign_rows` reduced to each run's state word."""
    return {r: row.state for r, row in campaign_rows(layout, backend).items()}


def settle_ended_tasks(layout: CampaignLayout, rows: Mapping[str, RunStatus], run_ids: Iterable[str]) -> list[str]:
    """Record ``failed`` (cause ``interrupted``) for runs whose state still says ``running`` although the
    scheduler says their task ended (TIMEOUT, CANCELLED, NODE_FAIL: killed before the runner wrote its
    end). Without this, a resubmitted task on another node would find the run "running on node-3" and
    leave it alone. Done under the runners' claim lock; returns the run ids it settled."""
    settled: list[str] = []
    stale = [r for r in run_ids if rows[r].own is not None and rows[r].own.state == RUNNING]
    if not stale:
        return settled
    with claim_lock(layout):
        for run_id in stale:
            paths = layout.run(run_id)
            found = read_state(paths)
            if found.state != RUNNING or found.attempt != rows[run_id].own.attempt:
                continue  # a runner moved on meanwhile
            write_state(paths, replace(found, state=FAILED, cause="interrupted", finished_at=utc_now(),
                                       reason=f"{rows[run_id].reason}; recorded by campaign submit, as its "
                                              f"runner could not"))
            settled.append(run_id)
    return settled


@dataclass
class SubmitResult:
    """What ``campaign submit`` did: the job arrays it queued (none for a dry run or nothing to do), the
    runs it took, and the script text (every array's, one after the other, with its boundaries in a dry run)."""

    submissions: list[Submission]
    run_ids: list[str]
    script: str
    counts: dict[str, int]
    dry_run: bool
    backend: str = "slurm"
    #: the job arrays a dry run would queue
    planned_arrays: int = 0

    @property
    def left(self) -> list[str]:
        """Runs taken but not queued (an array that found no room, or stopped waiting for it): still planned."""
        queued = {r for s in self.submissions for r in s.tasks.values()}
        return [] if self.dry_run else [r for r in self.run_ids if r not in queued]

    @property
    def job_ids(self) -> list[str]:
        return [s.job_id for s in self.submissions]

    @property
    def job_id(self) -> str:
        """The job id, or the ids of several arrays joined by commas (empty if nothing was queued)."""
        return ",".join(self.job_ids)

    def summary(self, layout: CampaignLayout, only_failed: bool) -> str:
        tally = ", ".join(f"{n} {s}" for s, n in sorted(self.counts.items()))
        if not self.run_ids:
            hint = ("" if only_failed or not any(self.counts.get(s) for s in RETRYABLE)
                    else f"; resubmit the failed, cancelled or timed-out ones with "
                         f"campaign submit {layout.root} --only-failed")
            return f"nothing to submit ({tally}){hint}"
        if self.dry_run:
            arrays = "" if self.planned_arrays < 2 else f" in {self.planned_arrays} job arrays"
            return f"dry run: {len(self.run_ids)} run(s) would be submitted{arrays} ({tally}); nothing was queued"
        again = f"campaign submit {layout.root}{' --only-failed' if only_failed else ''}"
        left = (f"; {len(self.left)} run(s) not queued yet stay as they were: {again} queues them"
                if self.left else "")
        if not self.submissions:
            return f"nothing queued{left}"
        queued = len(self.run_ids) - len(self.left)
        if len(self.submissions) == 1:
            return (f"submitted {queued} run(s) as {self.backend} array job {self.job_id} (script "
                    f"{layout.root / self.submissions[0].script}){left}; watch them with: "
                    f"campaign status {layout.root}")
        return (f"submitted {queued} run(s) as {len(self.submissions)} {self.backend} array jobs "
                f"{', '.join(self.job_ids)} (scripts in {layout.jobs_dir}){left}; watch them with: "
                f"campaign status {layout.root}; stop them all with: campaign cancel {layout.root}")


def submit_campaign(directory: Path, *, scheduler: str | None = None, profile_path: Path | None = None,
                    ranks: int | None = None, partition: str | None = None, time_limit: str | None = None,
                    throttle: int | None = None, account: str | None = None,
                    extra_args: list[str] | None = None, dry_run: bool = False,
                    only_failed: bool = False, chunk_size: int | None = None, max_submit_jobs: int | None = None,
                    wait: bool = True, report: Callable[[str], None] | None = None,
                    only: Iterable[str] | None = None, retake_cancelled: bool = False) -> SubmitResult:
    """Submit the unfinished runs of the campaign in ``directory`` (see the module docstring); with ``only``,
    those of these runs, and with ``retake_cancelled`` the cancelled ones among them too (a study's runs:
    :func:`campaign.scheduling.execution.execute`).

    Command-line values override the cluster profile's (:func:`campaign.scheduling.profile.resolve_options`).
    ``report`` gets a line for each job array as it is queued, or while it waits for room in the
    user's queue (``wait``; without it, such an array and the ones after it stay planned).
    """
    layout = CampaignLayout(Path(directory).absolute()).require()
    profile = find_profile(layout, profile_path)
    options = resolve_options(profile, ranks=ranks, partition=partition, time_limit=time_limit,
                              throttle=throttle, account=account, extra_args=extra_args, dry_run=dry_run,
                              chunk_size=chunk_size, max_submit_jobs=max_submit_jobs)
    name = with_scheduler(profile, scheduler)
    backend = get_backend(name, profile=profile)
    if not dry_run and not backend.is_present():
        raise RunError(f"scheduler {name!r} is not available here (its commands are not on PATH); "
                       f"submit from a login node of the cluster, or try --dry-run to see the script")
    try:
        # a dry run writes nothing, not even the lock file
        with nullcontext() if dry_run else FileLock(str(layout.scheduler_lock)).acquire(timeout=60):
            rows = campaign_rows(layout, backend if backend.is_present() else None)
            states = {r: row.state for r, row in rows.items()}
            chosen = set(only) if only is not None else None
            run_ids = select_runs([r for r in states if chosen is None or r in chosen], states, only_failed,
                                  {r: row.own.cause if row.own is not None else None for r, row in rows.items()},
                                  retake_cancelled)
            counts = dict(Counter(states.values()))
            if not run_ids:
                return SubmitResult([], [], "", counts, dry_run, name)
            if dry_run:
                plan = backend.prepare(layout, run_ids, options)
                return SubmitResult([], run_ids, backend.render_plan(plan), counts, True, name, len(plan.arrays))
            settle_ended_tasks(layout, rows, run_ids)
            submissions = backend.submit(layout, run_ids, options, report=report, wait=wait)
            script = "".join((layout.root / s.script).read_text(encoding="utf-8") for s in submissions)
            return SubmitResult(submissions, run_ids, script, counts, False, name)
    except Timeout as exc:
        raise RunError(f"another campaign submit holds {layout.scheduler_lock} for over 60 s (it may be waiting "
                       f"for room in your queue); wait for it, stop it with Ctrl-C, or delete the file if no "
                       f"submit is running") from exc
