"""The floor's force on the layer (postprocess.basal): the analysis on synthetic series with a known answer, the
reader, the flags, and the slider's sliding fraction against the paper's slip duration."""
from __future__ import annotations

import math

import numpy as np
import pytest

from campaign.errors import ReadError
from campaign.layout import RunPaths
from campaign.record import RunParameters, RunRecord
from physics.slider import sliding_fraction
from physics.theory import GAMMA_OVER_MU_REGIME_BOUNDARY, slip_duration
from postprocess.basal import (BASAL_COLUMNS, SERIES_COLUMNS, SLIDING_THRESHOLD, analyse_basal, basal_row,
                               basal_window_start_s, read_basal_series, sample_times_s, sampled_cos)

G = 9.81
A, F = 0.39e-3, 28.0
OMEGA = 2 * math.pi * F
STEPS_PER_PERIOD, EVERY, SAMPLE = 11840, 10, 370  # 32 samples per period, as the decks take them
DT = 1 / (F * STEPS_PER_PERIOD)
MASS = 1.4e-5


def coulomb_block(mu: float, periods: int, push_n: float = 0.0) -> dict[str, np.ndarray]:
    """A rigid block on the tray a(cos wt - 1) with Coulomb friction mu, stepped like a DEM run, and sampled as the
    decks' fix ave/time does: per sample the mean over every 10th step of F_x, F_z, V (relative to the tray).
    ``push_n`` adds a constant force that is not the floor's (an end wall), which the balance must see."""
    steps = np.arange(1, periods * STEPS_PER_PERIOD + 1)
    pseudo = A * OMEGA ** 2 * np.cos(OMEGA * steps * DT)
    v = 0.0
    fx = np.empty(steps.size)
    vx = np.empty(steps.size)
    for i, p in enumerate(pseudo):
        drive = MASS * p + push_n
        if v == 0.0 and abs(drive) <= mu * MASS * G:
            force = -drive  # static friction holds the block
        else:
            direction = math.copysign(1.0, v if v != 0.0 else drive)
            force = -mu * MASS * G * direction
            v_new = v + (drive + force) / MASS * DT
            if v_new * direction < 0.0:  # the slip ends within this step
                v_new = 0.0
            v = v_new
        fx[i], vx[i] = force, v
    ends = np.arange(SAMPLE, steps[-1] + 1, SAMPLE)
    picks = ends[:, None] + np.arange(EVERY - SAMPLE, 1, EVERY)[None, :] - 1
    return {"step": ends, "fx": fx[picks].mean(axis=1), "fz": np.full(ends.size, MASS * G),
            "v": vx[picks].mean(axis=1)}


def analyse(series: dict[str, np.ndarray], window_start_s: float = 2 / F):
    t = sample_times_s(series["step"], 0, EVERY, SAMPLE, DT)
    cosine = sampled_cos(series["step"], 0, EVERY, SAMPLE, OMEGA * DT)
    return analyse_basal(t, series["fx"], series["fz"], series["v"], MASS, A, F, window_start_s, cosine)


@pytest.mark.parametrize("mu", [0.35, 0.8])
def test_a_coulomb_block_gives_its_friction_sliding_fraction_and_a_closed_balance(mu):
    gamma_ = A * OMEGA ** 2 / G  # 1.23: continuous sliding at mu 0.35, stop/start at 0.8
    result = analyse(coulomb_block(mu, periods=8))
    assert result.friction == pytest.approx(mu, rel=0.01), "the work-weighted ratio is a Coulomb base's mu"
    assert result.ratio_sliding == pytest.approx(mu, rel=0.01)
    assert result.friction_stderr < 0.002
    # the slider's fraction by the same threshold (0.05 a w), from its closed-form velocity; 32 averaged samples a
    # period, interpolated, resolve the slow (quadratic) start of a slip from a stick to about 0.01
    assert result.sliding_fraction == pytest.approx(sliding_fraction(gamma_, mu, SLIDING_THRESHOLD), abs=0.015)
    assert result.fz_over_weight == pytest.approx(1.0, abs=1e-12)
    # F_x is the whole horizontal force: the balance closes to what 32 averaged samples a period resolve of a
    # friction force that jumps at each reversal (2-4% of its rms)
    assert result.balance_rms < 0.05
    assert result.n_periods == 5


def test_a_force_that_is_not_the_floor_shows_in_the_balance():
    result = analyse(coulomb_block(0.35, periods=4, push_n=0.1 * MASS * G))
    assert result.balance_rms > 0.2


def test_the_slider_sliding_fraction_is_the_two_slips_of_eq_4_over_the_period():
    for q in (1.0001, 1.05, 1.3, 1.45, 1.79, 1.85):
        assert sliding_fraction(0.6 * q, 0.6) == pytest.approx(float(slip_duration(q)) / math.pi, rel=1e-9)
    assert sliding_fraction(0.6 * (GAMMA_OVER_MU_REGIME_BOUNDARY + 0.01), 0.6) == 1.0
    assert sliding_fraction(3.0, 0.6) == 1.0 and sliding_fraction(0.5, 0.6) == 0.0
    # a threshold leaves out the slow start of each slip, more in stop/start than in continuous sliding
    assert 0.6 < sliding_fraction(1.23, 0.8, 0.05) < sliding_fraction(1.23, 0.8) - 0.1
    assert 0.9 < sliding_fraction(1.23, 0.35, 0.05) < 0.97


def write_series(path, series, cut_last: bool = False):
    lines = ["# Time-averaged data for fix basal", "# " + " ".join(SERIES_COLUMNS)]
    lines += [f"{s} {fx:g} {fz:g} {v:g} {MASS:g}" for s, fx, fz, v in
              zip(series["step"], series["fx"], series["fz"], series["v"])]
    text = "\n".join(lines) + "\n"
    path.write_text(text[: text.rindex(" ")] if cut_last else text)


def test_reader_reads_the_decks_file_and_leaves_out_a_last_line_cut_short(tmp_path):
    series = coulomb_block(0.35, periods=1)
    write_series(tmp_path / "basal.txt", series, cut_last=True)
    read = read_basal_series(tmp_path / "basal.txt")
    assert read.step.tolist() == series["step"][:-1].tolist()
    assert read.fx_n == pytest.approx(series["fx"][:-1], rel=1e-5) and read.mass_kg[0] == MASS


@pytest.mark.parametrize("text, message", [
    ("# Time-averaged data for fix x\n# TimeStep v_a v_b\n1 2 3\n", "not 'TimeStep v_basal_fx"),
    ("# TimeStep v_basal_fx v_basal_fz v_layer_vx v_layer_mass\n370 1 2 nan 4\n740 1 2 3 4\n", "line 2: "),
    ("# TimeStep v_basal_fx v_basal_fz v_layer_vx v_layer_mass\n370 1 2 x 4\n740 1 2 3 4\n", "not 5 finite"),
])
def test_reader_names_the_file_and_line_of_a_damaged_series(tmp_path, text, message):
    (tmp_path / "basal.txt").write_text(text)
    with pytest.raises(ReadError, match=message):
        read_basal_series(tmp_path / "basal.txt")


def run_folder(tmp_path, series=None):
    paths = RunPaths(tmp_path / "run")
    paths.root.mkdir()
    if series is not None:
        write_series(paths.basal, series)
    si = RunParameters.from_si({"amplitude_m": A, "frequency_hz": F})
    derived = {"shake_start_step": 0, "basal_every_steps": EVERY, "basal_sample_steps": SAMPLE, "timestep_s": DT}
    return paths, si, derived


def test_basal_row_says_plainly_when_the_floor_friction_is_not_mu_eff(tmp_path):
    paths, si, derived = run_folder(tmp_path, coulomb_block(0.35, periods=6))
    row = basal_row(paths, si, derived, {"mu_eff": 0.69, "mu_eff_stderr": 0.01, "transient_end_s": 1 / F})
    assert set(row) == set(BASAL_COLUMNS)
    assert row["basal_flag"] == "disagrees" and row["basal_friction"] == pytest.approx(0.35, rel=0.01)
    assert "0.51 x mu_eff" in row["basal_reason"]
    assert "the closure from the floor's friction to the spreading fails" in row["basal_reason"]
    at_mu_b = sliding_fraction(A * OMEGA ** 2 / G, row["basal_friction"], SLIDING_THRESHOLD)
    assert f"the slider at Gamma/mu_b = {A * OMEGA ** 2 / G / row['basal_friction']:.2f} {at_mu_b:.0%}" in row["basal_reason"]
    assert row["slider_sliding_fraction"] == sliding_fraction(A * OMEGA ** 2 / G, 0.69, SLIDING_THRESHOLD)
    agree = basal_row(paths, si, derived, {"mu_eff": 0.37, "mu_eff_stderr": 0.01, "transient_end_s": 1 / F})
    assert agree["basal_flag"] == "ok" and "agrees with mu_eff = 0.370 +/- 0.030" in agree["basal_reason"]
    none = basal_row(paths, si, derived, {"mu_eff": math.nan, "mu_eff_stderr": math.nan, "transient_end_s": None})
    assert none["basal_flag"] == "no_mu_eff" and math.isfinite(none["basal_friction"])


def test_the_basal_window_is_the_fit_s_widened_to_four_periods_but_not_into_the_release():
    assert basal_window_start_s(5.0, 17.0, 1.0) == 5.0, "the spreading fit's window"
    assert basal_window_start_s(15.5, 17.0, 1.0) == 13.0, "a late fit start is widened back to 4 periods"
    assert basal_window_start_s(math.nan, 17.0, 1.0) == 2.0 and basal_window_start_s(0.5, 17.0, 1.0) == 2.0
    assert basal_window_start_s(1.0, 3.0, 1.0) == 2.0, "a short run: never the release's first two periods"


def test_basal_row_flags_a_missing_short_or_unbalanced_series(tmp_path):
    paths, si, derived = run_folder(tmp_path)
    row = basal_row(paths, si, derived, {"mu_eff": 0.69})
    assert row["basal_flag"] == "no_series" and "planned before the floor's force was recorded" in row["basal_reason"]
    write_series(paths.basal, coulomb_block(0.35, periods=2))
    assert basal_row(paths, si, derived, {"mu_eff": 0.69, "transient_end_s": 1 / F})["basal_flag"] == "too_short"
    write_series(paths.basal, coulomb_block(0.35, periods=6, push_n=0.1 * MASS * G))
    pushed = basal_row(paths, si, derived, {"mu_eff": 0.69, "transient_end_s": 1 / F})
    assert pushed["basal_flag"] == "unbalanced" and "an end wall?" in pushed["basal_reason"]
    paths.basal.write_text("garbage\n")
    assert basal_row(paths, si, derived, {"mu_eff": 0.69})["basal_flag"] == "read_error"


@pytest.mark.liggghts
def test_the_floor_force_closes_the_layers_momentum_balance_on_real_runs_of_both_frames(frames_campaign):
    """Six smoke runs (frames_campaign): the floor carries the layer's weight and is the whole horizontal force on
    it. Measured when written: mean F_z 0.998 M g, balance residual about 2% of F_x rms, work-weighted basal
    friction 0.35-0.37, the layer sliding about 94% of the period."""
    for run_id in frames_campaign.run_ids():
        paths = frames_campaign.run(run_id)
        record = RunRecord.read(paths)
        row = basal_row(paths, record.parameters, record.derived,
                        {"mu_eff": math.nan, "transient_end_s": 2 * record.derived["period_s"]})
        print(run_id, {k: row[k] for k in BASAL_COLUMNS[:-2]})
        assert row["basal_flag"] == "no_mu_eff", row["basal_reason"]
        assert row["basal_fz_over_weight"] == pytest.approx(1.0, abs=0.005)
        assert row["basal_balance_rms"] < 0.03
        assert 0.3 < row["basal_friction"] < 0.45 and row["sliding_fraction"] > 0.85
