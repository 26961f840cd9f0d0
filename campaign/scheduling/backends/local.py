"""This machine as a scheduler: the hooks of :class:`campaign.scheduling.backends.base.Scheduler` for a job that runs
here, detached, so that ``campaign submit --scheduler local`` and a study's wait look as they do on SLURM.

A submission is one job (one array, whatever its size): ``templates/jobs/local.sh.j2`` runs
``campaign run DIR --only RUN_ID ... --jobs N`` (the pool of :mod:`campaign.running.pool`, N runs at a
time: the throttle, else the cores), in a session of its own (``setsid``), its output in ``jobs/logs/``.
Its job id is ``host:pid:start`` (the pid of the job's process group and the second it started, so that
a reused pid is never taken for it). After other local jobs (the throttle across submissions) it waits
for their pids to end first. ``views`` says of each run of a live job ``queued`` (not started yet, or failed in an earlier attempt
and waiting for its turn in this one) or ``running``, and of a run that its ended job never finished ``cancelled`` (after ``campaign cancel``)
or ``failed``; ``campaign cancel`` sends SIGTERM to the job's process group, on which the pool stops
its runs cleanly (they end ``failed``, cause ``interrupted``) and starts no other.

Every program runs through :func:`campaign.shell.run`.
"""
from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from pathlib import Path

from campaign import shell
from campaign.errors import RunError
from campaign.layout import CampaignLayout
from campaign.running.hosts import hostname, process_started, START_TIME_TOLERANCE_S
from campaign.running.recovery import read_state
from campaign.running.runner import default_jobs
from campaign.running.state import DONE, FAILED, RUNNING
from campaign.scheduling.backends.base import JobArray, Scheduler, SchedulerView
from campaign.scheduling.chunks import ArrayLimits
from campaign.scheduling.jobscript import JobScript, render_job_script
from campaign.scheduling.profile import SubmitOptions
from campaign.scheduling.submissions import Submission, read_submissions

__all__ = ["LocalBackend", "job_id_of", "parse_job_id_words"]

#: what the launcher prints: the pid of the job's process (its session and process group leader)
_LAUNCH = 'setsid bash "$0" "$@" > "$LOG_OUT" 2> "$LOG_ERR" < /dev/null & echo "$!"'


def job_id_of(pid: int, started: float, host: str | None = None) -> str:
    """The job id of a local job: ``host:pid:start`` (start in whole seconds since the epoch)."""
    return f"{host or hostname()}:{pid}:{int(started)}"


def parse_job_id_words(job_id: str) -> tuple[str, int, int] | None:
    """(host, pid, start) of a local job id, or None for an id of another form."""
    words = job_id.rsplit(":", 2)
    if len(words) != 3 or not words[1].isdigit() or not words[2].isdigit():
        return None
    return words[0], int(words[1]), int(words[2])


def _alive(job_id: str) -> bool:
    """Whether the local job ``job_id`` still runs on this host (its pid alive and started at its second)."""
    words = parse_job_id_words(job_id)
    if words is None or words[0] != hostname():
        return False
    started = process_started(words[1])
    return started is not None and abs(int(started) - words[2]) <= START_TIME_TOLERANCE_S


class LocalBackend(Scheduler):
    """Runs a submission as one detached job on this machine; see the module docstring."""

    name = "local"
    template = "local.sh.j2"
    programs = ("bash", "setsid")

    def limits(self, options: SubmitOptions) -> ArrayLimits:
        """No site limits: a submission is one job, whatever its size (``chunk_size`` is SLURM's)."""
        return ArrayLimits(max_submit_jobs=options.max_submit_jobs)

    def directives(self, layout: CampaignLayout, array: JobArray) -> list[str]:
        return []

    def array_words(self, array: JobArray) -> str:
        jobs = array.options.throttle or default_jobs(array.options.ranks)
        return f"one local job, {jobs} run(s) at a time"

    def render_array(self, layout: CampaignLayout, array: JobArray, number: int) -> str:
        """The job script: the pool over the array's runs, ``throttle`` (else the cores / ranks) at a time."""
        root = CampaignLayout(layout.root.absolute())
        options = array.options
        jobs = options.throttle or default_jobs(options.ranks)
        command = [*self.command, "run", str(root.root), "--ranks", str(options.ranks), "--retry-failed",
                   "--jobs", str(jobs), "--only", *[array.tasks[row] for row in sorted(array.tasks)]]
        script = JobScript(campaign_dir=str(root.root), number=number, tasks=array.tasks, run_command=command,
                           modules=list(self.profile.modules), directives=[], offset=array.offset)
        return render_job_script(self.template, script)

    def submit_command(self, script: Path, after: Sequence[Submission]) -> list[str]:
        pids = [str(words[1]) for s in after if (words := parse_job_id_words(s.job_id)) is not None]
        logs = script.parent / "logs"
        number = script.stem.rsplit("-", 1)[-1]
        return ["env", f"LOG_OUT={logs / f'local-{number}.out'}", f"LOG_ERR={logs / f'local-{number}.err'}",
                "bash", "-c", _LAUNCH, str(script), *pids]

    def parse_job_id(self, stdout: str) -> str:
        words = stdout.split()
        if not words or not words[-1].isdigit():
            raise RunError(f"the local job did not start: its launcher printed {stdout.strip()!r}, not a pid; "
                           f"see jobs/logs/ of the campaign")
        pid = int(words[-1])
        started = process_started(pid)
        if started is None:  # it ended already (nothing to run): its id still names it
            started = time.time()
        return job_id_of(pid, started)

    def live_jobs(self, job_ids: Iterable[str]) -> set[str]:
        return {job_id for job_id in job_ids if _alive(job_id)}

    def queued_jobs(self) -> int:
        return 0  # no queue to fill on this machine

    def cancel_command(self, job_ids: Sequence[str]) -> list[str]:
        groups = [f"-{words[1]}" for job_id in job_ids if (words := parse_job_id_words(job_id)) is not None]
        return ["kill", "-TERM", "--", *groups]

    def views(self, layout: CampaignLayout) -> dict[str, SchedulerView]:
        """Each run of its latest local submission: ``queued`` or ``running`` while the job lives, and, once
        it ended, ``cancelled`` (after campaign cancel) or ``failed`` for a run it left unfinished."""
        latest: dict[str, Submission] = {}
        for submission in read_submissions(layout):
            if submission.backend == self.name:
                for run_id in submission.tasks.values():
                    latest[run_id] = submission
        alive = {job_id: _alive(job_id) for job_id in {s.job_id for s in latest.values()}}
        views: dict[str, SchedulerView] = {}
        for run_id, submission in latest.items():
            words = parse_job_id_words(submission.job_id)
            if words is None or words[0] != hostname():
                continue  # a job of another machine: nothing to say from here
            own = read_state(layout.run(run_id)).state
            if alive[submission.job_id]:  # a failed run of an earlier attempt waits for its turn in this job
                state = "running" if own == RUNNING else "queued" if own != DONE else ""
                detail = f"local job {submission.job_id} {'runs it' if state == 'running' else 'will run it'}"
            elif own in (DONE, FAILED):
                continue  # the run's own record says how it ended
            elif submission.cancelled_at:
                state, detail = "cancelled", f"local job {submission.job_id} cancelled at {submission.cancelled_at}"
            else:
                state, detail = "failed", (f"local job {submission.job_id} ended without finishing this run "
                                           f"(killed?); see {layout.jobs_dir / 'logs'}")
            if state:
                views[run_id] = SchedulerView(run_id=run_id, state=state, job_id=submission.job_id, detail=detail)
        return views
