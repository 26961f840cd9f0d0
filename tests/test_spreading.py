"""The W^3 law: transient from the profile's deviation, slope, flags, mu_eff, its drift and systematics.

The transient times are checked against the continuum model's closed-form releases: with constant
U the problem has no other scale than tau = L^3/(72 S U), so the time a released box needs to come
within a tolerance of the parabola is one number of tau.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from physics import continuum
from physics.grid import cell_centres
from physics.linefit import LineFit, SlopeChange
from physics.measures import (parabola_deviation, parabola_distance, profile_moments, second_moment_width,
                              shape_deviation)
from physics.theory import mu_from_slope, slope_from_mu, spreading_coefficient_m_s
from postprocess.spreading import (FLAGS, TRANSIENT_TOLERANCE, USABLE_FLAGS, analyse_spreading, classify,
                                   local_friction, relative_drift, transient_end_index)

A, F, S = 0.39e-3, 28.0, 90e-6  # Fig. 2 of the paper
BOX = 0.04
MU = 0.55
TAU = BOX**3 / (72 * S * float(spreading_coefficient_m_s(MU, A, F)))


def _release(start: str = "rectangle", frames: int = 241, span_tau: float = 4.0, cells_across_box: int = 64):
    x = cell_centres(0.15, int(round(0.3 / (BOX / cells_across_box))))
    h0 = continuum.rectangle_profile(x, BOX, S) if start == "rectangle" else continuum.roof_profile(x, BOX, S)
    return continuum.spread(x, h0, np.linspace(0, span_tau * TAU, frames), A, F, friction=MU)


def _deviations(pred, noise: float = 0.0, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    width, centre = second_moment_width(pred.x_m, pred.height_m, cell_averages=True)
    out = []
    for h, w, c in zip(pred.height_m, width, centre):
        noisy = h + noise * h.max() * rng.standard_normal(h.size) * (h > 0)
        out.append(parabola_deviation(pred.x_m, noisy, float(w), float(noisy.sum() * (pred.x_m[1] - pred.x_m[0])),
                                      float(c)))
    return np.array(out)


def _analyse(pred, min_frames: int = 6, deviation=None, **kw):
    return analyse_spreading(pred.t_s, pred.width_m, pred.max_height_m,
                             _deviations(pred) if deviation is None else deviation, pred.section_m2, A, F,
                             min_frames=min_frames, **kw)


@pytest.mark.parametrize("start, tau_expected", [("rectangle", 1.38), ("roof", 0.40)])
def test_the_transient_ends_where_the_profile_is_within_5_percent_of_the_parabola(start, tau_expected):
    """2% rms over the central part is where the largest gap anywhere falls to 5% (the notes' criterion)."""
    pred = _release(start)
    result = _analyse(pred)
    frame = TAU * 4.0 / 240
    assert result.transient_end_s / TAU == pytest.approx(tau_expected, abs=0.03 + frame / TAU)
    distance = parabola_distance(pred.x_m, pred.height_m)
    at_cut = int(np.searchsorted(pred.t_s, result.transient_end_s))
    assert distance[at_cut] == pytest.approx(0.05, abs=0.006)
    assert result.transient_end_s / TAU == pytest.approx(
        {"rectangle": continuum.RECTANGLE_TRANSIENT_TAU, "roof": continuum.ROOF_TRANSIENT_TAU}[start], abs=0.05)


def test_a_5_percent_tolerance_on_the_flatness_would_leave_a_9_percent_profile_deviation():
    """What the old criterion did, measured on the box release: kappa within 5% at 0.8 tau, the profile 9% off."""
    pred = _release("rectangle")
    kappa = []
    for h in pred.height_m:
        _, variance, fourth = profile_moments(pred.x_m, h)
        dx = pred.x_m[1] - pred.x_m[0]
        kappa.append(shape_deviation(variance - dx * dx / 12, fourth))
    old = transient_end_index(kappa, 0.05)
    assert pred.t_s[old] / TAU == pytest.approx(0.78, abs=0.05)
    assert parabola_distance(pred.x_m, pred.height_m[old]) == pytest.approx(0.09, abs=0.01)
    new = _analyse(pred)
    assert kappa[int(np.searchsorted(pred.t_s, new.transient_end_s))] == pytest.approx(-0.027, abs=0.003)


def test_the_deviation_sees_through_binning_noise():
    """4% of H per 2 d bin (the DEM's noise, twice the tolerance) leaves the cut unbiased, within about 2 frames.

    Frames every tau/9, as in the demo (4 frames per period, tau_L about 2.3 periods).
    """
    pred = _release("rectangle", frames=37, cells_across_box=27)  # 2 d bins across the demo's 16 mm box
    clean = pred.t_s[transient_end_index(_deviations(pred))] / TAU
    cuts = np.array([pred.t_s[transient_end_index(_deviations(pred, noise=0.04, seed=seed))] / TAU
                     for seed in range(20)])
    assert clean == pytest.approx(1.38, abs=0.12)
    assert float(np.median(cuts)) == pytest.approx(clean, abs=0.12)
    assert np.all(np.abs(cuts - clean) < 0.45)


def test_transient_end_is_the_first_frame_within_the_tolerance():
    assert transient_end_index([0.2, 0.15, 0.1, 0.04, 0.015, 0.01, 0.0, 0.01]) == 4
    assert transient_end_index([0.2, 0.01, 0.3, 0.3, 0.01, 0.0, 0.0]) == 4  # one low frame is smoothed away
    assert transient_end_index([0.2, 0.2, 0.2, 0.2, 0.2]) is None
    assert transient_end_index([0.2, 0.0, 0.0, 0.0, 0.05, 0.05, 0.05]) == 1  # a later excursion is not a transient
    assert transient_end_index([np.nan, np.nan, 0.0, 0.0, 0.0]) == 2  # NaN is not within


@pytest.mark.parametrize("start", ["roof", "rectangle"])
def test_constant_friction_is_recovered_from_the_continuum_model(start):
    pred = _release(start, frames=121, span_tau=8.0)
    result = _analyse(pred)
    assert result.flag == "ok"
    assert result.transient_end_s > 0  # the start shape is not the parabola
    assert result.mu_eff == pytest.approx(MU, rel=0.01)
    assert result.mu_eff_stderr < 0.01
    assert result.line.r2 > 0.999
    assert result.w3_slope_m3_s == pytest.approx(float(slope_from_mu(MU, S, F, A)), rel=0.01)
    assert abs(result.mu_drift) < 0.001 and abs(result.change.difference) < 1e-3 * result.w3_slope_m3_s
    assert abs(result.systematics.start) < 0.005
    assert result.section_m2 == pytest.approx(S, rel=1e-9)
    assert result.systematics.section == pytest.approx(0.0, abs=1e-12)


def test_local_friction_follows_the_height():
    t = np.linspace(0, 10, 50)
    slope = float(slope_from_mu(0.5, S, F, A))
    width = (0.04**3 + slope * t) ** (1 / 3)
    local = local_friction(t, width, 1.5 * S / width, S, A, F, window_frames=6)
    assert local.mu == pytest.approx(np.full(local.mu.size, 0.5), rel=1e-3)
    assert np.all(np.diff(local.height_m) < 0)


def _series(mu_of_t, n=60, span=1.0, noise=0.0, seed=0):
    """W(t) of a layer whose friction follows mu_of_t(t): dW^3/dt = slope(mu(t))."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, span, n)
    rate = np.array([float(slope_from_mu(mu_of_t(x), S, F, A)) for x in t])
    w3 = 0.04**3 + np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))])
    w3 = w3 + noise * rate.mean() * span * np.concatenate([[0.0], np.cumsum(rng.standard_normal(n - 1))]) / n
    return t, w3 ** (1 / 3)


def test_a_friction_that_drifts_is_flagged_not_linear_and_its_drift_measured():
    t, width = _series(lambda x: 0.5 + 0.1 * x)  # mu from 0.5 to 0.6 across the run
    result = analyse_spreading(t, width, 1.5 * S / width, np.zeros(t.size), S, A, F)
    assert result.flag == "not_linear" and result.flag in USABLE_FLAGS
    assert "mu_drift" in result.reason
    third = t.size // 3
    assert result.mu_drift == pytest.approx(0.1 * (t[-third:].mean() - t[:third].mean()), abs=0.01)
    assert 0.5 < result.mu_eff < 0.6  # an average, reported


def test_a_steady_friction_with_noise_is_ok_and_its_bar_covers_the_noise():
    mus = []
    for seed in range(20):
        t, width = _series(lambda x: 0.5, noise=0.03, seed=seed)
        result = analyse_spreading(t, width, 1.5 * S / width, np.zeros(t.size), S, A, F, noise="integrated")
        mus.append(result.mu_eff)
        assert result.flag in ("ok", "not_linear")
    assert float(np.std(mus, ddof=1)) < 1.5 * 0.02


def test_no_spreading_gives_no_number():
    rng = np.random.default_rng(3)
    t = np.linspace(0, 1, 40)
    width = 0.04 * (1 + 0.002 * rng.standard_normal(t.size))
    result = analyse_spreading(t, width, np.full(t.size, 3e-3), np.zeros(t.size), S, A, F)
    assert result.flag == "no_spreading"
    assert math.isnan(result.mu_eff) and math.isnan(result.mu_eff_stderr)
    assert "mu_eff >= 1.229" in result.reason and "up to Gamma = 1.230 where spreading stops" in result.reason


@pytest.mark.parametrize("n_frames", [2, 4, 5])
def test_too_few_frames_give_no_slope_and_no_r2(n_frames):
    t = np.linspace(0, 1, n_frames)
    result = analyse_spreading(t, 0.04 + 0.01 * t, np.full(n_frames, 3e-3), np.zeros(n_frames), S, A, F)
    assert result.flag == "too_few_frames" and result.reason == f"{n_frames} frames; at least 6 are needed"
    assert math.isnan(result.w3_slope_m3_s) and math.isnan(result.w3_slope_stderr) and math.isnan(result.line.r2)
    assert math.isnan(result.mu_eff) and result.n_frames_fitted == n_frames


def test_a_transient_leaving_too_few_frames_gives_no_slope():
    t = np.linspace(0, 1, 20)
    deviation = np.r_[np.full(16, 0.16), np.zeros(4)]
    result = analyse_spreading(t, 0.04 + 0.01 * t, np.full(20, 3e-3), deviation, S, A, F)
    assert result.flag == "transient_only" and result.n_frames_fitted < 6
    assert "within 2% of the parabola" in result.reason
    assert math.isnan(result.w3_slope_m3_s) and math.isnan(result.line.r2)
    six = np.r_[np.full(14, 0.16), np.zeros(6)]
    fitted = analyse_spreading(t, (0.04**3 + 1e-4 * t) ** (1 / 3), np.full(20, 3e-3), six, S, A, F)
    assert fitted.n_frames_fitted >= 6 and fitted.w3_slope_m3_s > 0 and fitted.line.r2 > 0.99


def _steady(n=30):
    t = np.linspace(0, 1, n)
    return t, (0.04**3 + 1e-4 * t) ** (1 / 3)


def test_lost_grains_are_flagged_and_give_no_number():
    t, width = _steady()
    volume = np.r_[np.full(15, 1.0), np.full(15, 0.95)]
    result = analyse_spreading(t, width, 1.5 * S / width, np.zeros(30), S * volume, A, F, grain_volume_m3=volume,
                               packing_fraction=np.full(30, 0.6))
    assert result.flag == "section_not_constant" and math.isnan(result.mu_eff)
    assert result.reason.startswith("the grains' volume changed by -5.0%")
    assert "grains were lost" in result.reason
    assert result.volume_drift == pytest.approx(-0.05)


def test_compaction_is_told_apart_from_lost_grains_and_uses_the_fitted_section():
    t, width = _steady()
    packing = np.linspace(0.57, 0.60, 30)
    volume = np.full(30, 1.0)
    sections = S * 0.6 / packing  # S(t) = V / (L_y phi(t))
    result = analyse_spreading(t, width, 1.5 * S / width, np.zeros(30), sections, A, F, grain_volume_m3=volume,
                               packing_fraction=packing)
    assert result.flag == "compacting" and result.flag in USABLE_FLAGS
    assert "core packing changed by +" in result.reason and "grains" not in result.reason
    assert result.packing_drift == pytest.approx(relative_drift(packing))
    assert result.volume_drift == 0.0
    assert result.section_m2 == pytest.approx(float(np.median(sections)))
    expected = float(mu_from_slope(1e-4, float(np.median(sections)), F, A))
    assert result.mu_eff == pytest.approx(expected, rel=1e-3)
    assert result.systematics.section == pytest.approx(float(mu_from_slope(1e-4, sections[0], F, A)) - expected,
                                                       rel=1e-3)


def test_the_width_definition_systematic():
    t, width = _steady()
    fitted = width * 1.01 ** (t / t[-1])  # the fit's width grows 1% faster
    result = analyse_spreading(t, width, 1.5 * S / width, np.zeros(30), S, A, F, width_fit_m=fitted)
    slope_fit = np.polyfit(t, fitted**3 - fitted[0] ** 3, 1)[0]
    assert result.systematics.width == pytest.approx(float(mu_from_slope(slope_fit, S, F, A)) - result.mu_eff,
                                                     rel=1e-3)
    assert result.systematics.width < 0  # faster spreading, lower friction


def test_measured_series_without_grains_flag_a_changing_section():
    t, width = _steady()
    sections = np.r_[np.full(15, S), np.full(15, 0.95 * S)]
    result = analyse_spreading(t, width, 1.5 * S / width, np.zeros(30), sections, A, F)
    assert result.flag == "section_not_constant" and result.reason.startswith("S(t) changed by -5.0%")


def test_classify_order_and_flags():
    poor = LineFit(1.0, 0.0, 0.5, 0.1, 0.1, 0.1, 0.1, "integrated", 2, 4, 20)
    assert classify(20, 20, poor) == ("poor_fit", "R^2 = 0.500 of W^3 against t is below 0.9")
    good = LineFit(1.0, 0.0, 0.99, 0.1, 0.1, 0.1, 0.1, "integrated", 2, 4, 20)
    assert classify(20, 20, good)[0] == "ok"
    bent = SlopeChange(1.1, 0.8, 0.1, 6)
    flag, reason = classify(20, 20, good, change=bent, packing_drift=0.03)
    assert flag == "not_linear" and "-30%" in reason and "core packing changed by +3.0%" in reason
    assert classify(20, 20, good, volume_drift=-0.03, change=bent)[0] == "section_not_constant"
    assert {classify(20, 20, poor)[0], classify(3, 3, good)[0], classify(20, 3, good)[0]} <= set(FLAGS)
    assert set(USABLE_FLAGS) < set(FLAGS)


def test_mu_from_the_slope_round_trips():
    assert float(mu_from_slope(slope_from_mu(0.5, S, F, A), S, F, A)) == pytest.approx(0.5)


def test_in_fit_names_the_frames_the_line_was_fitted_to():
    # a frame with no width after the transient is not fitted: in_fit says so (callers once rebuilt the mask
    # from transient_end_s and counted it in), and a fit window keeps the first share of the frames after it
    t, width = _series(lambda x: 0.6)
    width[40] = np.nan
    for window in (1.0, 0.5):
        result = analyse_spreading(t, width, 1.5 * S / width, np.zeros(t.size), S, A, F, fit_window=window)
        assert result.in_fit.shape == t.shape and not result.in_fit[40]
        assert int(result.in_fit.sum()) == result.n_frames_fitted
        assert t[result.in_fit].min() == result.transient_end_s
    whole = analyse_spreading(t, width, 1.5 * S / width, np.zeros(t.size), S, A, F)
    assert result.n_frames_fitted < whole.n_frames_fitted
