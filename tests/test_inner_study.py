"""The inner-state study's tooling (studies.inner_study): its spec, its tables and figure; on a tiny smoke campaign.

The study itself (2 amplitudes x 6 sections x 4 seeds) is the lead's to run; here its spec is planned (no run), the
point table is checked on a runs.csv with a known answer, and the whole chain (plan, run, postprocess, tables,
figure) on two smoke runs (a = 0.39 mm, H0 = 4 d and 6 d, one seed, 0.25 s: about 40 CPU s).
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from campaign.errors import SpecError
from campaign.layout import CampaignLayout
from campaign.planning.plan import plan_spec
from cli.campaign import main as campaign
from cli.postprocess import main as postprocess
from physics.frictionlaws import deep_layer_friction
from studies.inner_study import (STUDY_AMPLITUDES_MM, STUDY_HEIGHTS_D, STUDY_SEEDS, inner_study_spec,
                                 inner_study_tables, point_table)
from studies.inner_study_chart import paper_law


def test_the_studys_spec_spans_the_two_points_the_heights_and_the_seeds(tmp_path):
    spec = inner_study_spec("demo", 16.0, tray_length_mm=60.0)
    grid = spec["grid"]
    assert grid["amplitude_mm"] == [0.25, 0.39] == list(STUDY_AMPLITUDES_MM) and grid["frequency_hz"] == [28.0]
    assert grid["seed"] == list(range(STUDY_SEEDS)) and STUDY_SEEDS >= 4
    heights = np.array(grid["section_mm2"]) / (16.0 * 0.3)  # H0 = S / Lx in d = 0.3 mm
    assert heights == pytest.approx(STUDY_HEIGHTS_D, rel=1e-3)
    assert heights.min() == pytest.approx(2.0, rel=1e-3) and heights.max() == pytest.approx(20.0, rel=1e-3)
    summary = plan_spec(spec, tmp_path / "study")
    layout = CampaignLayout(tmp_path / "study")
    assert len(layout.run_ids()) == 2 * len(STUDY_HEIGHTS_D) * STUDY_SEEDS and summary is not None
    with pytest.raises(SpecError, match="preset"):
        inner_study_spec("fast", 16.0)
    with pytest.raises(SpecError, match="seeds"):
        inner_study_spec("demo", 16.0, seeds=0)


def test_a_points_value_is_the_mean_of_its_seeds_with_their_standard_error():
    runs = pd.DataFrame({
        "amplitude_m": [0.39e-3] * 3 + [0.25e-3], "frequency_hz": [28.0] * 4, "planned_section_m2": [24e-6] * 4,
        "inertial_number": [1.25] * 3 + [0.8], "grain_diameter_m": [3e-4] * 4,
        "height_start_m": [2e-3, 2.2e-3, 2.1e-3, 1.5e-3], "height_end_m": [1e-3, 1.2e-3, 1.1e-3, 1.3e-3],
        "mu_eff": [0.66, 0.68, 0.70, 0.75], "mu_eff_stderr": [0.02] * 4,
        "basal_friction": [0.37, 0.38, 0.39, 0.36], "basal_friction_stderr": [0.003] * 4,
        "stress_ratio_core": [0.5, 0.52, 0.48, 0.45], "stress_ratio_core_stderr": [0.01] * 4,
        "stress_ratio_mid": [0.5, 0.5, math.nan, 0.45], "stress_ratio_mid_stderr": [0.02] * 4,
        "response_factor": [0.6, 0.64, 0.62, 0.7], "response_factor_stderr": [0.04] * 4})
    table = point_table(runs)
    assert list(table["amplitude_m"]) == [0.25e-3, 0.39e-3] and list(table["n_runs"]) == [1, 3]
    deep = table.iloc[1]
    assert deep["mu_eff"] == pytest.approx(0.68) and deep["mu_eff_err"] == pytest.approx(0.02 / math.sqrt(3))
    assert deep["height_m"] == pytest.approx(1.6e-3) and deep["height_over_d"] == pytest.approx(1.6e-3 / 3e-4)
    assert deep["K_mid"] == pytest.approx(0.5) and deep["K_mid_n"] == 2 and deep["K_mid_err"] == pytest.approx(0.0)
    single = table.iloc[0]
    assert single["R"] == pytest.approx(0.7) and single["R_err"] == pytest.approx(0.04)  # one run: its own bar


def test_the_paper_law_is_eq_9_with_mu_p():
    assert paper_law(np.array([0.0]), 1.2)[0] == pytest.approx(0.37)
    assert paper_law(np.array([1e4]), 1.2)[0] == pytest.approx(float(deep_layer_friction(1.2)))
    assert paper_law(np.array([7.8]), 1.5)[0] == pytest.approx(0.67 + (0.37 - 0.67) * math.exp(-1))


@pytest.mark.liggghts
@pytest.mark.slow
def test_the_tables_and_figure_of_a_tiny_smoke_study(tmp_path):
    spec = inner_study_spec("smoke", 8.0, seeds=1, heights_d=(4.0, 6.0), amplitudes_mm=(0.39,), shake_s=0.25,
                            settle_s=0.12, tray_length_mm=40.0, frames_per_period=4)
    out = tmp_path / "study"
    plan_spec(spec, out)
    assert campaign(["run", str(out), "--jobs", "2"]) == 0
    assert postprocess([str(out), "--no-3d"]) == 0
    made = inner_study_tables(out)
    table = pd.read_csv(made.table_path)
    assert len(table) == 2 and list(table["n_runs"]) == [1, 1]
    assert table["height_over_d"].is_monotonic_increasing and (table["height_over_d"] > 1.5).all()
    for name in ("mu_eff", "mu_b", "K", "K_mid", "R"):
        assert np.isfinite(table[name]).all() and np.isfinite(table[f"{name}_err"]).all(), (name, table)
    assert ((table["K"] > 0.1) & (table["K"] < 1.5)).all() and ((table["mu_b"] > 0.2) & (table["mu_b"] < 0.6)).all()
    png, svg = made.figure
    assert png.stat().st_size > 10_000 and "H / d" in svg.read_text() and "response factor" in svg.read_text()


def _synthetic_table(slope: float, noise: np.ndarray, errors: float = 0.01) -> pd.DataFrame:
    heights = np.array([2.0, 3.2, 5.0, 8.0, 12.6])
    return pd.DataFrame({"amplitude_m": 3.9e-4, "inertial_number": 1.26, "height_over_d": heights,
                         "mu_eff": 0.6 + slope * heights + noise, "mu_eff_err": errors})


def test_the_height_trend_recovers_a_known_slope_below_8_d_and_its_error_covers_the_truth():
    """Points at or below 8 d only (4 of 5); a known slope, exact without noise; with noise of the stated bars the slope's
    error covers the truth about as often as 2 standard errors should (200 draws)."""
    from studies.inner_study import height_trend

    exact = height_trend(_synthetic_table(-0.01, np.zeros(5)), "mu_eff").iloc[0]
    assert exact["points"] == 4 and exact["slope_per_d"] == pytest.approx(-0.01, abs=1e-12)
    rng = np.random.default_rng(7)
    covered = 0
    for _ in range(200):
        row = height_trend(_synthetic_table(0.02, rng.normal(0, 0.01, 5)), "mu_eff").iloc[0]
        covered += abs(row["slope_per_d"] - 0.02) < 2 * row["slope_err"]
    assert 0.85 < covered / 200 <= 1.0
    # the paper's law falls toward mu_0 as the layer thins: its slope over the same heights is positive
    assert exact["paper_slope_per_d"] > 0


def test_the_study_table_in_markdown_names_every_point():
    from studies.inner_study import markdown_study_table

    table = pd.DataFrame({"amplitude_m": [3.9e-4], "planned_section_m2": [2.4e-5], "height_over_d": [5.0],
                          "n_runs": [4], "mu_eff": [0.66], "mu_eff_err": [0.01], "mu_b": [0.39], "mu_b_err": [0.004],
                          "K_mid": [0.5], "K_mid_err": [0.02], "R": [math.nan], "R_err": [math.nan]})
    assert markdown_study_table(table).splitlines()[2] == \
        "| 0.39 | 24 | 5.00 | 4 | 0.660 ± 0.010 | 0.390 ± 0.004 | 0.500 ± 0.020 | – |"
