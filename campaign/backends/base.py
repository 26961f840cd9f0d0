"""Schedulers behind one template: the generic flow of ``campaign submit`` here, a few hooks per scheduler.

A scheduler only decides *where and when* a run executes. What a run does, and how its state is
recorded, is the same code everywhere: :func:`campaign.runner.run_one` (every job script runs
``campaign run DIR --task-index I``, which ends in that function).

:meth:`Scheduler.submit` is the flow, the same for every scheduler (as submitit's executors share
theirs): the runs are split into job arrays (:meth:`Scheduler.arrays`), and for each array the script
is rendered (:mod:`campaign.jobscript`) and written to ``DIR/jobs/submit-<n>.sh``, queued through
:func:`campaign.shell.run`, its job id read from the scheduler's answer, and the submission recorded
in ``DIR/scheduler.json`` (:mod:`campaign.submissions`) before the next array is queued. A scheduler
(``campaign/backends/slurm.py``; PBS would be one more module) fills in:

- ``name``, ``template`` (its job script in ``templates/jobs/``, extending ``base.sh.j2``) and
  ``programs`` (the commands it needs on PATH);
- :meth:`Scheduler.directives`: the header lines of one array's script;
- :meth:`Scheduler.submit_command` and :meth:`Scheduler.parse_job_id`: how a script is queued and
  where the job id is in the answer;
- :meth:`Scheduler.check`: the site's limits, checked before anything is written or queued;
- :meth:`Scheduler.views`: what the scheduler says of the recorded jobs, for ``campaign status``;
- and, if need be, :meth:`Scheduler.arrays` (one array by default).
"""
from __future__ import annotations

import shutil
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import ClassVar

from campaign import atomic, shell
from campaign.cluster import ClusterProfile, SubmitOptions
from campaign.jobscript import JobScript, campaign_command, render_job_script, task_command, task_indices
from campaign.layout import CampaignLayout
from campaign.state import utc_now
from campaign.submissions import Submission, next_submission_number, record_submission

__all__ = ["JobArray", "PreparedArray", "Scheduler", "SchedulerView"]


@dataclass(frozen=True)
class SchedulerView:
    """What a scheduler says of one run: ``queued``, ``running``, ``done``, ``failed``,
    ``cancelled``, ``timeout`` or ``unknown``, with the scheduler's own words in ``detail``."""

    run_id: str
    state: str
    job_id: str = ""
    detail: str = ""


@dataclass(frozen=True)
class JobArray:
    """One job array of a submission: its tasks (manifest row -> run id) and the options it is queued with."""

    tasks: dict[int, str]
    options: SubmitOptions


@dataclass(frozen=True)
class PreparedArray:
    """A job array with its submission number and the text of its script, before anything is written."""

    number: int
    array: JobArray
    script: str


class Scheduler(ABC):
    """A batch scheduler that queues job arrays of runs; see the module docstring for the hooks."""

    #: the name ``campaign submit --scheduler`` and ``scheduler.json`` use
    name: ClassVar[str]
    #: the job script template in ``templates/jobs/``
    template: ClassVar[str]
    #: the commands that must be on PATH to submit and to ask about jobs
    programs: ClassVar[tuple[str, ...]]

    def __init__(self, profile: ClusterProfile | None = None, command: list[str] | None = None) -> None:
        self.profile = profile or ClusterProfile(source="no cluster profile")
        self.command = command or campaign_command()

    def is_present(self) -> bool:
        """Whether this scheduler's commands are on PATH here."""
        return all(shutil.which(program) is not None for program in self.programs)

    # --- the generic flow ---------------------------------------------------------------------------

    def prepare(self, layout: CampaignLayout, run_ids: list[str], options: SubmitOptions,
                number: int | None = None) -> list[PreparedArray]:
        """Every job array a submission of ``run_ids`` queues, numbered from ``number`` (default: the next
        submission number) and rendered; nothing is written."""
        first = number or next_submission_number(layout)
        arrays = self.arrays(layout, task_indices(layout, run_ids), options)
        return [PreparedArray(first + k, array, self.render_array(layout, array, first + k))
                for k, array in enumerate(arrays)]

    def render_array(self, layout: CampaignLayout, array: JobArray, number: int) -> str:
        """The job script of one array: the base script's task lines, this scheduler's directives."""
        root = CampaignLayout(layout.root.absolute())
        script = JobScript(campaign_dir=str(root.root), number=number, tasks=array.tasks,
                           run_command=task_command(self.command, root.root, array.options.ranks),
                           modules=list(self.profile.modules), directives=self.directives(root, array))
        return render_job_script(self.template, script)

    def render(self, layout: CampaignLayout, run_ids: list[str], options: SubmitOptions,
               number: int | None = None) -> str:
        """The job script(s) :meth:`submit` would write for ``run_ids``, one after the other (a dry run)."""
        return "".join(prepared.script for prepared in self.prepare(layout, run_ids, options, number))

    def submit(self, layout: CampaignLayout, run_ids: list[str], options: SubmitOptions) -> list[Submission]:
        """Queue ``run_ids``: for each job array write its script, queue it, record it; return the records.

        :meth:`check` runs first, so a submission the site refuses writes and queues nothing. Each
        array is recorded as soon as it is queued, so an array refused later leaves the earlier ones
        on record (``campaign status`` sees them).
        """
        prepared = self.prepare(layout, run_ids, options)
        self.check(layout, [p.array for p in prepared])
        layout.job_logs_dir.mkdir(parents=True, exist_ok=True)  # schedulers do not create output folders
        recorded: list[Submission] = []
        for array in prepared:
            path = layout.job_script(array.number)
            atomic.write_text(path, array.script)
            path.chmod(0o755)
            submitted_at = utc_now()
            answer = shell.run(self.submit_command(path, recorded), cwd=layout.root, timeout=120, check=True)
            submission = Submission(backend=self.name, job_id=self.parse_job_id(answer.stdout), number=array.number,
                                    script=str(path.relative_to(layout.root)), submitted_at=submitted_at,
                                    tasks=array.array.tasks, options=asdict(array.array.options))
            record_submission(layout, submission)
            recorded.append(submission)
        return recorded

    # --- the hooks --------------------------------------------------------------------------------------

    def arrays(self, layout: CampaignLayout, tasks: dict[int, str], options: SubmitOptions) -> list[JobArray]:
        """How the tasks of one submission are split into job arrays: one array of all of them."""
        return [JobArray(tasks, options)]

    def check(self, layout: CampaignLayout, arrays: Sequence[JobArray]) -> None:
        """Raise :class:`~campaign.errors.RunError` if the site would refuse these arrays (default: no limit)."""

    @abstractmethod
    def directives(self, layout: CampaignLayout, array: JobArray) -> list[str]:
        """The scheduler's header lines of one array's script (each one word, already quoted)."""

    @abstractmethod
    def submit_command(self, script: Path, earlier: Sequence[Submission]) -> list[str]:
        """The command that queues ``script``; ``earlier`` are the arrays this submission queued before it."""

    @abstractmethod
    def parse_job_id(self, stdout: str) -> str:
        """The job id in the output of :meth:`submit_command`."""

    @abstractmethod
    def views(self, layout: CampaignLayout) -> dict[str, SchedulerView]:
        """The scheduler's view of the campaign's runs, by run id (empty if it knows of none)."""
