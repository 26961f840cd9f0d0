"""A ladder whose rungs are not all run yet: what the done runs of each rung say, against the reference rung.

``campaign ladder`` analyses a ladder once every rung has its replicates. The production ladder of
docs/fidelity.md (the Fig. 2 point, 3,345 grains) costs about 6 core-hours on a quiet machine, more than one
session has; this module reads the runs that are done (a postprocessed campaign's ``results/runs.csv`` and the
run folders' ``run.json``), groups them by the knob a run changes from the base spec (its run id's suffix:
``..._r0_youngs_modulus_pa5e+07_<hash>``; no suffix is the base rung), and gives per rung the seeds done,
μ_eff's mean and sd, the floor's friction, the CPU seconds, and the error against the reference with its
standard error for independent replicates (significant beyond 2 of them, as the ladders count errors).
"""
from __future__ import annotations

import math
import re

import pandas as pd

from campaign.layout import CampaignLayout
from campaign.running.recovery import read_state
from postprocess.spreading import USABLE_FLAGS
from studies.rungs import replicate_difference_stderr

__all__ = ["RUNG_COLUMNS", "markdown_rungs", "rung_of", "rungs_table", "stored_runs"]

RUNG_COLUMNS = ["rung", "seeds", "mu_eff", "mu_eff_sd", "basal_friction", "cpu_s", "error", "error_sd",
                "relative_error", "significant"]

_SUFFIX = re.compile(r"_r\d+(?:_(?P<knob>[a-z_]+?)(?P<value>[-+.e\d]+))?_[0-9a-f]{8}$")


def rung_of(run_id: str) -> str:
    """``youngs_modulus_pa=5e+07`` for a run of that rung, ``base`` for a run of the base spec."""
    match = _SUFFIX.search(run_id)
    if match is None:
        raise ValueError(f"run id {run_id!r} does not end in _r<seed>[_<knob><value>]_<hash>")
    return "base" if match["knob"] is None else f"{match['knob']}={match['value']}"


def stored_runs(folder: str) -> pd.DataFrame:
    """The done, analysed runs of a postprocessed campaign: run id, rung, flag, μ_eff and its error, the floor's
    friction and LIGGGHTS' CPU seconds (what docs/fidelity/tables/production-runs.csv stores)."""
    layout = CampaignLayout(folder)
    runs = pd.read_csv(layout.results_table)
    runs = runs[["run_id", "flag", "mu_eff", "mu_eff_stderr", "basal_friction"]].copy()
    runs.insert(1, "rung", [rung_of(r) for r in runs["run_id"]])
    runs["cpu_s"] = [float(read_state(layout.run(r)).cpu_s or math.nan) for r in runs["run_id"]]
    return runs.sort_values(["rung", "run_id"]).reset_index(drop=True)


def rungs_table(runs: pd.DataFrame, reference: str) -> pd.DataFrame:
    """One row per rung with a usable run (:data:`RUNG_COLUMNS`), errors against the rung ``reference``."""
    ok = runs[runs["flag"].isin(USABLE_FLAGS) & runs["mu_eff"].notna()]
    grouped = ok.groupby("rung")
    table = grouped.agg(seeds=("mu_eff", "size"), mu_eff=("mu_eff", "mean"),
                        mu_eff_sd=("mu_eff", lambda v: float(v.std(ddof=1)) if len(v) > 1 else math.nan),
                        basal_friction=("basal_friction", "mean"), cpu_s=("cpu_s", "mean")).reset_index()
    if reference not in set(table["rung"]):
        raise ValueError(f"the reference rung {reference!r} has no usable run; rungs: {sorted(table['rung'])}")
    ref = table.set_index("rung").loc[reference]
    table["error"] = table["mu_eff"] - ref["mu_eff"]
    table["error_sd"] = [0.0 if row.rung == reference else
                         replicate_difference_stderr(row.mu_eff_sd, row.seeds, ref["mu_eff_sd"], ref["seeds"])
                         for row in table.itertuples()]
    table["relative_error"] = table["error"] / ref["mu_eff"]
    table["significant"] = [row.rung != reference and abs(row.error) > 2 * row.error_sd for row in table.itertuples()]
    return table[RUNG_COLUMNS]


def markdown_rungs(table: pd.DataFrame, reference: str, planned_seeds: int) -> str:
    """The rungs as docs/fidelity.md shows them."""
    lines = ["| rung | seeds done | μ_eff ± sd | floor friction μ_b | CPU s per run | error vs " + reference
             + " | significant |", "|---|---|---|---|---|---|---|"]
    for row in table.itertuples():
        sd = "–" if math.isnan(row.mu_eff_sd) else f"{row.mu_eff_sd:.3f}"
        is_reference = row.rung == reference
        error = "reference" if is_reference else (f"{100 * row.relative_error:+.1f}% ({row.error:+.3f} ± "
                                                  f"{row.error_sd:.3f})")
        lines.append(f"| {row.rung} | {row.seeds} of {planned_seeds} | {row.mu_eff:.3f} ± {sd} | "
                     f"{row.basal_friction:.3f} | {row.cpu_s:.0f} | {error} | "
                     f"{'–' if is_reference else 'yes' if row.significant else 'no'} |")
    return "\n".join(lines) + "\n"
