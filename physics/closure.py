"""The paper's slice balance with the layer's measured inner state in place of isotropy and a Coulomb base.

The paper (Eqs. (5)-(8)): a slice of the layer of height ``h(x)`` is pushed by the difference of the depth-integrated
horizontal stress on its two faces, ``-d/dx int sigma_xx dz``, and held by the floor. With an isotropic, hydrostatic
stress (``sigma_xx = sigma_zz = rho g (h - z)``) the push over the slice's weight is ``F/N = -dh/dx``; with a Coulomb
base at the friction ``mu`` the slice slides on average at ``u = a omega beta(Gamma/mu)/mu F/N`` (Eq. (2), linear in
``F/N``). Mass conservation then gives ``dh/dt = d/dx (U dh^2/dx)``, ``U = a omega beta/(2 mu)``, and
``dW^3/dt = 72 S U = (18 g S/(pi f)) (Gamma/mu) beta(Gamma/mu)`` (Eq. (8), :func:`physics.theory.slope_from_mu`).

The layer's measured inner state changes two steps (docs/results.md, "The closure"):

* the stress is not isotropic: ``sigma_xx = K sigma_zz`` with ``K`` the layer's measured ratio of depth-integrated
  stresses, so ``F/N = -K dh/dx``;
* the base is not a Coulomb slider at the spreading's ``mu``: the floor's own friction is ``mu_b`` (measured), and
  a half layer moves at ``R`` times the speed of a Coulomb slider at ``mu_b`` under its measured mid-plane force
  (the response factor ``R``), ``u = R a omega beta(Gamma/mu_b)/mu_b F/N``.

Both are factors of ``U``, so ``U' = R K a omega beta(Gamma/mu_b) / (2 mu_b)`` and

    dW^3/dt = R K slope_from_mu(mu_b, S, f, a),

and the effective friction it predicts is ``mu_from_slope`` of that slope. Against the measured slope ``s`` the
chain is ``s / slope_from_mu(mu_b) = K R L``: ``L`` (the leftover) is what neither factor explains, 1 when the
closure is complete. Each factor's share of the gap is its part of ``ln(s / slope_from_mu(mu_b))``:
``ln K``, ``ln R`` and ``ln L`` over it, summing to 1.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from physics.theory import dmu_dslope, gamma, mu_from_slope, slope_from_mu

__all__ = ["Closure", "slice_closure"]

NAN = math.nan


@dataclass(frozen=True)
class Closure:
    """The closure of one run (module docstring); slopes in m^3/s, the rest dimensionless. NaN where an input is
    missing (no measured slope: only the prediction)."""

    #: Eq. (8) at the floor's friction mu_b with isotropic stress and a Coulomb base
    basal_slope_m3_s: float
    #: R K times that: the slope the measured inner state predicts from mu_b, and its error
    predicted_slope_m3_s: float
    predicted_slope_stderr: float
    #: the effective friction the predicted slope gives (mu_from_slope), and its error
    predicted_mu: float
    predicted_mu_stderr: float
    #: measured slope over basal_slope_m3_s (< 1 when the layer spreads slower than the slider at mu_b predicts)
    gap: float
    #: gap / (K R): what K and R leave unexplained, and its error (1 when the closure is complete)
    leftover: float
    leftover_stderr: float
    #: the shares of ln(gap) that K, R and the leftover account for (they sum to 1), and the leftover's error
    share_stress: float
    share_response: float
    share_leftover: float
    share_leftover_stderr: float


def _positive(*values: float) -> bool:
    return all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in values)


def _finite_or(value: float, default: float) -> float:
    return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else default


def slice_closure(mu_b: float, stress_ratio: float, response_factor: float, section_m2: float, frequency_hz: float,
                  amplitude_m: float, measured_slope_m3_s: float = NAN, *, mu_b_stderr: float = 0.0,
                  log_product_stderr: float = 0.0, measured_slope_stderr: float = 0.0, g: float = 9.81) -> Closure:
    """The slope the slice balance predicts from ``mu_b`` with the measured ``K`` and ``R``, and what it leaves out.

    Parameters
    ----------
    mu_b : float
        The floor's friction (dimensionless), below ``Gamma`` (else the slider at ``mu_b`` does not spread: NaN).
    stress_ratio : float
        ``K``, the ratio of depth-integrated horizontal to vertical stress (dimensionless), > 0.
    response_factor : float
        ``R``, a half layer's speed over a Coulomb slider's at ``mu_b`` under the same force (dimensionless), > 0.
    section_m2, frequency_hz, amplitude_m : float
        ``S`` (m^2), ``f`` (Hz), ``a`` (m) of the run.
    measured_slope_m3_s : float, optional
        The measured ``dW^3/dt`` (m^3/s); NaN gives the prediction only.
    mu_b_stderr : float
        The error of ``mu_b``.
    log_product_stderr : float
        The error of ``ln(K R)`` (K and R are correlated: measure it jointly, e.g. by a jackknife of the product).
    measured_slope_stderr : float
        The error of the measured slope (m^3/s).
    g : float
        Gravity (m/s^2).

    Returns
    -------
    Closure
        The errors treat the three inputs' errors as independent.
    """
    empty = Closure(*([NAN] * 12))
    gam = float(gamma(amplitude_m, frequency_hz, g))
    if not (_positive(mu_b, stress_ratio, response_factor, section_m2, frequency_hz, amplitude_m) and mu_b < gam):
        return empty
    basal = float(slope_from_mu(mu_b, section_m2, frequency_hz, amplitude_m, g))
    product = stress_ratio * response_factor
    predicted = product * basal
    # d ln(slope) / d mu at mu_b, from the inverse's sensitivity d mu / d slope
    dlog_basal = 1.0 / (basal * float(dmu_dslope(basal, section_m2, frequency_hz, amplitude_m, g)))
    var_basal = (dlog_basal * _finite_or(mu_b_stderr, 0.0)) ** 2
    var_product = _finite_or(log_product_stderr, 0.0) ** 2
    predicted_err = predicted * math.sqrt(var_basal + var_product)
    predicted_mu = float(mu_from_slope(predicted, section_m2, frequency_hz, amplitude_m, g))
    predicted_mu_err = abs(float(dmu_dslope(predicted, section_m2, frequency_hz, amplitude_m, g))) * predicted_err
    if not _positive(measured_slope_m3_s):
        return Closure(basal, predicted, predicted_err, predicted_mu, predicted_mu_err, *([NAN] * 7))
    gap = measured_slope_m3_s / basal
    leftover = gap / product
    var_measured = (_finite_or(measured_slope_stderr, 0.0) / measured_slope_m3_s) ** 2
    log_leftover_err = math.sqrt(var_measured + var_basal + var_product)
    log_gap = math.log(gap)
    shares = ((math.log(stress_ratio) / log_gap, math.log(response_factor) / log_gap, math.log(leftover) / log_gap)
              if log_gap != 0.0 else (NAN, NAN, NAN))
    share_err = log_leftover_err / abs(log_gap) if log_gap != 0.0 else NAN
    return Closure(basal, predicted, predicted_err, predicted_mu, predicted_mu_err, gap, leftover,
                   leftover * log_leftover_err, *shares, share_err)
