"""Job scripts: what each array task runs, and the rendering of ``templates/jobs/``.

``templates/jobs/base.sh.j2`` holds what every task does, with blocks; each scheduler's script
(``slurm.sh.j2``) ``extends`` it and fills the blocks ``directives`` and ``task_index``. Everything a
template reads is a :class:`JobScript` (StrictUndefined: a missing value is an error), and words reach
the script only through the filters ``shell_quote`` / ``shell_join`` of :mod:`campaign.planning.render`.

Each task runs ``campaign run DIR --ranks R --retry-failed --task-index I --expect-run-id RUN_ID`` with
the ``campaign`` of the environment that submitted (:func:`campaign_command`), so a task finds the same
installation and records its state with the same code as a local run. Task indices are manifest rows
(:func:`task_indices`); an array of rows above the site's highest task index numbers its tasks from 0
and adds its ``offset`` (:mod:`campaign.scheduling.chunks`).
"""
from __future__ import annotations

import os
import sys
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import jinja2

from campaign import __version__
from campaign.errors import LayoutError, SpecError
from campaign.layout import CampaignLayout
from campaign.planning.render import environment
from campaign.templates import templates_root

__all__ = ["JobScript", "campaign_command", "render_job_script", "task_command", "task_indices"]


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
    #: the scheduler's task index + offset = the manifest row (0 unless the array's rows pass the site's
    #: highest index; see :mod:`campaign.scheduling.chunks`)
    offset: int = 0


def render_job_script(template: str, script: JobScript) -> str:
    """Render ``templates/jobs/<template>`` (e.g. ``slurm.sh.j2``) for ``script``."""
    try:
        return environment().get_template(template).render(**asdict(script))
    except jinja2.TemplateNotFound as exc:
        raise SpecError(f"job script template {template!r} is not in {templates_root() / 'jobs'}; "
                        f"reinstall campaign (pip install -e .)") from exc


def campaign_command() -> list[str]:
    """The absolute command of this environment's ``campaign``: the console script next to the
    interpreter if there is one, else ``python -m cli.campaign`` (symlinks kept: a venv is a symlink)."""
    python = os.path.abspath(sys.executable)
    script = Path(python).parent / "campaign"
    if script.is_file() and os.access(script, os.X_OK):
        return [str(script)]
    return [python, "-m", "cli.campaign"]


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
