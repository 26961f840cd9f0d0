"""Fits of one profile: the paper's polynomial, the second-moment width, the shape deviation."""
from __future__ import annotations

import math

import numpy as np
import pytest

from physics.measures import (PARABOLA_FLATNESS, fit_parabola, parabola_deviation, parabola_profile, profile_moments,
                              second_moment_width, shape_deviation)

X = np.linspace(-0.05, 0.05, 1001)


def test_an_exact_parabola_is_fitted_exactly():
    h = parabola_profile(X, 0.04, 90e-6, centre_m=0.003)
    fit = fit_parabola(X, h)
    assert fit.ok
    assert fit.width_m == pytest.approx(0.04, rel=1e-9)
    assert fit.height_m == pytest.approx(1.5 * 90e-6 / 0.04, rel=1e-9)
    assert fit.centre_m == pytest.approx(0.003, abs=1e-12)
    assert fit.section_m2 == pytest.approx(90e-6, rel=1e-9)
    assert fit.residual_centre < 1e-9 and fit.residual_edge < 1e-9
    c0, c1, c2 = fit.coefficients
    assert c0 + c1 * 0.003 + c2 * 0.003**2 == pytest.approx(fit.height_m)


def test_the_second_moment_width_of_the_parabola_is_its_width():
    width, centre = second_moment_width(X, parabola_profile(X, 0.04, 90e-6, centre_m=-0.002))
    assert width == pytest.approx(0.04, rel=2e-4)  # sampling only
    assert centre == pytest.approx(-0.002, abs=1e-9)


def test_noise_of_two_percent_gives_residuals_of_two_percent():
    rng = np.random.default_rng(7)
    h = parabola_profile(X, 0.04, 90e-6)
    noisy = h + 0.02 * h.max() * rng.standard_normal(X.size)
    fit = fit_parabola(X, noisy)
    assert fit.width_m == pytest.approx(0.04, rel=0.01)
    assert fit.height_m == pytest.approx(h.max(), rel=0.01)
    assert fit.residual_centre == pytest.approx(0.02, rel=0.2)
    assert fit.residual_rms == pytest.approx(0.02, rel=0.2)


@pytest.mark.parametrize("shape, expected", [("parabola", 0.0), ("rectangle", 1.8 / PARABOLA_FLATNESS - 1),
                                             ("roof", 2.4 / PARABOLA_FLATNESS - 1),
                                             ("gaussian", 3.0 / PARABOLA_FLATNESS - 1)])
def test_shape_deviation_tells_the_parabola_from_other_shapes(shape, expected):
    x = np.linspace(-0.1, 0.1, 20001)
    h = {"parabola": np.maximum(1 - (x / 0.02) ** 2, 0), "rectangle": (np.abs(x) < 0.02) * 1.0,
         "roof": np.maximum(1 - np.abs(x) / 0.02, 0), "gaussian": np.exp(-x * x / (2 * 0.01**2))}[shape]
    _, variance, fourth = profile_moments(x, h)
    assert shape_deviation(variance, fourth) == pytest.approx(expected, abs=2e-3)


def test_a_profile_without_a_hump_is_not_fitted():
    assert not fit_parabola(X, np.zeros(X.size)).ok
    valley = 1e-3 * (X / 0.05) ** 2
    assert not fit_parabola(X, valley).ok
    assert math.isnan(fit_parabola(X[:2], [1.0, 2.0]).width_m)


def test_the_parabola_has_no_deviation_and_noise_is_taken_off():
    x = np.linspace(-0.03, 0.03, 101)
    dx = x[1] - x[0]
    h = parabola_profile(x, 0.04, 90e-6, cell_averages=True)
    assert parabola_deviation(x, h, 0.04, float(h.sum() * dx), 0.0) < 1e-6
    rng = np.random.default_rng(5)
    raw, taken_off = [], []
    for _ in range(30):
        noisy = h + 0.04 * h.max() * rng.standard_normal(x.size)
        inside = np.abs(x) < 0.8 * 0.02
        raw.append(float(np.sqrt(np.mean(((noisy - h) / h.max())[inside] ** 2))))
        taken_off.append(parabola_deviation(x, noisy, 0.04, float(noisy.sum() * dx), 0.0))
    assert np.mean(raw) == pytest.approx(0.04, rel=0.1)  # the binning noise alone: twice the 2% tolerance
    assert np.mean(taken_off) < 0.01


def test_a_flat_top_deviates_and_too_few_samples_give_nan():
    x = np.linspace(-0.03, 0.03, 101)
    dx = x[1] - x[0]
    flat = np.where(np.abs(x) < 0.02, 1e-3, 0.0)
    width = float(np.sqrt(20 * (flat * x * x).sum() / flat.sum()))
    assert parabola_deviation(x, flat, width, float(flat.sum() * dx), 0.0) > 0.1
    coarse = np.linspace(-0.03, 0.03, 9)
    assert math.isnan(parabola_deviation(coarse, np.ones(9), 0.04, 1e-4, 0.0))
