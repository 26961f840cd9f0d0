"""The closure of the slice balance (physics.closure) on inputs with a known answer."""
from __future__ import annotations

import math

import pytest

from physics.closure import slice_closure
from physics.theory import gamma, mu_from_slope, slope_from_mu

A, F, S = 0.39e-3, 28.0, 24e-6  # the demo point


def test_isotropy_and_a_coulomb_base_give_back_eq_8_at_mu_b():
    mu_b = 0.37
    basal = float(slope_from_mu(mu_b, S, F, A))
    c = slice_closure(mu_b, 1.0, 1.0, S, F, A, basal)
    assert c.basal_slope_m3_s == pytest.approx(basal) and c.predicted_slope_m3_s == pytest.approx(basal)
    assert c.predicted_mu == pytest.approx(mu_b, rel=1e-9)
    assert c.gap == pytest.approx(1.0) and c.leftover == pytest.approx(1.0)


def test_a_gap_made_of_known_factors_is_taken_apart():
    mu_b, k, r, left = 0.37, 0.5, 0.62, 1.08
    basal = float(slope_from_mu(mu_b, S, F, A))
    measured = k * r * left * basal
    c = slice_closure(mu_b, k, r, S, F, A, measured)
    assert c.predicted_slope_m3_s == pytest.approx(k * r * basal)
    assert c.predicted_mu == pytest.approx(float(mu_from_slope(k * r * basal, S, F, A)))
    assert c.gap == pytest.approx(k * r * left) and c.leftover == pytest.approx(left)
    log_gap = math.log(k * r * left)
    assert c.share_stress == pytest.approx(math.log(k) / log_gap)
    assert c.share_response == pytest.approx(math.log(r) / log_gap)
    assert c.share_leftover == pytest.approx(math.log(left) / log_gap)
    assert c.share_stress + c.share_response + c.share_leftover == pytest.approx(1.0)
    # the shares are of ln(gap): K closes more of it than R here
    assert c.share_stress > c.share_response > 0 > c.share_leftover


def test_the_errors_add_in_quadrature_on_a_log_scale():
    mu_b, k, r = 0.37, 0.5, 0.62
    basal = float(slope_from_mu(mu_b, S, F, A))
    measured = k * r * basal
    c = slice_closure(mu_b, k, r, S, F, A, measured, log_product_stderr=0.05, measured_slope_stderr=0.03 * measured)
    assert c.leftover_stderr == pytest.approx(math.hypot(0.05, 0.03), rel=1e-9)
    assert c.predicted_slope_stderr == pytest.approx(0.05 * k * r * basal, rel=1e-9)
    # mu_b's error moves the slider's slope: d ln(slope)/d mu by finite differences
    h = 1e-6
    dlog = (math.log(float(slope_from_mu(mu_b + h, S, F, A))) - math.log(float(slope_from_mu(mu_b - h, S, F, A)))) / (2 * h)
    c2 = slice_closure(mu_b, k, r, S, F, A, measured, mu_b_stderr=0.01)
    assert c2.leftover_stderr == pytest.approx(abs(dlog) * 0.01, rel=1e-4)
    assert c2.predicted_mu_stderr > 0 and c2.share_leftover_stderr == pytest.approx(
        c2.leftover_stderr / c2.leftover / abs(math.log(c2.gap)), rel=1e-9)


def test_without_a_measured_slope_only_the_prediction_and_nothing_where_the_slider_does_not_spread():
    c = slice_closure(0.37, 0.5, 0.6, S, F, A)
    assert math.isfinite(c.predicted_slope_m3_s) and math.isnan(c.gap) and math.isnan(c.leftover)
    above = float(gamma(A, F)) + 0.01  # mu_b above Gamma: no slope to scale
    assert math.isnan(slice_closure(above, 0.5, 0.6, S, F, A, 1e-5).predicted_slope_m3_s)
    assert math.isnan(slice_closure(0.37, math.nan, 0.6, S, F, A, 1e-5).leftover)
    assert math.isnan(slice_closure(0.37, 0.5, -0.1, S, F, A, 1e-5).leftover)
