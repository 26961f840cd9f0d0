"""A postprocessed campaign's runs as one stored table: the study tables of docs/ that tests read instead of running
the study again (docs/tribometer/*.csv, as docs/fidelity/*.csv are the ladders').

One row per run of ``results/runs.csv`` (the columns of :data:`STUDY_COLUMNS` it has), with the run's planned
parameters that set the study apart (scene, grain shape, layer height in d: the tribometer's H, the droplet's S over its
box width; the droplet's section; the tribometer's tilt, box length, settling and shaking) and the CPU seconds
LIGGGHTS used (state.json ``cpu_s``). Written with
``.venv/bin/python -c "from studies.tables import write_study_table; write_study_table('DIR', 'OUT.csv')"`` after
``campaign run DIR`` and ``postprocess DIR``.
"""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from campaign import atomic
from campaign.layout import CampaignLayout
from campaign.record import RunRecord
from campaign.running.recovery import read_state
from postprocess.figures.tribometer import plot_tribometer_heights
from postprocess.tribometer_report import droplet_points, height_series, tribometer_points

#: runs.csv columns a study table keeps, when the table has them
STUDY_COLUMNS = ["run_id", "seed", "amplitude_m", "frequency_hz", "gamma", "mu_eff", "mu_eff_stderr", "mu_stat_stderr",
                 "flag", "reason", "drift_m_s", "drift_stderr_m_s", "transient_periods", "n_periods_kept",
                 "mu_sys_slider", "height_kept_m", "height_start_m", "height_end_m", "packing_fraction",
                 "packing_fraction_start", "section_m2", "basal_friction", "basal_friction_stderr", "basal_flag",
                 "w3_slope_m3_s", "mu_drift", "overlap_p99_d"]


def study_table(directory: Path | str) -> pd.DataFrame:
    """The study table of the postprocessed campaign in ``directory`` (module docstring)."""
    layout = CampaignLayout(Path(directory)).require()
    runs = pd.read_csv(layout.results_table)
    rows = []
    for _, row in runs.iterrows():
        record = RunRecord.read(layout.run(str(row["run_id"])))
        si, d = record.parameters, record.parameters.grain_diameter_m
        tribometer = si.scene == "tribometer"
        nan = float("nan")
        planned = {"scene": si.scene, "grain_shape": si.grain_shape,
                   # the droplet's: its mean height in the box before release, S / box width
                   "layer_height_d": si.layer_height_m / d if tribometer else si.section_m2 / si.box_width_m / d,
                   "layer_height_m": si.layer_height_m if tribometer else nan,
                   "planned_section_m2": nan if tribometer else si.section_m2, "tilt": si.tilt if tribometer else nan,
                   "tribometer_length_d": si.tribometer_length_m / d if tribometer else nan,
                   "tribometer_settle_periods": si.tribometer_settle_periods if tribometer else nan,
                   "tribometer_shake_periods": si.tribometer_shake_periods if tribometer else nan,
                   "grain_diameter_m": d,
                   "n_grains": record.derived.get("n_grains"), "n_particles": record.derived.get("n_particles"),
                   "cpu_s": read_state(layout.run(str(row["run_id"]))).cpu_s}
        rows.append({**{c: row[c] for c in STUDY_COLUMNS if c in row}, **planned})
    return pd.DataFrame(rows)


def write_study_table(directory: Path | str, path: Path | str) -> Path:
    """:func:`study_table` written to ``path`` (CSV, 6 significant digits)."""
    atomic.write_text(Path(path), study_table(directory).to_csv(index=False, float_format="%.6g"))
    return Path(path)


def draw_study_figure(tables: list[Path | str], stem: Path | str, note: str = "") -> list[Path]:
    """The tribometer's mu(H) with Eq. (9) and the droplet's mu_eff beside it
    (:func:`postprocess.tribometer_report.height_series`) from stored study tables; PNG and SVG at ``stem``."""
    table = pd.concat([pd.read_csv(t) for t in tables], ignore_index=True)
    series, marks = height_series(tribometer_points(table), droplet_points(table))
    return plot_tribometer_heights(stem, series, marks, note)


__all__ = ["STUDY_COLUMNS", "draw_study_figure", "study_table", "write_study_table"]
