"""The SLURM scheduler: the hooks of :class:`campaign.backends.base.Scheduler`, and SLURM's view of its tasks.

The generic flow (script, queue, job id, record) is the base class's. Here: the job script is
``templates/jobs/slurm.sh.j2`` with ``#SBATCH`` directives (:func:`sbatch_directives`; one array task
per run, ``--array`` indices = manifest row indices), queued with ``sbatch --parsable``
(:func:`parse_sbatch_job_id`), refused beforehand when a row is above the cluster's ``MaxArraySize``.
``views`` reads, for the recorded array jobs, ``squeue -t all -r`` (queued, running and recently ended
tasks), ``scontrol -o show job`` (exit codes) and, where SLURM writes one, the ``jobcomp/filetxt``
file (one permanent line per ended task; it keeps tasks that ended before their run wrote a state:
TIMEOUT, CANCELLED, NODE_FAIL).

Every parser here is a pure function of the programs' text, tested on real output; every program
runs through :func:`campaign.shell.run`.
"""
from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from datetime import datetime, timedelta
from pathlib import Path

from campaign import shell
from campaign.backends.base import JobArray, Scheduler, SchedulerView
from campaign.errors import RunError, SpecError
from campaign.layout import CampaignLayout
from campaign.render import shell_quote
from campaign.submissions import Submission, read_submissions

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
    if not ordered:
        raise SpecError("a job array needs at least one task index")
    if ordered[0] < 0:
        raise SpecError(f"array task index {ordered[0]} is negative; indices are 0-based manifest rows")
    parts: list[str] = []
    start = prev = ordered[0]
    for index in [*ordered[1:], None]:
        if index is not None and index == prev + 1:
            prev = index
            continue
        parts.append(str(start) if start == prev else f"{start}-{prev}")
        if index is not None:
            start = prev = index
    text = ",".join(parts)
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


def parse_sbatch_job_id(stdout: str) -> str:
    """The job id from ``sbatch --parsable`` (``12`` or ``12;cluster``)."""
    first = stdout.strip().splitlines()[0] if stdout.strip() else ""
    job_id = first.split(";", 1)[0].strip()
    if not job_id.isdigit():
        raise RunError(f"sbatch --parsable printed {stdout.strip()!r}, not a job id; see the sbatch messages above")
    return job_id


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
    programs = ("sbatch", "squeue", "scontrol")

    # --- the hooks of the submit flow ----------------------------------------------------------------
    def directives(self, layout: CampaignLayout, array: JobArray) -> list[str]:
        options = array.options
        return sbatch_directives(name=job_name(layout), array=array_spec(array.tasks, options.throttle),
                                 ranks=options.ranks, workdir=layout.root, logs=layout.job_logs_dir,
                                 time_limit=options.time_limit, partition=options.partition,
                                 account=options.account, extra_args=options.extra_args)

    def submit_command(self, script: Path, earlier: Sequence[Submission]) -> list[str]:
        return ["sbatch", "--parsable", str(script)]

    def parse_job_id(self, stdout: str) -> str:
        return parse_sbatch_job_id(stdout)

    def check(self, layout: CampaignLayout, arrays: Sequence[JobArray]) -> None:
        """Refuse a task index at or above the cluster's ``MaxArraySize`` (sbatch would refuse the array)."""
        limit = self.config().get("MaxArraySize", "")
        max_index = max(max(array.tasks) for array in arrays)
        if limit.isdigit() and max_index >= int(limit):
            raise RunError(f"manifest row {max_index} is above this cluster's array task limit "
                           f"(MaxArraySize = {limit}, so indices 0-{int(limit) - 1}); split the campaign into "
                           f"specs of at most {limit} runs, or ask the administrators to raise MaxArraySize")

    def config(self) -> dict[str, str]:
        """The controller's configuration (``scontrol show config``)."""
        return parse_config(shell.run(["scontrol", "show", "config"], timeout=60, check=True).stdout)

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
        latest: dict[str, tuple[str, int]] = {}
        for submission in read_submissions(layout):
            if submission.backend == self.name:
                for index, run_id in submission.tasks.items():
                    latest[run_id] = (submission.job_id, index)
        views = {}
        for run_id, key in latest.items():
            record = records.get(key)
            if record is not None:
                views[run_id] = SchedulerView(run_id=run_id, state=record.state, job_id=f"{key[0]}_{key[1]}",
                                              detail=record.detail())
        return views


__all__ = ["STATE_WORDS", "SlurmBackend", "TaskRecord", "array_spec", "expand_array_indices", "merge_records",
           "parse_config", "parse_jobcomp", "parse_sbatch_job_id", "parse_scontrol_jobs", "parse_squeue",
           "sbatch_directives", "state_word"]
