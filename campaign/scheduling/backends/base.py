"""Schedulers behind one template: the generic flow of ``campaign submit`` and ``cancel``, a few hooks per scheduler.

A scheduler only decides *where and when* a run executes. What a run does, and how its state is
recorded, is the same code everywhere: :func:`campaign.running.runner.run_one` (every job script runs
``campaign run DIR --task-index I``, which ends in that function).

:meth:`Scheduler.submit` is the flow, the same for every scheduler (as submitit's executors share
theirs). The runs are split into job arrays under the site's limits (:meth:`Scheduler.limits`,
:meth:`Scheduler.arrays`, the arithmetic in :mod:`campaign.scheduling.chunks`), with the throttle split over
them so that it holds across the campaign. For each array, in turn: wait in the tool while the
user's queue has no room for it (``MaxSubmitJobs``), render its script (:mod:`campaign.scheduling.jobscript`)
into ``DIR/jobs/submit-<n>.sh``, queue it through :func:`campaign.shell.run` to start after the
arrays the throttle makes it wait for, read its job id, and record it in ``DIR/scheduler.json``
(:mod:`campaign.scheduling.submissions`) before the next one is queued. :meth:`Scheduler.cancel` cancels
every recorded array that is still in the queue. A scheduler (``campaign/scheduling/backends/slurm.py``; PBS
would be one more module) fills in:

- ``name``, ``template`` (its job script in ``templates/jobs/``, extending ``base.sh.j2``) and
  ``programs`` (the commands it needs on PATH);
- :meth:`Scheduler.directives`: the header lines of one array's script;
- :meth:`Scheduler.submit_command` and :meth:`Scheduler.parse_job_id`: how a script is queued (to
  start after other arrays) and where the job id is in the answer (and :meth:`Scheduler.find_job_words`: how to
  find a job queued whose id the answer did not hold);
- :meth:`Scheduler.limits` and :meth:`Scheduler.check`: the site's limits, read and checked before
  anything is written or queued;
- :meth:`Scheduler.views`: what the scheduler says of the recorded jobs, for ``campaign status``;
- :meth:`Scheduler.live_jobs`, :meth:`Scheduler.queued_jobs`, :meth:`Scheduler.cancel_command`:
  which arrays are still in the queue, how many jobs the user has queued, how jobs are cancelled;
- and, if need be, :meth:`Scheduler.arrays` (by default :func:`campaign.scheduling.chunks.split_into_chunks`).
"""
from __future__ import annotations

import shutil
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import ClassVar

from campaign import atomic, shell
from campaign.scheduling.chunks import ArrayLimits, Chunk, index_ranges, split_into_chunks, split_throttle
from campaign.scheduling.profile import ClusterProfile, SubmitOptions
from campaign.errors import RunError
from campaign.scheduling.jobscript import JobScript, campaign_command, render_job_script, task_command, task_indices
from campaign.layout import CampaignLayout
from campaign.running.hosts import utc_now
from campaign.scheduling.submissions import (Submission, cancel_sequence, mark_cancelled, next_submission_number,
                                             read_submissions, record_submission)

__all__ = ["JobArray", "PreparedArray", "ROOM_POLL_S", "Scheduler", "SchedulerView", "SubmitPlan"]

#: seconds between looks at the queue while an array waits in the tool for room under MaxSubmitJobs
ROOM_POLL_S = 30.0

Report = Callable[[str], None]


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
    """One job array of a submission: its tasks (manifest row -> run id), the options it is queued with,
    and its offset (task index = manifest row - offset)."""

    tasks: dict[int, str]
    options: SubmitOptions
    offset: int = 0

    @property
    def indices(self) -> list[int]:
        """The array's task indices, in row order (those of its :class:`~campaign.scheduling.chunks.Chunk`)."""
        return Chunk(self.tasks, self.offset).indices


@dataclass(frozen=True)
class PreparedArray:
    """A job array with its submission number, the text of its script, and its place in the submission:
    ``position`` (0-based) and ``waits_for``, the position of the array it starts after (the throttle)."""

    number: int
    array: JobArray
    script: str
    position: int = 0
    waits_for: int | None = None


@dataclass(frozen=True)
class SubmitPlan:
    """Every array one submission queues, the limits that shaped them, and the campaign's throttle."""

    arrays: list[PreparedArray]
    limits: ArrayLimits
    throttle: int | None = None

    @property
    def run_count(self) -> int:
        return sum(len(p.array.tasks) for p in self.arrays)


class Scheduler(ABC):
    """A batch scheduler that queues job arrays of runs; see the module docstring for the hooks."""

    #: the name ``campaign submit --scheduler`` and ``scheduler.json`` use
    name: ClassVar[str]
    #: the job script template in ``templates/jobs/``
    template: ClassVar[str]
    #: the commands that must be on PATH to submit and to ask about jobs
    programs: ClassVar[tuple[str, ...]]
    #: the shortest time (s) between two looks at the scheduler while a study waits (an execution handle)
    poll_interval_s: ClassVar[float] = 0.0

    def __init__(self, profile: ClusterProfile | None = None, command: list[str] | None = None) -> None:
        self.profile = profile or ClusterProfile(source="no cluster profile")
        self.command = command or campaign_command()

    def is_present(self) -> bool:
        """Whether this scheduler's commands are on PATH here."""
        return all(shutil.which(program) is not None for program in self.programs)

    # --- the generic flow ---------------------------------------------------------------------------

    def prepare(self, layout: CampaignLayout, run_ids: list[str], options: SubmitOptions,
                number: int | None = None, limits: ArrayLimits | None = None) -> SubmitPlan:
        """Every job array a submission of ``run_ids`` queues, numbered from ``number`` (default: the next
        submission number) and rendered, under ``limits`` (default: :meth:`limits`); nothing is written."""
        first = number or next_submission_number(layout)
        limits = limits if limits is not None else self.limits(options)
        arrays = self.arrays(layout, task_indices(layout, run_ids), options, limits)
        throttle = split_throttle(options.throttle, [len(a.tasks) for a in arrays])
        arrays = [replace(a, options=replace(a.options, throttle=throttle.per_array)) for a in arrays]
        return SubmitPlan([PreparedArray(first + k, array, self.render_array(layout, array, first + k), k,
                                         throttle.waits_for(k)) for k, array in enumerate(arrays)],
                          limits, options.throttle)

    def render_array(self, layout: CampaignLayout, array: JobArray, number: int) -> str:
        """The job script of one array: the base script's task lines, this scheduler's directives."""
        root = CampaignLayout(layout.root.absolute())
        script = JobScript(campaign_dir=str(root.root), number=number, tasks=array.tasks,
                           run_command=task_command(self.command, root.root, array.options.ranks),
                           modules=list(self.profile.modules), directives=self.directives(root, array),
                           offset=array.offset)
        return render_job_script(self.template, script)

    def render(self, layout: CampaignLayout, run_ids: list[str], options: SubmitOptions,
               number: int | None = None, limits: ArrayLimits | None = None) -> str:
        """The job script(s) :meth:`submit` would write for ``run_ids`` (a dry run). One array: its script
        alone (``sbatch`` takes it as it is). Several: a line saying how the runs were split, then each
        script after a line with its boundaries (rows, task indices, what it waits for)."""
        return self.render_plan(self.prepare(layout, run_ids, options, number, limits))

    def render_plan(self, plan: SubmitPlan) -> str:
        """The text of :meth:`render` for a plan already made."""
        if len(plan.arrays) == 1:
            return plan.arrays[0].script
        rule = "# " + "=" * 98
        parts = [f"{rule}\n# campaign submit: {self.describe_plan(plan)}\n{rule}\n"]
        parts += [f"# {'-' * 98}\n# {self.describe_array(plan, p)}\n# {'-' * 98}\n{p.script}" for p in plan.arrays]
        return "".join(parts)

    def describe_plan(self, plan: SubmitPlan) -> str:
        """One line: how many arrays, and the limits that made them."""
        arrays = "one job array" if len(plan.arrays) == 1 else f"{len(plan.arrays)} job arrays"
        notes = f" ({'; '.join(plan.limits.notes)})" if plan.limits.notes else ""
        return f"{plan.run_count} run(s) in {arrays}{notes}"

    def describe_array(self, plan: SubmitPlan, prepared: PreparedArray, job_ids: Sequence[str] = ()) -> str:
        """One line: which rows the array holds, its task indices, and what it waits for (the throttle)."""
        array = prepared.array
        words = [f"job array {prepared.position + 1} of {len(plan.arrays)} (jobs/submit-{prepared.number}.sh): "
                 f"manifest rows {index_ranges(array.tasks)}, {len(array.tasks)} run(s), {self.array_words(array)}"]
        if array.offset:
            words.append(f"task index + {array.offset} = manifest row")
        if prepared.waits_for is not None:
            earlier = plan.arrays[prepared.waits_for]
            which = f"job array {earlier.position + 1}" + (f" ({job_ids[earlier.position]})"
                                                         if len(job_ids) > earlier.position else "")
            words.append(f"starts after {which} has ended (--throttle {plan.throttle} holds across the campaign)")
        elif prepared.position and plan.throttle is not None:
            words.append(f"runs beside the arrays before it (--throttle {plan.throttle} holds across the campaign)")
        return "; ".join(words)

    def submit(self, layout: CampaignLayout, run_ids: list[str], options: SubmitOptions, *,
               report: Report | None = None, wait: bool = True) -> list[Submission]:
        """Queue ``run_ids``: for each job array wait for room, write its script, queue it, record it.

        :meth:`check` runs first, so a submission the site refuses writes and queues nothing. Each
        array is recorded as soon as it is queued, so an array refused later leaves the earlier ones
        on record (``campaign status`` sees them). With the throttle, the first arrays start after the
        campaign's arrays still in the queue from earlier submissions. An array that finds no room
        under ``MaxSubmitJobs`` waits here (``wait``), else it and the ones after it are left planned;
        waiting also stops at Ctrl-C or when ``campaign cancel`` cancels the campaign meanwhile.
        ``report`` gets one line per array queued or waiting. Returns the arrays queued.
        """
        say = report or (lambda _line: None)
        plan = self.prepare(layout, run_ids, options)
        self.check(layout, plan)
        layout.job_logs_dir.mkdir(parents=True, exist_ok=True)  # schedulers do not create output folders
        started = cancel_sequence(layout)  # a cancel recorded after this one is a cancel made meanwhile
        earlier: list[Submission] = []
        if plan.throttle is not None:
            mine = [s for s in read_submissions(layout) if s.backend == self.name]
            live = self.live_jobs([s.job_id for s in mine]) if mine else set()
            earlier = [s for s in mine if s.job_id in live]
        recorded: list[Submission] = []
        for prepared in plan.arrays:
            if recorded and self._cancelled_since(layout, started):
                say(f"job array {prepared.position + 1} of {len(plan.arrays)} and after are not queued: "
                    f"campaign cancel cancelled this campaign meanwhile")
                break
            limit = plan.limits.max_submit_jobs
            if limit is not None and not self._room(layout, plan, prepared, limit, started, say, wait):
                break
            if prepared.waits_for is not None:
                after = [recorded[prepared.waits_for]]
            else:
                after = earlier if plan.throttle is not None else []
            if after:
                live = self.live_jobs([s.job_id for s in after])
                after = [s for s in after if s.job_id in live]
            path = layout.job_script(prepared.number)
            atomic.write_text(path, prepared.script)
            path.chmod(0o755)
            submitted_at = utc_now()
            try:
                answer = shell.run(self.submit_command(path, after), cwd=layout.root, timeout=120, check=True)
            except RunError as exc:
                if not recorded:
                    raise
                raise RunError(f"{exc}; {len(recorded)} job array(s) queued before it stay queued "
                               f"({', '.join(s.job_id for s in recorded)}); the runs of job array "
                               f"{prepared.position + 1} and after stay planned: campaign submit {layout.root} "
                               f"queues them. If a limit on your queued jobs refused it, give that limit as "
                               f"--max-submit-jobs N, and campaign submit waits for room") from exc
            array = prepared.array
            try:
                job_id = self.parse_job_id(answer.stdout)
            except RunError as exc:  # queued, maybe, but not recorded: say so, and how to find it
                earlier = (f"; the {len(recorded)} job array(s) queued before it are recorded "
                           f"({', '.join(s.job_id for s in recorded)})" if recorded else "")
                raise RunError(f"{exc}; a job may be queued all the same for jobs/submit-{prepared.number}.sh, and "
                               f"it is not recorded in {layout.scheduler} (so campaign cancel cannot reach it, and "
                               f"its runs stay planned): {self.find_job_words(layout)}{earlier}") from exc
            submission = Submission(backend=self.name, job_id=job_id, number=prepared.number,
                                    script=str(path.relative_to(layout.root)), submitted_at=submitted_at,
                                    tasks=array.tasks, options=asdict(array.options), offset=array.offset,
                                    after=[s.job_id for s in after])
            record_submission(layout, submission)
            recorded.append(submission)
            waits = f", after {', '.join(submission.after)}" if submission.after else ""
            say(f"queued {self.name} job {submission.job_id}{waits}: "
                f"{self.describe_array(plan, prepared, [s.job_id for s in recorded])}")
        return recorded

    def _room(self, layout: CampaignLayout, plan: SubmitPlan, prepared: PreparedArray, limit: int, started: int,
              say: Report, wait: bool) -> bool:
        """Whether ``prepared`` may be queued now under ``limit`` jobs of the user's, waiting here for room
        if ``wait``; False if it may not (no wait, Ctrl-C, or a ``campaign cancel`` since ``started``)."""
        needed = len(prepared.array.tasks)
        which = f"job array {prepared.position + 1} of {len(plan.arrays)} (rows {index_ranges(prepared.array.tasks)})"
        later = "it and the arrays after it stay planned: campaign submit queues them when there is room"
        announced = False
        while True:
            if self._cancelled_since(layout, started):  # before the room: a cancel makes room too
                say(f"{which} is not queued: campaign cancel cancelled this campaign meanwhile")
                return False
            queued = self.queued_jobs()
            if queued + needed <= limit:
                if announced:
                    say(f"{which}: the queue has room now ({queued} of your jobs queued)")
                return True
            if not wait:
                say(f"{which} is not queued: {queued} of your jobs are in the queue and {needed} more would pass "
                    f"max_submit_jobs = {limit}; {later}")
                return False
            if not announced:
                say(f"{which} waits here for room: {queued} of your jobs are in the queue and {needed} more would "
                    f"pass max_submit_jobs = {limit}; looking again every {ROOM_POLL_S:g} s (Ctrl-C stops "
                    f"waiting: {later})")
                announced = True
            try:
                time.sleep(ROOM_POLL_S)
            except KeyboardInterrupt:
                say(f"{which} is not queued: stopped waiting (Ctrl-C); {later}")
                return False

    @staticmethod
    def _cancelled_since(layout: CampaignLayout, started: int) -> bool:
        """Whether ``campaign cancel`` cancelled an array of the campaign after the cancel numbered ``started`` in
        ``scheduler.json``'s sequence (:func:`~campaign.scheduling.submissions.cancel_sequence`): a sequence, not
        the clock, so a cancel just before a submit in the same second is not taken for one made meanwhile."""
        return cancel_sequence(layout) > started

    def cancel(self, layout: CampaignLayout) -> list[Submission]:
        """Cancel every recorded array of this scheduler still in the queue, and record it; return those arrays."""
        mine = [s for s in read_submissions(layout) if s.backend == self.name]
        live = self.live_jobs([s.job_id for s in mine]) if mine else set()
        job_ids = [s.job_id for s in mine if s.job_id in live]
        if not job_ids:
            return []
        shell.run(self.cancel_command(job_ids), timeout=120, check=True)
        return mark_cancelled(layout, set(job_ids), utc_now())

    # --- the hooks --------------------------------------------------------------------------------------

    def limits(self, options: SubmitOptions) -> ArrayLimits:
        """The limits one submission must respect: here only the options' (``chunk_size``, ``max_submit_jobs``)."""
        return ArrayLimits(chunk_size=options.chunk_size, max_submit_jobs=options.max_submit_jobs)

    def arrays(self, layout: CampaignLayout, tasks: dict[int, str], options: SubmitOptions,
               limits: ArrayLimits) -> list[JobArray]:
        """How the tasks of one submission are split into job arrays: the fewest that ``limits`` allow."""
        return [JobArray(chunk.tasks, options, chunk.offset) for chunk in split_into_chunks(tasks, limits)]

    def check(self, layout: CampaignLayout, plan: SubmitPlan) -> None:
        """Raise :class:`~campaign.errors.RunError` if the site would refuse these arrays (default: no limit)."""

    def array_words(self, array: JobArray) -> str:
        """How the scheduler is told an array's task indices (for the boundaries of a dry run)."""
        return f"task indices {index_ranges(array.indices)}"

    @abstractmethod
    def directives(self, layout: CampaignLayout, array: JobArray) -> list[str]:
        """The scheduler's header lines of one array's script (each one word, already quoted)."""

    @abstractmethod
    def submit_command(self, script: Path, after: Sequence[Submission]) -> list[str]:
        """The command that queues ``script`` to start once every array in ``after`` has ended."""

    @abstractmethod
    def parse_job_id(self, stdout: str) -> str:
        """The job id in the output of :meth:`submit_command`."""

    def find_job_words(self, layout: CampaignLayout) -> str:
        """How to find and cancel a job of this campaign the scheduler queued without telling its id."""
        return "look in your queue for it and cancel it before you submit again"

    @abstractmethod
    def views(self, layout: CampaignLayout) -> dict[str, SchedulerView]:
        """The scheduler's view of the campaign's runs, by run id (empty if it knows of none)."""

    @abstractmethod
    def live_jobs(self, job_ids: Iterable[str]) -> set[str]:
        """Those of ``job_ids`` that still have a task queued or running."""

    @abstractmethod
    def queued_jobs(self) -> int:
        """How many jobs the user has queued or running now, each array task counting as one."""

    @abstractmethod
    def cancel_command(self, job_ids: Sequence[str]) -> list[str]:
        """The command that cancels every task of the arrays ``job_ids``."""
