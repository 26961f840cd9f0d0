"""Does a smaller box give the same mu? The size ladder of docs/fidelity.md: one layer height and driving in
boxes of different lengths.

The paper's law is local: mu depends on the layer's height H and the driving (a, f), not on how long the
layer is. A box ``L`` long holding a section ``S`` starts at the height ``H0 = S/L``; so a rung of this
ladder is a box with its section scaled to keep ``H0`` (and its shaking cut so that the layer thins over the
same range of H: ``W^3 - W0^3 = 72 S U t`` reaches a given H after ``t`` proportional to ``L^2``, about).
Each rung is an ordinary postprocessed campaign (or the runs of one, by id), seed replicates of one point.
:func:`compare_sizes` sets, for each rung against the largest box:

* ``mu_eff`` (mean and sd over the seeds) and its error, significant beyond 2 standard errors of the
  difference (independent replicates), as the fidelity ladders count errors (:mod:`studies.rungs`);
* ``mu_band``: the local mu of the friction law's independent windows (``results/law_windows.csv``) in the band
  of H every rung covers, averaged per run, then over the seeds: the same comparison at matched heights;
* the CPU seconds of a run (``cpu_s``, the machine's load in it) and its particle-steps (grains x steps, the
  planner's: a cost no load changes), so the saving is read beside the error.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from campaign.layout import CampaignLayout
from campaign.running.recovery import read_state
from postprocess.spreading import USABLE_FLAGS
from studies.rungs import replicate_difference_stderr

__all__ = ["SIZE_COLUMNS", "SizeRung", "compare_sizes"]

SIZE_COLUMNS = ["rung", "box_width_mm", "section_mm2", "height0_d", "runs", "n_particles", "particle_steps", "cpu_s",
                "mu_eff",
                "mu_eff_sd", "mu_error", "mu_error_sd", "relative_error", "significant", "band_d", "mu_band",
                "mu_band_sd", "mu_band_error", "mu_band_error_sd", "band_significant"]


@dataclass(frozen=True)
class SizeRung:
    """One box: a label, its campaign folder, and the runs of it that belong to the rung (default: every one)."""

    label: str
    folder: str
    run_ids: Sequence[str] = field(default_factory=tuple)


@dataclass(frozen=True)
class _Measured:
    runs: pd.DataFrame
    windows: pd.DataFrame
    cpu_s: list[float]
    box_width_m: float
    section_m2: float
    grain_diameter_m: float
    n_particles: float
    particle_steps: float


def _rung_runs(rung: SizeRung) -> _Measured:
    """The rung's rows of runs.csv, its windows of law_windows.csv, the CPU seconds of its runs, and its scene."""
    layout = CampaignLayout(rung.folder)
    runs = pd.read_csv(layout.results_table)
    if rung.run_ids:
        runs = runs[runs["run_id"].isin(list(rung.run_ids))]
    windows_path = layout.law_windows
    windows = pd.read_csv(windows_path) if windows_path.is_file() else pd.DataFrame(columns=["run_id", "height_d",
                                                                                              "mu"])
    windows = windows[windows["run_id"].isin(runs["run_id"])]
    cpu = [float(read_state(layout.run(r)).cpu_s or math.nan) for r in runs["run_id"]]
    manifest = pd.DataFrame(layout.read_manifest()).set_index("run_id").loc[list(runs["run_id"])]
    return _Measured(runs, windows, cpu, float(manifest["box_width_m"].astype(float).iloc[0]),
                     float(manifest["section_m2"].astype(float).iloc[0]),
                     float(manifest["grain_diameter_m"].astype(float).iloc[0]),
                     float(manifest["n_particles"].astype(float).mean()),
                     float((manifest["n_particles"].astype(float) * manifest["n_steps"].astype(float)).mean()))


def _difference(mean: float, sd: float, n: int, ref_mean: float, ref_sd: float, ref_n: int) -> tuple[float, float]:
    """A rung's mean minus the reference's, and its standard error for independent replicates."""
    return mean - ref_mean, replicate_difference_stderr(sd, n, ref_sd, ref_n)


def compare_sizes(rungs: Sequence[SizeRung]) -> pd.DataFrame:
    """One row per rung (:data:`SIZE_COLUMNS`), the first rung the reference (the largest box)."""
    measured = [_rung_runs(rung) for rung in rungs]
    covered = [m.windows for m in measured if len(m.windows)]
    band_lo = max(float(w["height_d"].min()) for w in covered) if covered else math.nan
    band_hi = min(float(w["height_d"].max()) for w in covered) if covered else math.nan
    rows = []
    for rung, m in zip(rungs, measured):
        ok = m.runs[m.runs["flag"].isin(USABLE_FLAGS) & m.runs["mu_eff"].notna()]
        in_band = m.windows[(m.windows["height_d"] >= band_lo) & (m.windows["height_d"] <= band_hi)]
        per_run = in_band.groupby("run_id")["mu"].mean()
        rows.append({"rung": rung.label, "box_width_mm": m.box_width_m * 1e3, "section_mm2": m.section_m2 * 1e6,
                     "height0_d": m.section_m2 / m.box_width_m / m.grain_diameter_m, "runs": int(len(ok)),
                     "n_particles": m.n_particles, "particle_steps": m.particle_steps,
                     "cpu_s": float(np.nanmean(m.cpu_s)) if m.cpu_s else math.nan,
                     "mu_eff": float(ok["mu_eff"].mean()), "mu_eff_sd": float(ok["mu_eff"].std(ddof=1)),
                     "band_d": f"{band_lo:.2f}-{band_hi:.2f}" if band_lo < band_hi else "",
                     "mu_band": float(per_run.mean()) if len(per_run) else math.nan,
                     "mu_band_sd": float(per_run.std(ddof=1)) if len(per_run) > 1 else math.nan,
                     "_n_band": int(len(per_run))})
    reference = rows[0]
    for row in rows:
        error, error_sd = _difference(row["mu_eff"], row["mu_eff_sd"], row["runs"], reference["mu_eff"],
                                      reference["mu_eff_sd"], reference["runs"])
        band, band_sd = _difference(row["mu_band"], row["mu_band_sd"], row["_n_band"], reference["mu_band"],
                                    reference["mu_band_sd"], reference["_n_band"])
        first_row = row is reference
        row.update({"mu_error": 0.0 if first_row else error, "mu_error_sd": 0.0 if first_row else error_sd,
                    "relative_error": 0.0 if first_row else error / reference["mu_eff"],
                    "significant": False if first_row else abs(error) > 2 * error_sd,
                    "mu_band_error": 0.0 if first_row else band, "mu_band_error_sd": 0.0 if first_row else band_sd,
                    "band_significant": False if first_row else abs(band) > 2 * band_sd})
    table = pd.DataFrame(rows)
    return table.drop(columns=["_n_band"])[SIZE_COLUMNS]


def markdown_size_table(table: pd.DataFrame) -> str:
    """The size ladder as docs/fidelity.md shows it (made from its stored copy, docs/fidelity/tables/size.csv)."""
    lines = ["| box | S (mm²) | H0 (d) | grains | particle-steps per run | CPU s per run | μ_eff ± sd | "
             "error vs the 40 mm box | significant | μ in H = band ± sd | its error | significant |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for _, row in table.iterrows():
        reference = row["mu_error"] == 0 and row["mu_error_sd"] == 0
        error = "reference" if reference else f"{100 * row['relative_error']:+.1f}% ({row['mu_error']:+.3f} ± " \
                                               f"{row['mu_error_sd']:.3f})"
        band_error = "reference" if reference else f"{row['mu_band_error']:+.3f} ± {row['mu_band_error_sd']:.3f}"
        lines.append(f"| {row['rung']} | {row['section_mm2']:g} | {row['height0_d']:.2f} | {row['n_particles']:.0f} | "
                     f"{row['particle_steps']:.3g} | {row['cpu_s']:.3g} | "
                     f"{row['mu_eff']:.3f} ± {row['mu_eff_sd']:.3f} ({int(row['runs'])} seeds) | "
                     f"{error} | {'–' if reference else 'yes' if row['significant'] else 'no'} | "
                     f"{row['mu_band']:.3f} ± {row['mu_band_sd']:.3f} ({row['band_d']} d) | {band_error} | "
                     f"{'–' if reference else 'yes' if row['band_significant'] else 'no'} |")
    return "\n".join(lines) + "\n"
