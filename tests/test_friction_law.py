"""The friction law across runs (Eq. (9), mu_P(I), zeta, Eq. (10)) against synthetic runs with known parameters.

The synthetic runs (tests/lawsynth.py) are drawn from Eq. (9) through Eq. (8) with a seed offset per
run and AR(1) width noise between frames (lag-1 0.9, as the DEM's widths show): the fit must find the
parameters within its stated errors, its errors must be honest over many draws, and a case the runs
cannot pin must end with the parameter left out and the reason, never with a diverged number.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import curve_fit

from lawsynth import D, Truth, campaign, frames
from physics.frictionlaws import height_friction
from postprocess.law import gls
from postprocess.law.noise import estimate_frame_noise, window_covariance
from postprocess.law.height import RunWindows, fit_height_law_across, independent_windows
from postprocess.law.inertial import equation_10, fit_deep_parabola, zeta_points
from postprocess.spreading import local_friction
from physics.theory import inertial_number

TRUTH = Truth()


def _z_scores(law, truth: Truth = TRUTH) -> list[float]:
    z = [(law.mu_0.value - truth.mu_0) / law.mu_0.stderr, (law.n_grains.value - truth.n_grains) / law.n_grains.stderr]
    for key, estimate in law.mu_inf.items():
        z.append((estimate.value - truth.mu_inf(float(key[1:]) * 1e-3, 28.0)) / estimate.stderr)
    return z


def test_independent_windows_share_no_frame_and_give_the_law_without_noise():
    a, f, start = 0.39e-3, 28.0, 10.0
    section = 24e-6 * (start / 5) ** 2
    t, w, h = frames(a, f, section, start, TRUTH.mu_inf(a, f), TRUTH, np.random.default_rng(0), width_noise=0.0,
                     height_noise=0.0)
    windows = independent_windows(t, w, h, section, a, f)
    groups = windows.frames.groups
    assert sum(g.size for g in groups) == t.size and np.array_equal(np.concatenate(groups), np.arange(t.size))
    assert windows.mu.size == t.size // windows.frames_per_window == 6
    expected = height_friction(windows.height_m, TRUTH.mu_inf(a, f), TRUTH.mu_0, TRUTH.n_grains, D)
    assert np.max(np.abs(windows.mu - expected)) < 2e-4


def test_the_frame_noise_is_measured_from_the_widths():
    """rho from the lag-1 ratio pooled over 8 runs; sigma per run (a slow wobble has few independent samples)."""
    rng = np.random.default_rng(3)
    for rho, tolerance in ((0.0, 0.15), (0.9, 0.35)):
        runs = campaign(TRUTH, rng, width_rho=rho, width_noise=0.002)
        noise = estimate_frame_noise([r.windows.frames for r in runs])
        assert noise.rho == pytest.approx(rho, abs=0.08)
        assert np.median(noise.sigma) == pytest.approx(0.002, rel=tolerance)


def test_the_window_covariance_is_what_repeated_noise_gives():
    """Windows that share no frame are still correlated when the widths wobble slowly; the model says by how much."""
    a, f, start, rho, sigma = 0.39e-3, 28.0, 6.0, 0.9, 0.002
    section = 24e-6 * (start / 5) ** 2
    rng = np.random.default_rng(5)
    draws = []
    for _ in range(400):
        t, w, h = frames(a, f, section, start, TRUTH.mu_inf(a, f), TRUTH, rng, width_noise=sigma, width_rho=rho)
        draws.append(independent_windows(t, w, h, section, a, f).mu)
    measured = np.cov(np.array(draws).T)
    t, w, h = frames(a, f, section, start, TRUTH.mu_inf(a, f), TRUTH, rng, width_noise=0.0)
    model = window_covariance(independent_windows(t, w, h, section, a, f).frames, rho, sigma)
    assert np.diag(measured) == pytest.approx(np.diag(model), rel=0.2)
    neighbours = np.diag(measured, 1) / np.sqrt(np.diag(measured)[:-1] * np.diag(measured)[1:])
    predicted = np.diag(model, 1) / np.sqrt(np.diag(model)[:-1] * np.diag(model)[1:])
    assert np.all(neighbours < -0.1), "slowly wobbling widths make neighbouring windows anti-correlated"
    assert neighbours == pytest.approx(predicted, abs=0.1)


def test_the_law_finds_known_parameters_within_its_errors():
    runs = campaign(TRUTH, np.random.default_rng(11), replicates=2, run_scatter=0.01)
    law = fit_height_law_across(runs)
    assert law.level == "free" and law.mu_0.status == law.n_grains.status == "fitted"
    assert max(abs(z) for z in _z_scores(law)) < 3
    assert law.mu_0.stderr < 0.05 and law.n_grains.stderr < 0.3 * law.n_grains.value
    assert law.noise["frame_correlation"] == pytest.approx(0.9, abs=0.1)
    assert law.noise["run_scatter"] == pytest.approx(0.01, abs=0.007)
    assert law.trend_verdict.startswith("mu rises with H: thin layers have less friction")


def _naive_z_scores(runs: list[RunWindows], seed_runs) -> list[float]:
    """Eq. (9) by least squares on the overlapping local windows, as if they were independent."""
    heights, mus, conditions = [], [], []
    keys = list(dict.fromkeys(r.condition for r in runs))
    for run, (t, w, h, section, a) in zip(runs, seed_runs):
        local = local_friction(t, w, h, section, a, 28.0)
        heights.append(local.height_m / D)
        mus.append(local.mu)
        conditions.append(np.full(local.mu.size, keys.index(run.condition)))
    x, y, c = np.concatenate(heights), np.concatenate(mus), np.concatenate(conditions)

    def model(_, mu_0, n_grains, *mu_inf):
        return np.asarray(mu_inf)[c] + (mu_0 - np.asarray(mu_inf)[c]) * np.exp(-x / n_grains)

    values, cov = curve_fit(model, x, y, p0=[0.4, 7.0] + [0.6] * len(keys))
    errors = np.sqrt(np.diag(cov))
    truth = [TRUTH.mu_0, TRUTH.n_grains] + [TRUTH.mu_inf(float(k[1:]) * 1e-3, 28.0) for k in keys]
    return list((values - np.array(truth)) / errors)


def _draw(seed: int) -> tuple[list[RunWindows], list[tuple]]:
    rng = np.random.default_rng(1000 + seed)
    raw, runs = [], []
    for a_mm in (0.25, 0.39, 0.55, 0.75):
        a = a_mm * 1e-3
        for start in (6.0, 16.0):
            section = 24e-6 * (start / 5.0) ** 2
            for rep in range(2):
                t, w, h = frames(a, 28.0, section, start, TRUTH.mu_inf(a, 28.0), TRUTH, rng,
                                 run_offset=0.01 * rng.standard_normal())
                raw.append((t, w, h, section, a))
                runs.append(RunWindows(f"a{a_mm}_H{start}_r{rep}", f"a{a_mm}", D,
                                       independent_windows(t, w, h, section, a, 28.0), f"a{a_mm}_H{start}"))
    return runs, raw


@pytest.mark.slow
def test_the_error_bars_are_honest_over_many_campaigns():
    """24 synthetic campaigns (4 amplitudes x 2 sections x 2 seeds, seed offsets of 0.01, slow width noise):
    the stated errors cover the truth as normal errors do; a naive fit of the overlapping windows does not."""
    z, naive = [], []
    for seed in range(24):
        runs, raw = _draw(seed)
        law = fit_height_law_across(runs)
        assert law.level == "free"
        z += _z_scores(law)
        naive += _naive_z_scores(runs, raw)
    z, naive = np.array(z), np.array(naive)
    assert 0.75 < np.std(z) < 1.3, np.std(z)
    assert np.mean(np.abs(z) < 2) > 0.88
    # measured: mean -0.31, sd 0.97, 95% within 2 sigma; N comes out ~0.3 sigma low (rho is estimated ~0.05 low)
    assert abs(np.mean(z)) < 0.45
    assert np.std(naive) > 1.8, "treating overlapping windows as independent understates the errors"


def test_the_paper_like_case_that_diverges_leaves_n_out_and_says_why():
    """A thin layer (H from 8.4 to 3.9 d, one run): a free fit runs N to its bound and mu_inf to nonsense."""
    rng = np.random.default_rng(2)
    a, f, start = 0.39e-3, 28.0, 8.6
    section = 90e-6
    t, w, h = frames(a, f, section, start, 0.62, TRUTH, rng, width_noise=0.004, width_rho=0.0, duration_s=2.8)
    windows = independent_windows(t, w, h, section, a, f)
    law = fit_height_law_across([RunWindows("paper-like", "a0.39", D, windows)])
    free = law.attempts[0]
    assert free.level == "free" and not free.accepted
    assert "n_grains" in free.reason and ("not pinned" in free.reason or "bound" in free.reason)
    assert law.level == "paper_n"
    assert law.n_grains.status == "assumed" and law.n_grains.value == 7.8
    assert "not pinned by these runs" in law.n_grains.reason and "free:" in law.n_grains.reason
    assert law.mu_0.status == "fitted" and "given N = 7.8" in law.mu_0.reason
    assert abs(law.mu_0.value - 0.37) < 3 * law.mu_0.stderr
    assert abs(law.mu_inf["a0.39"].value - 0.62) < 3 * law.mu_inf["a0.39"].stderr


def test_too_narrow_a_range_of_heights_fits_no_height_law():
    rng = np.random.default_rng(4)
    runs = []
    for a_mm in (0.3, 0.5):
        a = a_mm * 1e-3
        t, w, h = frames(a, 28.0, 200e-6, 12.0, TRUTH.mu_inf(a, 28.0), TRUTH, rng, duration_s=0.08)
        runs.append(RunWindows(f"a{a_mm}", f"a{a_mm}", D, independent_windows(t, w, h, 200e-6, a, 28.0)))
    law = fit_height_law_across(runs)
    assert law.height_span_d[1] - law.height_span_d[0] < 1.0
    assert law.level == "height_independent"
    assert not law.mu_0.known and not law.n_grains.known and "too narrow for a height law" in law.mu_0.reason
    assert not law.trend.known and "too narrow for a trend" in law.trend_verdict
    assert law.noise["run_scatter_estimated"] is False  # one run per condition: no replicate to measure it
    for a_mm in (0.3, 0.5):
        estimate = law.mu_inf[f"a{a_mm}"]
        mean_height = float(np.mean(runs[0].windows.height_m))
        expected = height_friction(mean_height, TRUTH.mu_inf(a_mm * 1e-3, 28.0), TRUTH.mu_0, TRUTH.n_grains, D)
        assert abs(estimate.value - expected) < 3 * estimate.stderr + 0.01


def test_thin_layers_with_more_friction_are_called_the_opposite_of_the_paper():
    """The DEM's trend (the notes: local mu rises as the layer thins): mu_0 above mu_inf."""
    truth = Truth(mu_0=0.9, n_grains=4.0)
    runs = campaign(truth, np.random.default_rng(6), amplitudes_mm=(0.3, 0.5), starts_d=(4.0, 8.0))
    law = fit_height_law_across(runs)
    assert law.trend.value < -2 * law.trend.stderr
    assert "the opposite of the paper" in law.trend_verdict


def _inertial(key: str) -> float:
    return float(inertial_number(float(key[1:]) * 1e-3, 28.0, D))


def test_the_parabola_through_mu_inf_recovers_the_paper_s():
    runs = campaign(TRUTH, np.random.default_rng(8), amplitudes_mm=(0.2, 0.3, 0.4, 0.55, 0.7, 0.85),
                    replicates=1)
    law = fit_height_law_across(runs)
    parabola = fit_deep_parabola(law, {k: _inertial(k) for k in law.conditions})
    assert parabola.level == "free"
    for estimate, truth in ((parabola.peak, 0.67), (parabola.curvature, 0.22), (parabola.peak_inertial_number, 1.5)):
        assert estimate.status == "fitted" and abs(estimate.value - truth) < 3 * estimate.stderr
    assert parabola.p_value > 0.01 and "consistent with a parabola" in parabola.verdict
    eq10 = equation_10(law, parabola)
    assert eq10["complete"] and set(eq10["parameters"]) == {"mu_0", "n_grains", "peak", "curvature",
                                                            "peak_inertial_number"}


def test_three_conditions_hold_the_paper_s_shape_and_fit_its_level():
    runs = campaign(TRUTH, np.random.default_rng(9), amplitudes_mm=(0.25, 0.39, 0.55))
    law = fit_height_law_across(runs)
    parabola = fit_deep_parabola(law, {k: _inertial(k) for k in law.conditions})
    assert parabola.level == "paper_shape"
    assert parabola.curvature.status == "assumed" and "fewer than 4" in parabola.curvature.reason
    assert abs(parabola.peak.value - 0.67) < 3 * parabola.peak.stderr
    assert "consistent with the paper's parabola" in parabola.verdict
    assert not equation_10(law, parabola)["complete"]


def test_zeta_follows_its_law_within_errors():
    runs = campaign(TRUTH, np.random.default_rng(10), replicates=1)
    law = fit_height_law_across(runs)
    zeta = zeta_points(law)
    assert not zeta.left_out and zeta.zeta.size == law.points.n
    expected = -np.expm1(-zeta.height_d / law.n_grains.value)
    chi2 = np.mean(((zeta.zeta - expected) / zeta.stderr) ** 2)
    assert 0.3 < chi2 < 2.0


def test_zeta_is_left_out_without_a_height_law():
    rng = np.random.default_rng(4)
    t, w, h = frames(0.39e-3, 28.0, 200e-6, 12.0, 0.6, TRUTH, rng, duration_s=0.08)
    law = fit_height_law_across([RunWindows("r", "c", D, independent_windows(t, w, h, 200e-6, 0.39e-3, 28.0))])
    zeta = zeta_points(law)
    assert zeta.zeta.size == 0 and "do not pin" in zeta.reason


def test_a_campaign_without_windows_fits_nothing_and_says_so():
    empty = independent_windows(np.arange(4.0), np.ones(4), np.ones(4), 1e-5, 1e-3, 28.0)
    law = fit_height_law_across([RunWindows("r", "c", D, empty)])
    assert law.level == "none" and law.excluded == {"r": "no independent window of its fitted frames"}
    assert not law.mu_0.known and math.isnan(law.mu_0.value)


def test_the_covariance_blocks_of_equal_runs_are_batched():
    """Many runs cost a few numpy calls: 200 runs of 6 windows fit in one group."""
    blocks = tuple(np.eye(6) * 1e-4 for _ in range(200))
    points = gls.Points(mu=np.full(1200, 0.6), height_d=np.tile(np.linspace(3, 8, 6), 200),
                           condition=np.zeros(1200, dtype=np.int64), run=np.repeat(np.arange(200), 6),
                           run_blocks=blocks, n_conditions=1)
    assert len(gls._Metric(points, 0.0).groups) == 1
