"""The W^3 law: slope with an honest error, transient, flags, mu_eff; checked on the continuum model."""
from __future__ import annotations

import math

import numpy as np
import pytest

from physics import continuum
from physics.grid import cell_centres
from physics.measures import LineFit, fit_line
from physics.theory import mu_from_slope, slope_from_mu
from postprocess.spreading import FLAGS, analyse_spreading, classify, local_friction, transient_end_index

A, F, S = 0.39e-3, 28.0, 90e-6  # Fig. 2 of the paper


def test_an_exact_line_has_its_slope_and_no_error():
    t = np.linspace(0, 1, 30)
    line = fit_line(t, 3.0 * t + 1.0)
    assert line.slope == pytest.approx(3.0)
    assert line.intercept == pytest.approx(1.0)
    assert line.r2 == pytest.approx(1.0)
    assert line.slope_stderr < 1e-9


def _ar1(rng: np.random.Generator, n: int, rho: float) -> np.ndarray:
    e = np.empty(n)
    e[0] = rng.standard_normal()
    for i in range(1, n):
        e[i] = rho * e[i - 1] + math.sqrt(1 - rho * rho) * rng.standard_normal()
    return e


def test_the_error_is_honest_about_correlated_frames():
    """With AR(1) noise (rho = 0.8) least squares claims too small an error; the reported one covers."""
    rng = np.random.default_rng(11)
    t = np.linspace(0, 1, 60)
    covered_reported = covered_ols = 0
    trials = 150
    for _ in range(trials):
        y = 2.0 * t + 0.3 * _ar1(rng, t.size, 0.8)
        line = fit_line(t, y, resamples=400)
        covered_reported += abs(line.slope - 2.0) < 2 * line.slope_stderr
        covered_ols += abs(line.slope - 2.0) < 2 * line.slope_stderr_ols
    assert covered_ols / trials < 0.75  # the naive error is overconfident
    assert covered_reported / trials > 0.85
    assert covered_reported > covered_ols


def test_transient_end():
    assert transient_end_index([0.2, 0.15, 0.1, 0.04, 0.02, 0.01, 0.0, 0.01]) == 3
    assert transient_end_index([0.0, 0.01, 0.3, 0.0, 0.01, 0.0, 0.0]) == 0  # one outlier is smoothed away
    assert transient_end_index([0.2, 0.2, 0.2, 0.2, 0.2]) is None
    assert transient_end_index([0.2, 0.0, 0.2, 0.0, 0.2, 0.01]) == 4  # the last deviation above 5% decides


def _prediction(friction, start="roof", times=np.linspace(0, 3, 61)):
    x = cell_centres(0.15, 1500)
    h0 = continuum.roof_profile(x, 0.04, S) if start == "roof" else continuum.rectangle_profile(x, 0.04, S)
    return continuum.spread(x, h0, times, A, F, friction=friction)


def _analyse(pred, min_frames=6):
    height = pred.max_height_m
    _, var, fourth = zip(*(continuum_moments(pred.x_m, h) for h in pred.height_m))
    deviation = [np.nan if v <= 0 else q / v**2 / (15 / 7) - 1 for v, q in zip(var, fourth)]
    return analyse_spreading(pred.t_s, pred.width_m, height, deviation, S, A, F, section_series_m2=pred.section_m2,
                             min_frames=min_frames)


def continuum_moments(x, h):
    total = h.sum()
    c = (x * h).sum() / total
    return c, ((x - c) ** 2 * h).sum() / total, ((x - c) ** 4 * h).sum() / total


@pytest.mark.parametrize("start", ["roof", "rectangle"])
def test_constant_friction_is_recovered_from_the_continuum_model(start):
    pred = _prediction(0.55, start)
    result = _analyse(pred)
    assert result.flag == "ok"
    assert result.transient_end_s > 0  # the start shape is not the parabola
    assert result.mu_eff == pytest.approx(0.55, rel=0.02)
    assert result.mu_eff_stderr < 0.02
    assert result.line.r2 > 0.999
    assert result.w3_slope_m3_s == pytest.approx(float(slope_from_mu(0.55, S, F, A)), rel=0.03)


def test_a_rectangle_takes_longer_to_become_a_parabola_than_a_roof():
    roof, rectangle = _analyse(_prediction(0.55, "roof")), _analyse(_prediction(0.55, "rectangle"))
    assert rectangle.transient_end_s > roof.transient_end_s


def test_local_friction_follows_the_height():
    t = np.linspace(0, 10, 50)
    slope = float(slope_from_mu(0.5, S, F, A))
    width = (0.04**3 + slope * t) ** (1 / 3)
    local = local_friction(t, width, 1.5 * S / width, S, A, F, window_frames=6)
    assert local.mu == pytest.approx(np.full(local.mu.size, 0.5), rel=1e-3)
    assert np.all(np.diff(local.height_m) < 0)


def test_no_spreading_gives_no_number():
    rng = np.random.default_rng(3)
    t = np.linspace(0, 1, 40)
    width = 0.04 * (1 + 0.002 * rng.standard_normal(t.size))
    result = analyse_spreading(t, width, np.full(t.size, 3e-3), np.zeros(t.size), S, A, F)
    assert result.flag == "no_spreading"
    assert math.isnan(result.mu_eff) and math.isnan(result.mu_eff_stderr)
    assert "mu >= Gamma" in result.reason


def test_too_few_frames():
    t = np.linspace(0, 1, 4)
    result = analyse_spreading(t, 0.04 + 0.01 * t, np.full(4, 3e-3), np.zeros(4), S, A, F)
    assert result.flag == "too_few_frames" and math.isnan(result.mu_eff)
    assert result.reason == "4 frames; at least 6 are needed"


@pytest.mark.parametrize("n_frames, flag", [(2, "too_few_frames"), (5, "too_few_frames")])
def test_too_few_frames_give_no_slope_and_no_r2(n_frames, flag):
    t = np.linspace(0, 1, n_frames)
    result = analyse_spreading(t, 0.04 + 0.01 * t, np.full(n_frames, 3e-3), np.zeros(n_frames), S, A, F)
    assert result.flag == flag and result.reason == f"{n_frames} frames; at least 6 are needed"
    assert math.isnan(result.w3_slope_m3_s) and math.isnan(result.w3_slope_stderr) and math.isnan(result.line.r2)
    assert math.isnan(result.mu_eff) and result.n_frames_fitted == n_frames


def test_a_transient_leaving_too_few_frames_gives_no_slope():
    t = np.linspace(0, 1, 20)
    deviation = np.r_[np.full(16, -0.16), np.zeros(4)]
    result = analyse_spreading(t, 0.04 + 0.01 * t, np.full(20, 3e-3), deviation, S, A, F)
    assert result.flag == "transient_only" and result.n_frames_fitted < 6
    assert math.isnan(result.w3_slope_m3_s) and math.isnan(result.line.r2)
    six = np.r_[np.full(14, -0.16), np.zeros(6)]
    fitted = analyse_spreading(t, (0.04**3 + 1e-4 * t) ** (1 / 3), np.full(20, 3e-3), six, S, A, F)
    assert fitted.n_frames_fitted >= 6 and fitted.w3_slope_m3_s > 0 and fitted.line.r2 > 0.99


def test_a_shape_that_never_becomes_a_parabola_is_transient_only():
    t = np.linspace(0, 1, 20)
    deviation = np.r_[np.full(17, -0.16), np.zeros(3)]
    result = analyse_spreading(t, 0.04 + 0.01 * t, np.full(20, 3e-3), deviation, S, A, F)
    assert result.flag == "transient_only" and math.isnan(result.mu_eff)


def test_lost_grains_are_flagged():
    t = np.linspace(0, 1, 20)
    width = (0.04**3 + 1e-4 * t) ** (1 / 3)
    sections = np.r_[np.full(10, S), np.full(10, 0.95 * S)]
    result = analyse_spreading(t, width, 1.5 * S / width, np.zeros(20), S, A, F, section_series_m2=sections)
    assert result.flag == "section_not_constant"
    assert result.reason.startswith("S(t) changed by 5.0%")


def test_a_poor_line_is_flagged():
    line = LineFit(slope=1.0, intercept=0.0, r2=0.5, slope_stderr_ols=0.1, slope_stderr_bootstrap=0.1,
                   block_length=2, n_points=20)
    assert classify(20, 20, line, 0.0) == ("poor_fit", "R^2 = 0.500 of W^3 against t is below 0.9")
    ok = LineFit(1.0, 0.0, 0.99, 0.1, 0.1, 2, 20)
    assert classify(20, 20, ok, 0.0)[0] == "ok"
    assert {classify(20, 20, line, 0.0)[0], classify(3, 3, ok, 0.0)[0]} <= set(FLAGS)


def test_mu_from_the_slope_round_trips():
    assert float(mu_from_slope(slope_from_mu(0.5, S, F, A), S, F, A)) == pytest.approx(0.5)
