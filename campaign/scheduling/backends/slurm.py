"""The SLURM scheduler: the hooks of :class:`campaign.scheduling.backends.base.Scheduler`, and SLURM's view of its tasks.

The generic flow (limits, arrays, script, queue, job id, record) is the base class's. Here: the job
script is ``templates/jobs/slurm.sh.j2`` with ``#SBATCH`` directives (:func:`sbatch_directives`; one
array task per run, ``--array`` indices = manifest rows less the array's offset), queued with
``sbatch --parsable`` (:func:`parse_sbatch_job_id`), after other arrays with
``--dependency=afterany:...`` (the throttle across the campaign). The limits come from
``scontrol show config`` (``MaxArraySize``, ``SchedulerParameters=max_array_tasks``) and the user's
association (``scontrol -o show assoc_mgr``: ``MaxSubmitJobs``, visible only where SLURM keeps
accounting), else from the options. ``views`` reads, for the recorded array jobs, ``squeue -t all -r``
(queued, running and recently ended tasks), ``scontrol -o show job`` (exit codes) and, where SLURM
writes one, the ``jobcomp/filetxt`` file (one permanent line per ended task; it keeps tasks that ended
before their run wrote a state: TIMEOUT, CANCELLED, NODE_FAIL). ``campaign cancel`` is ``scancel``
of every recorded array still in ``squeue``.

Every parser here is a pure function of the programs' text, tested on real output; every program
runs through :func:`campaign.shell.run`.
"""
from __future__ import annotations

import os
import pwd
import re
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from datetime import datetime, timedelta
from pathlib import Path

from campaign import shell
from campaign.scheduling.backends.base import JobArray, Scheduler, SchedulerView, SubmitPlan
from campaign.scheduling.chunks import ArrayLimits, index_ranges
from campaign.scheduling.profile import SubmitOptions
from campaign.errors import CampaignError, RunError, SpecError
from campaign.layout import CampaignLayout
from campaign.planning.render import shell_quote
from campaign.scheduling.submissions import Submission, read_submissions

#: SLURM job states -> the view's words (states a task can be in; see ``man squeue``, JOB STATE CODES).
STATE_WORDS: dict[str, str] = {
    **dict.fromkeys(("PENDING", "CONFIGURING", "REQUEUED", "REQUEUE_HOLD", "REQUEUE_FED",
                     "RESV_DEL_HOLD", "STOPPED", "SUSPENDED"), "queued"),
    **dict.fromkeys(("RUNNING", "COMPLETING", "STAGE_OUT", "SIGNALING", "RESIZING"), "running"),
    "COMPLETED": "done",
    **dict.fromkeys(("FAILED", "NODE_FAIL", "OUT_OF_MEMORY", "BOOT_FAIL", "DEADLINE", "PREEMPTED",
                     "SPECIAL_EXIT", "REVOKED"), "failed"),
    "CANCELLED": "cancelled",
    "TIMEOUT": "timeout",
}
#: A jobcomp line older than its recorded submission by more than this belongs to an earlier job
#: that had the same id (job ids restart when a controller's state is wiped, and wrap around).
JOBCOMP_CLOCK_SLACK = timedelta(minutes=5)


@dataclass(frozen=True)
class TaskRecord:
    """What SLURM says of one array task."""

    array_job_id: str
    task_index: int
    slurm_state: str
    reason: str = ""
    exit_code: str = ""
    submit_time: str = ""
    source: str = ""

    @property
    def state(self) -> str:
        return state_word(self.slurm_state)

    def detail(self) -> str:
        words = [f"SLURM {self.array_job_id}_{self.task_index} {self.slurm_state}"]
        if self.reason and self.reason not in ("None", "(null)"):
            words.append(f"reason {self.reason}")
        if self.exit_code and self.exit_code != "0:0":
            words.append(f"exit {self.exit_code}")
        return ", ".join(words)


def state_word(slurm_state: str) -> str:
    """The view's word for a SLURM state (``CANCELLED by 0`` -> ``cancelled``; unknown -> ``unknown``)."""
    word = slurm_state.split()[0].rstrip("+").upper() if slurm_state.strip() else ""
    return STATE_WORDS.get(word, "unknown")


# --- pure functions for the job script ----------------------------------------------------------------

def array_spec(indices: Iterable[int], throttle: int | None = None) -> str:
    """The ``--array`` value for ``indices``: runs of consecutive ones as ranges, ``%throttle`` last.

    >>> array_spec([0, 1, 2, 5, 7, 8], throttle=2)
    '0-2,5,7-8%2'
    """
    ordered = sorted(set(indices))
    if ordered and ordered[0] < 0:
        raise SpecError(f"array task index {ordered[0]} is negative; indices are 0-based manifest rows")
    text = index_ranges(ordered)
    if throttle is not None:
        if throttle < 1:
            raise SpecError(f"--throttle = {throttle} must be a whole number >= 1 (runs at a time)")
        text += f"%{throttle}"
    return text


def expand_array_indices(text: str) -> list[int]:
    """The indices of a SLURM array expression as ``scontrol`` prints it: ``1-5%1``, ``0,3,7-9:2``."""
    body = text.split("%", 1)[0].strip()
    indices: list[int] = []
    for part in filter(None, body.split(",")):
        span, _, step = part.partition(":")
        first, _, last = span.partition("-")
        if not first.isdigit() or (last and not last.isdigit()) or (step and not step.isdigit()):
            raise RunError(f"cannot read SLURM array index expression {text!r}")
        indices.extend(range(int(first), int(last or first) + 1, int(step or 1)))
    return indices


def job_name(layout: CampaignLayout) -> str:
    """``campaign-<folder name>`` with only letters, digits and ``_.-`` (SLURM shows it in squeue)."""
    return "campaign-" + (re.sub(r"[^A-Za-z0-9_.-]+", "_", layout.root.name) or "campaign")


def sbatch_directives(*, name: str, array: str, ranks: int, workdir: Path, logs: Path,
                      time_limit: str | None = None, partition: str | None = None, account: str | None = None,
                      extra_args: Iterable[str] = ()) -> list[str]:
    """The ``#SBATCH`` options, each one word (quoted for sbatch's own shell-like parser).

    ``--ntasks=ranks`` on one node: the run's ``mpirun -np ranks`` finds its slots in the allocation.
    Output goes to ``logs/<array job id>_<task index>.out`` and ``.err``.
    """
    words = [f"--job-name={name}", f"--array={array}", "--nodes=1", f"--ntasks={ranks}", "--cpus-per-task=1"]
    if time_limit:
        words.append(f"--time={time_limit}")
    if partition:
        words.append(f"--partition={partition}")
    if account:
        words.append(f"--account={account}")
    words += [f"--chdir={workdir}", f"--output={logs / '%A_%a.out'}", f"--error={logs / '%A_%a.err'}"]
    words += list(extra_args)
    return [shell_quote(w) for w in words]


_SUBMITTED = re.compile(r"\bSubmitted batch job (\d+)\b")
_PARSABLE = re.compile(r"^(\d+)(;\S+)?$")


def parse_sbatch_job_id(stdout: str) -> str:
    """The job id in what sbatch printed: ``sbatch --parsable``'s ``12`` or ``12;cluster`` on a line of its own, or
    ``Submitted batch job 12`` (a site's wrapper that drops --parsable), wherever it is among the lines a
    wrapper prints around it; a :class:`~campaign.errors.RunError` when no line holds one."""
    submitted = _SUBMITTED.search(stdout)
    if submitted:
        return submitted.group(1)
    bare = [m.group(1) for m in (_PARSABLE.match(line.strip()) for line in stdout.splitlines()) if m]
    if bare:
        return bare[-1]  # --parsable's answer is sbatch's last line; a banner comes before it
    shown = stdout.strip()[:300] or "nothing"
    raise RunError(f"sbatch exited with 0 but printed {shown!r}, which holds no job id (neither a line of digits, "
                   f"as sbatch --parsable prints, nor 'Submitted batch job N')")


# --- pure parsers of SLURM's view ------------------------------------------------------------------

SQUEUE_FORMAT = "%F|%K|%T|%r"


def parse_squeue(text: str) -> list[TaskRecord]:
    """Lines of ``squeue -t all -r -h -o '%F|%K|%T|%r'``: array job id, task index, state, reason."""
    records = []
    for line in text.splitlines():
        parts = line.strip().split("|")
        if len(parts) < 3 or not parts[0].isdigit() or not parts[1].isdigit():
            continue  # a job that is not an array (task index N/A), or a blank line
        records.append(TaskRecord(parts[0], int(parts[1]), parts[2].strip(),
                                  reason=parts[3].strip() if len(parts) > 3 else "", source="squeue"))
    return records


def _field(line: str, key: str) -> str:
    match = re.search(rf"(?:^|\s){re.escape(key)}=(\S*)", line)
    return match.group(1) if match else ""


def parse_scontrol_jobs(text: str) -> list[TaskRecord]:
    """Lines of ``scontrol -o show job ID``: one per task, or one per still-pending range (``1-5%1``)."""
    records = []
    for line in text.splitlines():
        array_job, task = _field(line, "ArrayJobId"), _field(line, "ArrayTaskId")
        if not array_job.isdigit() or not task:
            continue
        for index in expand_array_indices(task):
            records.append(TaskRecord(array_job, index, _field(line, "JobState"), reason=_field(line, "Reason"),
                                      exit_code=_field(line, "ExitCode"), submit_time=_field(line, "SubmitTime"),
                                      source="scontrol"))
    return records


def parse_jobcomp(text: str) -> list[TaskRecord]:
    """Lines of a ``jobcomp/filetxt`` file (one per ended job). Its ExitCode is 0:0 for CANCELLED and
    TIMEOUT, so only the state is trusted there."""
    records = []
    for line in text.splitlines():
        array_job, task = _field(line, "ArrayJobId"), _field(line, "ArrayTaskId")
        if not array_job.isdigit() or not task.isdigit():
            continue
        records.append(TaskRecord(array_job, int(task), _field(line, "JobState"), exit_code=_field(line, "ExitCode"),
                                  submit_time=_field(line, "SubmitTime"), source="jobcomp"))
    return records


def parse_config(text: str) -> dict[str, str]:
    """``scontrol show config`` as ``{key: value}``."""
    config = {}
    for line in text.splitlines():
        key, sep, value = line.partition("=")
        if sep and key.strip() and " " not in key.strip():
            config[key.strip()] = value.strip()
    return config


def config_number(config: dict[str, str], key: str) -> int | None:
    """A whole-number setting of ``scontrol show config`` (``MaxArraySize = 1001``), None if absent."""
    value = config.get(key, "").split()[0] if config.get(key, "").strip() else ""
    return int(value) if value.isdigit() else None


def max_array_tasks(config: dict[str, str]) -> int | None:
    """``max_array_tasks`` of ``SchedulerParameters`` (``bf_continue,max_array_tasks=1000``), None if unset."""
    match = re.search(r"(?:^|,)max_array_tasks=(\d+)", config.get("SchedulerParameters", ""))
    return int(match.group(1)) if match else None


def parse_assoc_limits(text: str, user: str, account: str | None = None) -> int | None:
    """The user's ``MaxSubmitJobs`` from ``scontrol -o show assoc_mgr users=USER flags=assoc``, None if none.

    Each association of the user is one line (``ClusterName=c Account=a UserName=u(1000) Partition= ...
    MaxSubmitJobs=100(12) ...``; ``MaxSubmitJobs=`` without a number means no limit). With ``account``,
    only that account's associations count, else the default one (``DefAssoc=Yes``) if it is shown;
    of several, the lowest limit holds.
    """
    lines = [line for line in text.splitlines() if re.search(rf"(?:^|\s)UserName={re.escape(user)}\(", line)]
    if account:
        lines = [line for line in lines if _field(line, "Account") == account]
    else:
        lines = [line for line in lines if _field(line, "DefAssoc") == "Yes"] or lines
    limits = []
    for line in lines:
        match = re.search(r"(?:^|\s)MaxSubmitJobs=(\d+)", line)
        if match:
            limits.append(int(match.group(1)))
    return min(limits) if limits else None


def user_name() -> str:
    """The name SLURM knows the submitting user by."""
    return pwd.getpwuid(os.getuid()).pw_name


def _slurm_time(text: str) -> datetime | None:
    """A time stamp as an aware datetime: SLURM's are local time (``2024-05-01T12:00:00``), ours UTC ISO."""
    try:
        return datetime.fromisoformat(text).astimezone()
    except ValueError:
        return None


def merge_records(live: list[TaskRecord], exits: list[TaskRecord], permanent: list[TaskRecord],
                  submitted_at: dict[str, str]) -> dict[tuple[str, int], TaskRecord]:
    """One record per (array job, task): squeue's, with scontrol's exit code; jobcomp's for tasks the
    controller has forgotten, unless it is older than the submission (an earlier job with the same id)."""
    by_task: dict[tuple[str, int], TaskRecord] = {}
    codes = {(r.array_job_id, r.task_index): r for r in exits}
    for record in live:
        key = (record.array_job_id, record.task_index)
        code = codes.get(key)
        if code is not None and code.slurm_state == record.slurm_state:
            record = TaskRecord(**{**asdict(record), "exit_code": code.exit_code, "submit_time": code.submit_time})
        by_task[key] = record
    for record in [*exits, *permanent]:
        key = (record.array_job_id, record.task_index)
        if key in by_task:
            continue
        if record.source == "jobcomp":
            submitted, ended_job_submitted = _slurm_time(submitted_at.get(record.array_job_id, "")), \
                _slurm_time(record.submit_time)
            if submitted and ended_job_submitted and ended_job_submitted < submitted - JOBCOMP_CLOCK_SLACK:
                continue
        by_task[key] = record
    return by_task


class SlurmBackend(Scheduler):
    """Runs as SLURM array tasks; see the module docstring."""

    name = "slurm"
    template = "slurm.sh.j2"
    programs = ("sbatch", "squeue", "scontrol", "scancel")
    #: a waiting study asks squeue at most this often (the runs' own state files are read every few seconds)
    poll_interval_s = 15.0

    # --- the hooks of the submit flow ----------------------------------------------------------------
    def directives(self, layout: CampaignLayout, array: JobArray) -> list[str]:
        options = array.options
        return sbatch_directives(name=job_name(layout), array=array_spec(array.indices, options.throttle),
                                 ranks=options.ranks, workdir=layout.root, logs=layout.job_logs_dir,
                                 time_limit=options.time_limit, partition=options.partition,
                                 account=options.account, extra_args=options.extra_args)

    def array_words(self, array: JobArray) -> str:
        return f"--array={array_spec(array.indices, array.options.throttle)}"

    def submit_command(self, script: Path, after: Sequence[Submission]) -> list[str]:
        dependency = [f"--dependency=afterany:{':'.join(s.job_id for s in after)}"] if after else []
        return ["sbatch", "--parsable", *dependency, str(script)]

    def parse_job_id(self, stdout: str) -> str:
        return parse_sbatch_job_id(stdout)

    def find_job_words(self, layout: CampaignLayout) -> str:
        name = job_name(layout)
        return (f"find it with `squeue --user=$USER --name={name}` and cancel it with `scancel --user=$USER "
                f"--name={name}` before you submit again")

    def limits(self, options: SubmitOptions) -> ArrayLimits:
        """MaxArraySize and max_array_tasks from ``scontrol show config``; the user's MaxSubmitJobs from the
        association where SLURM shows it, and the options' ``max_submit_jobs`` (the lower holds) and
        ``chunk_size``. A dry run where the controller does not answer notes it and uses the options only."""
        try:
            config = self.config()
        except CampaignError as exc:
            if not options.dry_run:
                raise
            return ArrayLimits(chunk_size=options.chunk_size, max_submit_jobs=options.max_submit_jobs,
                               notes=(f"the cluster's limits were not read ({exc}); split by the options only",))
        size, per_array = config_number(config, "MaxArraySize"), max_array_tasks(config)
        notes = []
        if size is not None:
            notes.append(f"MaxArraySize = {size}: task indices 0-{size - 1}" if size else "MaxArraySize = 0")
        if per_array is not None:
            notes.append(f"max_array_tasks = {per_array} tasks per array")
        visible, where = self.submit_limit(config, options.account)
        submit_jobs = min(v for v in (visible, options.max_submit_jobs) if v is not None) \
            if visible is not None or options.max_submit_jobs is not None else None
        if visible is not None:
            notes.append(f"MaxSubmitJobs = {visible} ({where})")
        elif options.max_submit_jobs is None:
            notes.append(f"MaxSubmitJobs not visible: {where}; set --max-submit-jobs N if the site caps your "
                         f"queued jobs")
        if options.max_submit_jobs is not None:
            notes.append(f"max_submit_jobs = {options.max_submit_jobs} (the options)")
        if options.chunk_size is not None:
            notes.append(f"chunk_size = {options.chunk_size} (the options)")
        return ArrayLimits(max_array_size=size, max_array_tasks=per_array, max_submit_jobs=submit_jobs,
                           chunk_size=options.chunk_size, notes=tuple(notes))

    def submit_limit(self, config: dict[str, str], account: str | None) -> tuple[int | None, str]:
        """The association's MaxSubmitJobs for this user (or None) and where it was looked for."""
        if config.get("AccountingStorageType", "(null)") in ("(null)", "accounting_storage/none", ""):
            return None, (f"this cluster keeps no accounting (AccountingStorageType = "
                          f"{config.get('AccountingStorageType', '(null)')})")
        if config.get("AccountingStorageEnforce", "none").lower() in ("none", "(null)", "0", ""):
            return None, "association limits are not enforced here (AccountingStorageEnforce = none)"
        done = shell.run(["scontrol", "-o", "show", "assoc_mgr", f"users={user_name()}", "flags=assoc"], timeout=60)
        if done.returncode != 0:
            return None, f"scontrol show assoc_mgr exited with {done.returncode} ({(done.stderr or '').strip()})"
        limit = parse_assoc_limits(done.stdout, user_name(), account)
        return limit, "scontrol show assoc_mgr" if limit is not None else "none in scontrol show assoc_mgr"

    def check(self, layout: CampaignLayout, plan: SubmitPlan) -> None:
        """Refuse an array sbatch would refuse: an index at or above ``MaxArraySize``, or more tasks than
        ``max_array_tasks`` (arrays split by :meth:`arrays` never are; a scheduler that overrides it may be)."""
        limits = plan.limits
        for prepared in plan.arrays:
            array = prepared.array
            if limits.max_array_size is not None and max(array.indices) >= limits.max_array_size:
                raise RunError(f"job array {prepared.position + 1} has task index {max(array.indices)}, above this "
                               f"cluster's MaxArraySize = {limits.max_array_size} (indices "
                               f"0-{limits.max_array_size - 1}); split its runs with an offset (campaign.scheduling.chunks)")
            if limits.max_array_tasks is not None and len(array.tasks) > limits.max_array_tasks:
                raise RunError(f"job array {prepared.position + 1} has {len(array.tasks)} tasks, above this "
                               f"cluster's max_array_tasks = {limits.max_array_tasks}")

    def config(self) -> dict[str, str]:
        """The controller's configuration (``scontrol show config``)."""
        return parse_config(shell.run(["scontrol", "show", "config"], timeout=60, check=True).stdout)

    def live_jobs(self, job_ids: Iterable[str]) -> set[str]:
        """Those of ``job_ids`` that squeue still lists as queued, running or ending."""
        ids = sorted(set(job_ids), key=int)
        if not ids:
            return set()
        done = shell.run(["squeue", "-h", "-r", "-o", "%F|%T", "-j", ",".join(ids)], timeout=60)
        if done.returncode != 0:
            if "Invalid job id" in (done.stderr or ""):
                return set()  # none of them is known any more
            raise RunError(f"squeue exited with {done.returncode}: {(done.stderr or '').strip()}; "
                           f"is the SLURM controller reachable (scontrol ping)?")
        return {line.split("|")[0].strip() for line in done.stdout.splitlines() if line.strip()} & set(ids)

    def queued_jobs(self) -> int:
        """The user's jobs in the queue (pending, running, ending), one per array task (``squeue -r``)."""
        done = shell.run(["squeue", "-h", "-r", "-u", user_name(), "-o", "%i"], timeout=60, check=True)
        return len([line for line in done.stdout.splitlines() if line.strip()])

    def cancel_command(self, job_ids: Sequence[str]) -> list[str]:
        return ["scancel", *job_ids]

    # --- views ----------------------------------------------------------------------------------
    def task_records(self, layout: CampaignLayout) -> dict[tuple[str, int], TaskRecord]:
        """SLURM's record of every task of this campaign's recorded array jobs."""
        submissions = [s for s in read_submissions(layout) if s.backend == self.name]
        if not submissions:
            return {}
        job_ids = sorted({s.job_id for s in submissions}, key=int)
        done = shell.run(["squeue", "-t", "all", "-r", "-h", "-o", SQUEUE_FORMAT, "-j", ",".join(job_ids)],
                         timeout=60)
        if done.returncode != 0 and "Invalid job id" not in (done.stderr or ""):
            raise RunError(f"squeue exited with {done.returncode}: {(done.stderr or '').strip()}; "
                           f"is the SLURM controller reachable (scontrol ping)?")
        live = parse_squeue(done.stdout if done.returncode == 0 else "")
        exits: list[TaskRecord] = []
        for job_id in sorted({r.array_job_id for r in live}, key=int):
            shown = shell.run(["scontrol", "-o", "show", "job", job_id], timeout=60)
            if shown.returncode == 0:
                exits += [r for r in parse_scontrol_jobs(shown.stdout) if r.array_job_id == job_id]
        permanent = [r for r in self._jobcomp_records() if r.array_job_id in job_ids]
        return merge_records(live, exits, permanent, {s.job_id: s.submitted_at for s in submissions})

    def _jobcomp_records(self) -> list[TaskRecord]:
        config = self.config()
        if config.get("JobCompType") != "jobcomp/filetxt":
            return []
        try:
            return parse_jobcomp(Path(config.get("JobCompLoc", "")).read_text(encoding="utf-8", errors="replace"))
        except OSError:
            return []  # on another host, or not readable from here: squeue is all there is

    def views(self, layout: CampaignLayout) -> dict[str, SchedulerView]:
        """SLURM's view of each run in its latest recorded submission (a run SLURM has forgotten is left out)."""
        records = self.task_records(layout)
        latest: dict[str, tuple[Submission, int]] = {}
        for submission in read_submissions(layout):
            if submission.backend == self.name:
                for row, run_id in submission.tasks.items():
                    latest[run_id] = (submission, submission.task_index(row))
        views = {}
        for run_id, (submission, index) in latest.items():
            record = records.get((submission.job_id, index))
            job_id = f"{submission.job_id}_{index}"
            if record is not None:
                views[run_id] = SchedulerView(run_id=run_id, state=record.state, job_id=job_id, detail=record.detail())
            elif submission.cancelled_at:  # cancelled while pending: SLURM keeps no line of such a task
                views[run_id] = SchedulerView(run_id=run_id, state="cancelled", job_id=job_id,
                                              detail=f"SLURM {job_id} cancelled by campaign cancel at "
                                                     f"{submission.cancelled_at}")
        return views


__all__ = ["STATE_WORDS", "SlurmBackend", "TaskRecord", "array_spec", "config_number", "expand_array_indices",
           "max_array_tasks", "merge_records", "parse_assoc_limits", "parse_config", "parse_jobcomp",
           "parse_sbatch_job_id", "parse_scontrol_jobs", "parse_squeue", "sbatch_directives", "state_word",
           "user_name"]
