"""The Python entry point for notebooks: one :class:`Campaign` object over a campaign folder.

    from studies.api import Campaign

    camp = Campaign.plan({"preset": "smoke", "grid": {"amplitude_mm": [0.3, 0.39], "frequency_hz": [28],
                                                      "section_mm2": [10]}}, "my-campaign")
    camp.submit(backend="local").wait()     # or backend="slurm"; camp.run() runs here in the foreground
    camp.postprocess()
    camp.runs                               # one DataFrame: manifest, state and results, a row per run
    camp.friction_law                       # results/friction_law.json as a dict
    next(camp.frames(camp.run_ids[0])).data # a run's first dump frame: a DataFrame of its grains

Everything here calls the functions the command lines call (``campaign plan``, ``campaign submit``,
``campaign run``, ``postprocess``), so a notebook's numbers are the CLI's; the folder stays an ordinary
campaign folder that ``campaign status`` and ``postprocess`` work on.
"""
from __future__ import annotations

import json
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from campaign.layout import CampaignLayout
from campaign.planning.plan import PlanSummary, plan_spec
from campaign.running.progress import Reporter
from campaign.scheduling.execution import Execution, execute, follow
from campaign.scheduling.status import collect_status
from postprocess.pipeline import CampaignResult, process_campaign
from postprocess.readers import Frame, iter_frames
from postprocess.report import build_results
from studies.waiting import Waited, run_and_wait

__all__ = ["Campaign"]

#: the columns of ``Campaign.runs`` that come from the runs' states (the others: the manifest's and runs.csv's)
STATE_COLUMNS = ("state", "reason", "wall_s")


@dataclass(frozen=True)
class Campaign:
    """A campaign folder (written by ``campaign plan``), with what a notebook does with it."""

    layout: CampaignLayout
    #: the plan that made it, when this object planned it
    planned: PlanSummary | None = None

    # --- opening and planning ------------------------------------------------------------------------
    @classmethod
    def open(cls, directory: str | Path) -> "Campaign":
        """The campaign in ``directory`` (a :class:`~campaign.errors.LayoutError` if it holds none)."""
        return cls(CampaignLayout(Path(directory)).require())

    @classmethod
    def plan(cls, spec: Mapping[str, Any], directory: str | Path, *, yes: bool = False) -> "Campaign":
        """Plan ``spec`` (a dict as a spec file reads: top-level keys and a ``grid``) into ``directory``, exactly
        as ``campaign plan`` plans a file; planning again changes nothing."""
        summary = plan_spec(spec, Path(directory), yes=yes, source="the spec given to Campaign.plan")
        return cls(CampaignLayout(Path(directory)), summary)

    @property
    def root(self) -> Path:
        return self.layout.root

    @property
    def run_ids(self) -> list[str]:
        return self.layout.run_ids()

    # --- running -------------------------------------------------------------------------------------
    def submit(self, backend: str = "local", *, run_ids: Sequence[str] | None = None, **options: Any) -> Execution:
        """Send the unfinished runs to ``backend`` (``local``: a detached job here; ``slurm``) and return the
        handle: ``.states()``, ``.wait()``, ``.cancel()`` (:mod:`campaign.scheduling.execution`)."""
        return execute(self.root, backend=backend, run_ids=run_ids, **options)

    def follow(self) -> Execution:
        """A handle on the runs sent earlier (by this notebook before a restart, or by ``campaign submit``)."""
        return follow(self.root)

    def run(self, *, jobs: int | None = None, ranks: int = 1, reporter: Reporter | None = None) -> Waited:
        """Run the unfinished runs here in the foreground, ``jobs`` at a time (``campaign run``), and return how
        each ended."""
        return run_and_wait(self.layout, jobs=jobs, ranks=ranks, reporter=reporter, say=lambda _line: None)

    def status(self) -> pd.DataFrame:
        """``campaign status`` as a DataFrame: a row per run (state, reason, progress, source, job id)."""
        statuses, _notes = collect_status(self.layout)
        return pd.DataFrame([s.to_json() for s in statuses])

    # --- analysing -----------------------------------------------------------------------------------
    def postprocess(self, *, report: bool = True, snapshots: bool = False, **options: Any) -> CampaignResult:
        """``postprocess DIR`` (options as its: ``bin_width_d``, ``every``, ``transient_tolerance``,
        ``fit_window``, ``force``), then, unless ``report`` is False, the friction law, figures and report."""
        result = process_campaign(self.root, progress=None, **options)
        if report and len(result.table) and not result.variant:
            build_results(self.root, snapshots=snapshots, force=bool(options.get("force")))
        return result

    @property
    def runs(self) -> pd.DataFrame:
        """One row per planned run: the manifest's columns (SI), the run's state, and its results (runs.csv's
        columns, NaN where it is not analysed yet)."""
        manifest = pd.DataFrame(self.layout.read_manifest())
        for column in manifest.columns.drop("run_id"):
            try:
                manifest[column] = pd.to_numeric(manifest[column])
            except (ValueError, TypeError):
                pass  # a word column (frame, precompaction)
        states = self.status().set_index("run_id")
        table = manifest.set_index("run_id")
        for column in STATE_COLUMNS:
            if column in states:
                table[column] = states[column]
        if self.layout.results_table.is_file():
            results = pd.read_csv(self.layout.results_table).set_index("run_id")
            table = table.join(results[[c for c in results.columns if c not in table.columns]], how="left")
        return table.reset_index()

    @property
    def points(self) -> pd.DataFrame:
        """``results/points.csv``: one row per driving point, its seed replicates combined."""
        return pd.read_csv(self.layout.points_table)

    @property
    def friction_law(self) -> dict[str, Any]:
        """``results/friction_law.json``: the law across runs (Eq. (9), mu_P(I), zeta, Eq. (10))."""
        return json.loads(self.layout.friction_law.read_text(encoding="utf-8"))

    def frames(self, run_id: str, columns: Sequence[str] | None = None, *, every: int = 1) -> Iterator[Frame]:
        """The run's dump frames in time order, one at a time (:func:`postprocess.readers.iter_frames`), with
        ``time_s`` counted from the start of the shaking."""
        paths = self.layout.run(run_id)
        derived = paths.read_run_json().get("derived", {})
        return iter_frames(paths.dump_files(), columns, timestep_s=derived.get("timestep_s"),
                           time_origin_step=int(derived.get("shake_start_step", 0)), every=every)

    def profiles(self, run_id: str) -> pd.DataFrame:
        """The run's h(x, t) (``t_s, x_m, h_m``) as postprocess wrote it."""
        return pd.read_csv(self.layout.results_for_run(run_id).profiles)
