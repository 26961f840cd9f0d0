"""The inner-state analysis (postprocess.inner) on synthetic series with a known answer (tests/innersynth.py), its
pieces (window, jackknife, loop, shares), and the readers of the deck's files (postprocess.inner_series)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import innersynth as syn
from campaign.errors import ReadError
from postprocess.inner import (RUN_SCATTER, analyse_inner, jackknife, loop_area, loop_branches, period_window, phase_bins,
                               velocity_shares)
from postprocess.inner_series import DEPTH_COLUMNS, INNER_COLUMNS, read_depth_series, read_inner_series


@pytest.fixture(scope="module")
def known():
    return analyse_inner(syn.synthetic(), syn.A, syn.F, syn.D, syn.MU_B, 2 * syn.PERIOD, 24)


def test_the_window_holds_whole_periods_counted_back_from_the_last_row():
    t = (np.arange(1, 241) - 0.25) * syn.PERIOD / 24
    window = period_window(t, 2 * syn.PERIOD, syn.PERIOD)
    assert window.n_periods == 7 and window.inside.sum() == 7 * 24
    assert np.bincount(window.period[window.inside]).tolist() == [24] * 7
    assert t[window.inside].min() >= 2 * syn.PERIOD
    assert period_window(t, 20 * syn.PERIOD, syn.PERIOD).n_periods == 0


def test_phase_bins_are_the_nearest_of_24():
    assert phase_bins(np.radians([0.0, 7.4, 7.6, 356.0, 180.0]), 24).tolist() == [0, 0, 1, 0, 12]


def test_the_jackknife_of_a_mean_is_its_standard_error():
    values = np.random.default_rng(1).standard_normal(12)
    mean, err = jackknife(lambda keep: values[keep].mean(), 12)
    assert mean == pytest.approx(values.mean()) and err == pytest.approx(values.std(ddof=1) / math.sqrt(12))
    assert math.isnan(jackknife(lambda keep: values[:1][keep].mean(), 1)[1])


def test_k_and_its_phase_and_depth_profiles_are_the_known_ones(known):
    v = known.values
    assert known.n_periods == 7
    assert v["stress_ratio_core"] == pytest.approx(0.5, rel=1e-9)
    assert v["stress_ratio_core_stderr_periods"] == pytest.approx(0.0, abs=1e-9)
    # no scatter between periods: the bar is the run-to-run term alone
    assert v["stress_ratio_core_stderr"] == pytest.approx(RUN_SCATTER["stress_ratio_core"] * 0.5, rel=1e-6)
    phase = np.radians(known.profiles["phase_deg"])
    assert np.allclose(known.profiles["stress_ratio_core"], 0.5 + 0.1 * np.cos(2 * phase), atol=1e-9)
    assert v["stress_ratio_phase_min"] == pytest.approx(0.4, abs=3e-3) and v["stress_ratio_phase_max"] == \
        pytest.approx(0.6, abs=3e-3)
    half_weight = syn.MASS / 2 * syn.G
    assert v["stress_ratio_mid"] == pytest.approx(syn.FORCE_RATIO * half_weight / syn.MOMENT, rel=1e-9)
    assert [v[f"stress_ratio_z{j}"] for j in (1, 2, 3, 4)] == pytest.approx(syn.DEPTH_K[:4].tolist(), rel=1e-9)
    assert v["check_fz_over_weight"] == pytest.approx(1.0) and v["check_szz_over_overburden"] == pytest.approx(1.0)
    assert v["check_mid_force_balance"] == pytest.approx(0.0, abs=1e-12)


def test_the_response_factor_is_the_known_one(known):
    v = known.values
    assert v["mid_plane_force_ratio"] == pytest.approx(syn.FORCE_RATIO, rel=1e-9)
    assert v["response_factor"] == pytest.approx(syn.RESPONSE, rel=1e-6)
    # a constant mid-plane force: the phase-resolved slider is the constant one, and the force's phase factor 1
    assert v["response_factor_phase"] == pytest.approx(syn.RESPONSE, rel=1e-5)
    assert v["force_phase_factor"] == pytest.approx(1.0, rel=1e-5)


def test_the_slip_rolling_and_shear_shares_are_the_known_ones(known):
    top = syn.top_speed()
    v = known.values
    assert v["slip_share_contact"] == pytest.approx(syn.BASE_SLIP / top, rel=1e-6)
    assert v["slip_share_rolling"] == pytest.approx((syn.BASE_SPEED - syn.BASE_SLIP) / top, rel=1e-6)
    assert v["slip_share_shear"] == pytest.approx(1 - syn.BASE_SPEED / top, rel=1e-6)
    assert v["top_velocity_peak"] == pytest.approx(top * syn.LOOP_AMPLITUDE, rel=0.01)
    profiles = known.profiles["depth"]["velocity_at_phase"]
    assert set(profiles) == {"0", "90", "180", "270"}
    assert np.allclose(profiles["90"], syn.DEPTH_SPEED[:4] * syn.LOOP_AMPLITUDE * math.sin(
        math.radians(90 - 3.75)), rtol=1e-6)


def test_the_friction_loop_gives_its_known_branches_and_area(known):
    v = known.values
    root = math.sqrt(1 - (0.25 / syn.LOOP_AMPLITUDE) ** 2)
    assert v["floor_friction_accelerating"] == pytest.approx(0.25 * syn.C1 + syn.C2 * root, rel=0.01)
    assert v["floor_friction_decelerating"] == pytest.approx(0.25 * syn.C1 - syn.C2 * root, rel=0.02)
    assert v["floor_friction_loop_area"] == pytest.approx(math.pi * syn.C2 * syn.LOOP_AMPLITUDE, rel=0.01)
    assert len(known.profiles["loop"]["friction"]) == 32


def test_a_coulomb_loop_has_no_area_and_one_branch_value():
    phase = 2 * math.pi * (np.arange(32) + 0.5) / 32
    velocity = 0.8 * np.sin(phase)
    friction = 0.37 * np.sign(velocity)
    assert loop_area(velocity, friction) == pytest.approx(0.0, abs=1e-12)
    assert loop_branches(velocity, friction) == pytest.approx((0.37, 0.37))
    assert all(math.isnan(x) for x in loop_branches(0.1 * np.sin(phase), friction))  # never reaches 0.25


def test_the_shares_sum_to_one():
    rng = np.random.default_rng(3)
    top, base, slip = rng.standard_normal((3, 24))
    assert velocity_shares(top, base, slip).sum() == pytest.approx(1.0)
    assert np.isnan(velocity_shares(np.zeros(24), base, slip)).all()


def test_noise_from_period_to_period_gives_a_bar_that_covers_it():
    """With period-to-period scatter the jackknife bar is finite, and over 24 synthetic runs the scatter of K_core
    between them over the rms of their jackknife bars is about 1 (0.7-1.4): synthetic runs have no run-to-run part."""
    runs = [analyse_inner(syn.synthetic(noise=0.05, seed=s), syn.A, syn.F, syn.D, syn.MU_B, 2 * syn.PERIOD, 24)
            for s in range(24)]
    for name in ("stress_ratio_core", "stress_ratio_mid"):
        values = np.array([r.values[name] for r in runs])
        bars = np.array([r.values[f"{name}_stderr_periods"] for r in runs])
        ratio = values.std(ddof=1) / np.sqrt(np.mean(bars ** 2))
        assert 0.7 < ratio < 1.4, (name, ratio)


def test_a_window_too_short_measures_nothing_and_no_floor_friction_no_response():
    data = syn.synthetic()
    assert analyse_inner(data, syn.A, syn.F, syn.D, syn.MU_B, 9 * syn.PERIOD, 24).n_periods < 2
    without = analyse_inner(data, syn.A, syn.F, syn.D, math.nan, 2 * syn.PERIOD, 24)
    assert math.isnan(without.values["response_factor"]) and math.isnan(without.values["response_factor_phase"])
    assert without.values["stress_ratio_core"] == pytest.approx(0.5)


# --- the readers -------------------------------------------------------------------------------------------------

def _inner_text(rows: int) -> str:
    lines = ["# Time-averaged data for fix inner", "# " + " ".join(INNER_COLUMNS)]
    for k in range(rows):
        lines.append(" ".join([str(178 * (k + 1))] + [f"{0.1 * (k + j):g}" for j in range(len(INNER_COLUMNS) - 1)]))
    return "\n".join(lines) + "\n"


def test_inner_series_is_read_and_a_cut_last_line_left_out(tmp_path):
    path = tmp_path / "inner.txt"
    path.write_text(_inner_text(3))
    series = read_inner_series(path)
    assert series.step.tolist() == [178, 356, 534] and series["width"][0] == pytest.approx(0.1 * 19)
    path.write_text(_inner_text(3) + "712 0.1 0.2\n")
    assert read_inner_series(path).step.size == 3
    path.write_text(_inner_text(3).replace("0.1 ", "nan ", 1))
    with pytest.raises(ReadError, match="line 3"):
        read_inner_series(path)
    path.write_text(_inner_text(3).replace("floor_fx_left", "c_inner[1]"))
    with pytest.raises(ReadError, match="not the inner state"):
        read_inner_series(path)


def _depth_text(bins_per_row: list[int]) -> str:
    lines = ["# Spatial-averaged data for fix inner_depth and group all", "# Timestep Number-of-bins",
             "# Bin Coord Ncount " + " ".join(DEPTH_COLUMNS)]
    for k, bins in enumerate(bins_per_row):
        lines.append(f"{178 * (k + 1)} {bins}")
        lines += [f"  {b + 1} {0.0003 * (b + 0.5):g} {10 + b} 1 2 3 4 5" for b in range(bins)]
    return "\n".join(lines) + "\n"


def test_depth_series_keeps_the_fewest_bins_and_sums_means_times_counts(tmp_path):
    path = tmp_path / "inner_depth.txt"
    path.write_text(_depth_text([4, 3, 4]))
    depth = read_depth_series(path)
    assert depth.step.tolist() == [178, 356, 534] and depth.sums.shape == (3, 3, 5)
    assert depth.z_m.tolist() == pytest.approx([0.00015, 0.00045, 0.00075])
    assert depth.sums[0, 2].tolist() == pytest.approx([12 * x for x in (1, 2, 3, 4, 5)])
    text = _depth_text([4, 4])
    path.write_text(text + "534 4\n  1 0.00015 10 1 2 3 4 5\n")  # a block cut short at the end
    assert read_depth_series(path).step.size == 2
    path.write_text(text.replace("356 4", "356 x"))
    with pytest.raises(ReadError, match="step bins"):
        read_depth_series(path)


# --- the figure and the report's section -------------------------------------------------------------------------

def test_the_runs_figure_is_drawn_from_the_measured_numbers(known, tmp_path):
    from postprocess.figures.inner import draw_inner_state
    png, svg = draw_inner_state(known.values, known.profiles, tmp_path / "inner", "synthetic")
    assert png.stat().st_size > 20_000
    text = svg.read_text()
    for label in ("tray phase ωt (deg)", "K = Σσxx / Σσzz (–)", "V / aω (–)", "−F_x / F_z (–)",
                  "height of the bin's centre z / d (–)", f"Coulomb at μ_b = {syn.MU_B:.3f}", "ωt = 90°"):
        assert label in text, label


def test_the_reports_section_shows_each_runs_numbers_closure_and_figure(known, tmp_path):
    import pandas as pd
    from campaign.layout import CampaignLayout
    from postprocess.figures.inner import draw_inner_state
    from postprocess.inner_report import inner_section
    layout = CampaignLayout(tmp_path)
    draw_inner_state(known.values, known.profiles, layout.results_for_run("run_a").inner_figure)
    row = {"run_id": "run_a", "inner_flag": "ok", "inner_reason": "7 periods", "mu_eff": 0.67, "mu_eff_stderr": 0.02,
           "basal_friction": 0.37, "w3_slope_m3_s": 7.6e-5, "closure_slope_m3_s": 7.2e-5, "closure_leftover": 1.05,
           "closure_leftover_stderr": 0.07, "closure_share_stress": 0.62, "closure_share_response": 0.43,
           "closure_share_leftover": -0.05, "closure_mu": 0.70, "closure_mu_stderr": 0.02,
           **{k: v for k, v in known.values.items() if not k.startswith("check")}}
    table = pd.DataFrame([row, {"run_id": "run_b", "inner_flag": "no_series", "inner_reason": "planned before"}])
    page = inner_section(layout, table)
    assert 'src="run_a/inner.png"' in page and "run_b: no inner-state figure (no_series)" in page
    assert f"{known.values['stress_ratio_core']:.3f} ± {known.values['stress_ratio_core_stderr']:.3f}" in page
    assert "predicts dW³/dt = 72000 mm³/s from μ_b against 76000 measured" in page
    assert "1.050 ± 0.070 of the prediction (within its error)" in page and "K closes 62%, R 43%, -5% is left" in page
