"""``campaign submit``: pick the unfinished runs, render one job-array script, queue it, record it.

The pieces, each small and tested on its own:

* :func:`campaign_states`: each run's state as ``campaign status`` shows it (own record merged with
  the scheduler's view); :func:`select_runs` picks the runs a submission takes from those states.
* :func:`render_job_script`: the Jinja job scripts of ``templates/jobs/`` (a base script with blocks,
  one variant per scheduler that ``extends`` it), StrictUndefined, words only through tested filters.
* :func:`read_submissions` / :func:`record_submission`: ``DIR/scheduler.json``, written atomically.
* :func:`submit_campaign`: the whole command, called by the CLI.

Each array task runs ``campaign run DIR --task-index I --ranks R`` with the ``campaign`` of the
environment that submitted (:func:`campaign_command`), so a task finds the same installation and
records its state with the same code as a local run.
"""
from __future__ import annotations

import json
import os
import shlex
import sys
from collections import Counter
from collections.abc import Iterable, Mapping
from contextlib import nullcontext
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Protocol

import jinja2
from filelock import FileLock, Timeout

from campaign import __version__, atomic
from campaign.backends.base import Backend, SubmitOptions
from campaign.errors import LayoutError, RunError, SpecError
from campaign.layout import CampaignLayout
from campaign.state import utc_now
from campaign.templates import templates_root

SCHEMA = 1
#: Runs ``--only-failed`` takes: they ended without success, by their own account or the scheduler's.
RETRYABLE = ("failed", "cancelled", "timeout")


# --- job scripts -------------------------------------------------------------------------------------

def shell_quote(value: Any) -> str:
    """One shell word (``shlex.quote``); refuses newlines and non-strings other than ints."""
    if isinstance(value, bool) or not isinstance(value, (str, int)):
        raise SpecError(f"job script word expected (a string), got {value!r}")
    text = str(value)
    if "\n" in text or "\r" in text or "\0" in text:
        raise SpecError(f"job script word {text!r} holds a line break; rename the folder or option without it")
    return shlex.quote(text)


def shell_join(words: Iterable[Any]) -> str:
    """Words joined into one shell command line, each through :func:`shell_quote`."""
    return " ".join(shell_quote(w) for w in words)


@dataclass(frozen=True)
class JobScript:
    """Everything a job script template reads (StrictUndefined: a missing one is an error)."""

    campaign_dir: str
    number: int
    tasks: dict[int, str]
    run_command: list[str]
    modules: list[str] = field(default_factory=list)
    directives: list[str] = field(default_factory=list)
    version: str = __version__


@lru_cache(maxsize=None)
def _environment(folder: str) -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(folder), undefined=jinja2.StrictUndefined,
                             autoescape=False, keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True)
    env.filters.update(shell_quote=shell_quote, shell_join=shell_join)
    return env


def render_job_script(template: str, script: JobScript) -> str:
    """Render ``templates/jobs/<template>`` (e.g. ``slurm.sh.j2``) for ``script``."""
    env = _environment(str(templates_root() / "jobs"))
    try:
        return env.get_template(template).render(**asdict(script))
    except jinja2.TemplateNotFound as exc:
        raise SpecError(f"job script template {template!r} is not in {templates_root() / 'jobs'}; "
                        f"reinstall campaign (pip install -e .)") from exc


def campaign_command() -> list[str]:
    """The absolute command of this environment's ``campaign``: the console script next to the
    interpreter if there is one, else ``python -m campaign.cli`` (symlinks kept: a venv is a symlink)."""
    python = os.path.abspath(sys.executable)
    script = Path(python).parent / "campaign"
    if script.is_file() and os.access(script, os.X_OK):
        return [str(script)]
    return [python, "-m", "campaign.cli"]


def task_command(command: list[str], campaign_dir: Path, ranks: int) -> list[str]:
    """The words every task runs, before ``--task-index I``."""
    return [*command, "run", str(campaign_dir), "--ranks", str(ranks), "--retry-failed"]


def task_indices(layout: CampaignLayout, run_ids: Iterable[str]) -> dict[int, str]:
    """Manifest row index (0-based) of each run id, in index order."""
    rows = {run_id: i for i, run_id in enumerate(layout.run_ids())}
    missing = [r for r in run_ids if r not in rows]
    if missing:
        raise LayoutError(f"run(s) {', '.join(missing[:5])} are not in {layout.manifest}; "
                          f"plan the campaign again (campaign plan) or pick runs it holds")
    return dict(sorted((rows[r], r) for r in run_ids))


# --- scheduler.json ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Submission:
    """One recorded submission: which backend job holds which runs (task index -> run id)."""

    backend: str
    job_id: str
    number: int
    script: str
    submitted_at: str
    tasks: dict[int, str]
    options: dict[str, Any]

    def to_json(self) -> dict[str, Any]:
        obj = asdict(self)
        obj["tasks"] = {str(k): v for k, v in sorted(self.tasks.items())}
        return obj

    @classmethod
    def from_json(cls, obj: Mapping[str, Any]) -> "Submission":
        return cls(backend=str(obj["backend"]), job_id=str(obj["job_id"]), number=int(obj["number"]),
                   script=str(obj.get("script", "")), submitted_at=str(obj.get("submitted_at", "")),
                   tasks={int(k): str(v) for k, v in obj["tasks"].items()}, options=dict(obj.get("options", {})))


def read_submissions(layout: CampaignLayout) -> list[Submission]:
    """The recorded submissions, oldest first (none if ``scheduler.json`` does not exist)."""
    try:
        doc = json.loads(layout.scheduler.read_text(encoding="utf-8"))
        return [Submission.from_json(s) for s in doc["submissions"]]
    except FileNotFoundError:
        return []
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise LayoutError(f"{layout.scheduler} is not a record of submissions ({exc}); it is written atomically, "
                          f"so something else changed it: restore it or delete it (the scheduler's view of "
                          f"those jobs is then lost)") from exc


def record_submission(layout: CampaignLayout, submission: Submission) -> None:
    """Append ``submission`` to ``scheduler.json`` (rewritten atomically)."""
    submissions = [*read_submissions(layout), submission]
    atomic.write_json(layout.scheduler, {"schema": SCHEMA, "submissions": [s.to_json() for s in submissions]})


def next_submission_number(layout: CampaignLayout) -> int:
    return max((s.number for s in read_submissions(layout)), default=0) + 1


# --- which runs to submit ----------------------------------------------------------------------------

def select_runs(run_ids: Iterable[str], states: Mapping[str, str], only_failed: bool,
                causes: Mapping[str, str | None] | None = None) -> list[str]:
    """The runs a submission takes: ``planned`` ones and the ``failed`` ones whose own ``causes`` say they
    were not at fault (``interrupted``, ``missing_deck``: the rule of a local ``campaign run``,
    :data:`campaign.state.RETAKEN_CAUSES`), or with ``only_failed`` the failed, cancelled and timed-out
    ones. Never a done, running or queued run."""
    from campaign.state import RETAKEN_CAUSES
    if only_failed:
        return [r for r in run_ids if states.get(r, "planned") in RETRYABLE]
    causes = causes or {}
    return [r for r in run_ids if states.get(r, "planned") == "planned"
            or states.get(r) == "failed" and causes.get(r) in RETAKEN_CAUSES]


def campaign_rows(layout: CampaignLayout, backend: Backend | None) -> dict[str, Any]:
    """Every planned run as ``campaign status`` shows it (its own record merged with the scheduler's
    view by :func:`campaign.status.merge_views`): run id -> ``RunStatus``, in manifest order."""
    from campaign.state import read_state
    from campaign.status import merge_views
    own = {r: read_state(layout.run(r)) for r in layout.run_ids()}
    views = backend.views(layout) if backend is not None else {}
    return merge_views(own, views)


def campaign_states(layout: CampaignLayout, backend: Backend | None) -> dict[str, str]:
    """:func:`campaign_rows` reduced to each run's state word."""
    return {r: row.state for r, row in campaign_rows(layout, backend).items()}


def settle_ended_tasks(layout: CampaignLayout, rows: Mapping[str, Any], run_ids: Iterable[str]) -> list[str]:
    """Record ``failed`` (cause ``interrupted``) for runs whose state still says ``running`` although the
    scheduler says their task ended (TIMEOUT, CANCELLED, NODE_FAIL: killed before the runner wrote its
    end). Without this, a resubmitted task on another node would find the run "running on node-3" and
    leave it alone. Done under the runners' claim lock; returns the run ids it settled."""
    from dataclasses import replace

    from campaign.runner import claim_lock
    from campaign.state import FAILED, RUNNING, read_state, write_state
    settled = []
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


class ScriptBackend(Backend, Protocol):
    """A backend that queues job scripts, so it can show one without submitting it."""

    def render(self, layout: CampaignLayout, run_ids: list[str], options: SubmitOptions,
               number: int | None = None) -> str:
        """The job script :meth:`submit` would write for ``run_ids``."""


@dataclass
class SubmitResult:
    """What ``campaign submit`` did: the job id (empty for a dry run or nothing to do), the runs, the script."""

    job_id: str
    run_ids: list[str]
    script: str
    script_path: Path | None
    counts: dict[str, int]
    dry_run: bool
    backend: str = "slurm"

    def summary(self, layout: CampaignLayout, only_failed: bool) -> str:
        tally = ", ".join(f"{n} {s}" for s, n in sorted(self.counts.items()))
        if not self.run_ids:
            hint = ("" if only_failed or not any(self.counts.get(s) for s in RETRYABLE)
                    else f"; resubmit the failed, cancelled or timed-out ones with "
                         f"campaign submit {layout.root} --only-failed")
            return f"nothing to submit ({tally}){hint}"
        if self.dry_run:
            return f"dry run: {len(self.run_ids)} run(s) would be submitted ({tally}); nothing was queued"
        return (f"submitted {len(self.run_ids)} run(s) as {self.backend} array job {self.job_id} "
                f"(script {self.script_path}); watch them with: campaign status {layout.root}")


def submit_campaign(directory: Path, *, scheduler: str | None = None, profile_path: Path | None = None,
                    ranks: int | None = None, partition: str | None = None, time_limit: str | None = None,
                    throttle: int | None = None, account: str | None = None,
                    extra_args: list[str] | None = None, dry_run: bool = False,
                    only_failed: bool = False) -> SubmitResult:
    """Submit the campaign in ``directory``'s unfinished runs as one job array (see the module docstring).

    Command-line values override the cluster profile's (:func:`campaign.cluster.resolve_options`).
    """
    from campaign.backends import get_backend
    from campaign.cluster import find_profile, resolve_options, with_scheduler

    layout = CampaignLayout(Path(directory).absolute()).require()
    profile = find_profile(layout, profile_path)
    options = resolve_options(profile, ranks=ranks, partition=partition, time_limit=time_limit,
                              throttle=throttle, account=account, extra_args=extra_args, dry_run=dry_run)
    name = with_scheduler(profile, scheduler)
    if name == "local":
        raise SpecError("--scheduler local does not queue jobs; run the campaign with: campaign run DIR")
    backend: ScriptBackend = get_backend(name, profile=profile)  # type: ignore[assignment]
    if not dry_run and not backend.is_present():
        raise RunError(f"scheduler {name!r} is not available here (its commands are not on PATH); "
                       f"submit from a login node of the cluster, or try --dry-run to see the script")
    try:
        # a dry run writes nothing, not even the lock file
        with nullcontext() if dry_run else FileLock(str(layout.scheduler_lock)).acquire(timeout=60):
            rows = campaign_rows(layout, backend if backend.is_present() else None)
            states = {r: row.state for r, row in rows.items()}
            run_ids = select_runs(list(states), states, only_failed,
                                  {r: row.own.cause if row.own is not None else None for r, row in rows.items()})
            counts = dict(Counter(states.values()))
            if not run_ids:
                return SubmitResult("", [], "", None, counts, dry_run, name)
            if dry_run:
                script = backend.render(layout, run_ids, options)
                return SubmitResult("", run_ids, script, None, counts, True, name)
            settle_ended_tasks(layout, rows, run_ids)
            job_id = backend.submit(layout, run_ids, options)
            latest = read_submissions(layout)[-1]
            path = layout.root / latest.script
            return SubmitResult(job_id, run_ids, path.read_text(encoding="utf-8"), path, counts, False, name)
    except Timeout as exc:
        raise RunError(f"another campaign submit holds {layout.scheduler_lock} for over 60 s; wait for it, "
                       f"or delete the file if no submit is running") from exc
