"""The tribometer: a layer on the shaken tray, pushed along x by a small tilt, drifts; its drift gives mu. Pure
functions.

A body force ``s M g`` along x (a tilt ``s``, ``F/N = s``) makes a Coulomb slider on the tray shaken at ``Gamma``
drift on average at (Eq. (2) of the paper at linear order in ``F/N``, :mod:`physics.theory`)

    v_bar = a omega beta(Gamma/mu) s / mu.

With ``q = Gamma/mu`` this is ``q beta(q) = Gamma v_bar / (a omega s)``: the same ``P = q beta(q)`` whose closed-form
inverse inverts Eq. (8) (:func:`physics.theory.mu_from_slope`, ``dW^3/dt = (18 g S/(pi f)) P``), so
:func:`mu_from_drift` is that inverse with the prefactor of Eq. (8) put back. ``P`` increases strictly with ``q``:
a drift ``v_bar > 0`` gives one ``mu`` in ``(0, Gamma)``; no drift only says ``mu >= Gamma``.

Beyond linear order the slider's own drift (:func:`physics.slider.mean_sliding_velocity`, exact in ``s``) falls
below ``v_bar``: by 0.3% at ``s/mu = 0.07``, 0.5-1% at 0.1-0.14, 2-3% at 0.18-0.24 and 9% at 0.45
(:func:`slider_nonlinearity`). The layer is not a slider (docs/scene.md: its ``v_bar/s`` grows with ``s`` where the
slider's falls), so the linear range of the DEM is measured, not taken from here.

The drift is measured over whole periods (:func:`period_means`, :func:`blocked_mean`); the transient after the
release (a kick in the first period, a compacting layer that drifts faster) is cut where the layer's height has
come within a tolerance of its late value (:func:`transient_end_period`), the kind of test that cuts the droplet's
transient where its profile has come within a tolerance of the parabola (:mod:`physics.measures`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from physics import slider, theory
from physics.errors import DomainError

FloatArray = NDArray[np.float64]

__all__ = ["BlockedMean", "DriftChange", "blocked_mean", "drift_change", "drift_from_mu", "dmu_ddrift",
           "droplet_mu_with_stress_ratio", "mu_from_drift", "period_means", "slider_nonlinearity",
           "stress_ratio_between", "transient_end_period"]

#: Contiguous blocks the periods after the transient are cut into for the drift's error (batch means).
BLOCKS = 4
#: The fewest periods a drift is measured over.
MIN_PERIODS = 8
#: The transient: the layer's centre-of-mass height within this fraction of its late value (the median of the
#: last third of the periods), judged on a running median of :data:`TRANSIENT_WINDOW` periods.
TRANSIENT_TOLERANCE = 0.02
TRANSIENT_WINDOW = 3
#: Periods always cut after the release: the first is a kick (-15 to -20 mm/s measured, with or without tilt).
RELEASE_PERIODS = 2


def _unit_slope_scale(frequency_hz: float, g: float) -> float:
    """Eq. (8)'s prefactor ``18 g S / (pi f)`` for a unit section (m^3/s per m^2)."""
    return 18.0 * g / (math.pi * frequency_hz)


def _check_tilt(tilt: float) -> None:
    if not (math.isfinite(tilt) and tilt > 0):
        raise DomainError(f"tilt = {tilt!r} must be a positive number (F/N, the body force along x over the weight)")


def drift_from_mu(mu: ArrayLike, amplitude_m: float, frequency_hz: float, tilt: float, g: float = 9.81) -> FloatArray:
    """The linear-order drift ``v_bar = a omega beta(Gamma/mu) s / mu`` (m/s) of a Coulomb slider of friction ``mu``
    on a tray shaken at amplitude ``amplitude_m`` (m) and ``frequency_hz`` (Hz), tilted by ``tilt`` = F/N; 0 where
    ``mu >= Gamma``."""
    _check_tilt(tilt)
    mu = np.asarray(mu, dtype=float)
    q = theory.gamma(amplitude_m, frequency_hz, g) / mu
    return amplitude_m * 2.0 * math.pi * frequency_hz * theory.beta(q) * tilt / mu


def _p_scale(amplitude_m: float, frequency_hz: float, tilt: float, g: float) -> float:
    """``P = q beta(q)`` per m/s of drift: ``Gamma / (a omega s)``."""
    return float(theory.gamma(amplitude_m, frequency_hz, g)) / (amplitude_m * 2.0 * math.pi * frequency_hz * tilt)


def mu_from_drift(drift_m_s: ArrayLike, amplitude_m: float, frequency_hz: float, tilt: float,
                  g: float = 9.81) -> FloatArray:
    """The friction coefficient of a drift: the inverse of :func:`drift_from_mu`, in closed form (module docstring).

    Parameters
    ----------
    drift_m_s : array_like
        Mean drift of the layer relative to the tray along the tilt (m/s).
    amplitude_m, frequency_hz : float
        The tray's a (m) and f (Hz).
    tilt : float
        ``s = F/N`` (dimensionless, > 0).
    g : float
        Gravity (m/s^2).

    Returns
    -------
    ndarray
        ``mu`` in ``(0, Gamma)``; NaN where the drift is <= 0 or not finite (no drift only says ``mu >= Gamma``).
    """
    _check_tilt(tilt)
    slope = np.asarray(drift_m_s, dtype=float) * _p_scale(amplitude_m, frequency_hz, tilt, g) \
        * _unit_slope_scale(frequency_hz, g)
    return theory.mu_from_slope(slope, 1.0, frequency_hz, amplitude_m, g)


def dmu_ddrift(drift_m_s: ArrayLike, amplitude_m: float, frequency_hz: float, tilt: float,
               g: float = 9.81) -> FloatArray:
    """``d mu / d v_bar`` (s/m) of :func:`mu_from_drift`, for error bars (negative: a faster drift, less friction)."""
    _check_tilt(tilt)
    scale = _p_scale(amplitude_m, frequency_hz, tilt, g) * _unit_slope_scale(frequency_hz, g)
    slope = np.asarray(drift_m_s, dtype=float) * scale
    return theory.dmu_dslope(slope, 1.0, frequency_hz, amplitude_m, g) * scale


def slider_nonlinearity(gamma_: float, mu: float, tilt: float) -> float:
    """The exact slider's drift over its linear-order drift, minus 1 (dimensionless; negative: the exact slider is
    slower), at ``Gamma``, ``mu`` and ``tilt = F/N < mu`` (:func:`physics.slider.mean_sliding_velocity`)."""
    _check_tilt(tilt)
    if not tilt < mu < gamma_:
        raise DomainError(f"the slider drifts linearly in the tilt only for tilt < mu < Gamma; got tilt = {tilt:g}, "
                          f"mu = {mu:g}, Gamma = {gamma_:g}")
    exact = slider.mean_sliding_velocity(gamma_, mu, tilt)
    linear = float(theory.beta(gamma_ / mu)) * tilt / mu
    return exact / linear - 1.0


def _p(gamma_over_mu: ArrayLike) -> FloatArray:
    q = np.asarray(gamma_over_mu, dtype=float)
    return q * theory.beta(q)


def droplet_mu_with_stress_ratio(mu: float, gamma_: float, stress_ratio: float) -> float:
    """The mu_eff the droplet's inversion of Eq. (8) reads for a layer of friction ``mu`` whose horizontal stress is
    ``stress_ratio`` = K = sigma_xx/sigma_zz times the isotropic one.

    Eq. (8) assumes an isotropic pressure: the push on a column is ``-g h_x`` per unit mass. With ``sigma_xx =
    K sigma_zz`` it is ``K`` times that, and the flux, linear in the push (:func:`drift_from_mu`), ``K`` times the
    isotropic one: ``P(Gamma/mu_eff) = K P(Gamma/mu)`` with ``P(q) = q beta(q)``. K < 1 reads a larger mu_eff; NaN
    where the layer would not spread (``mu >= Gamma``).
    """
    if not (0 < stress_ratio and 0 < mu < gamma_):
        return math.nan
    return gamma_ / _q_from_p(stress_ratio * float(_p(gamma_ / mu)))


def _q_from_p(p: float) -> float:
    """Gamma/mu of ``P = q beta(q)`` (the closed-form inverse of :mod:`physics.theory`, through Eq. (8))."""
    # mu_from_slope(slope, S, f, a) = Gamma / q(P) with P = slope / (18 g S / (pi f)); a unit S and f, and the a
    # that makes Gamma = 1, give q(P) itself
    a = 9.81 / (2.0 * math.pi) ** 2  # Gamma = a w^2 / g = 1 at f = 1 Hz
    return 1.0 / float(theory.mu_from_slope(p * _unit_slope_scale(1.0, 9.81), 1.0, 1.0, a, 9.81))


def stress_ratio_between(mu_eff: float, mu: float, gamma_: float) -> float:
    """The stress ratio K for which a layer of friction ``mu`` spreads as Eq. (8) with ``mu_eff`` says:
    ``K = P(Gamma/mu_eff) / P(Gamma/mu)`` (:func:`droplet_mu_with_stress_ratio` inverted); NaN unless both are
    below Gamma."""
    if not (0 < mu < gamma_ and 0 < mu_eff < gamma_):
        return math.nan
    return float(_p(gamma_ / mu_eff) / _p(gamma_ / mu))


def period_means(t_s: ArrayLike, values: ArrayLike, period_s: float, start_s: float = 0.0) -> FloatArray:
    """The mean of equally spaced samples ``values`` (taken at mid-times ``t_s``, s) over each whole period from
    ``start_s``: element ``k`` is the mean over ``[start_s + k T, start_s + (k + 1) T)``; a last period not whole
    is left out."""
    t, v = (np.asarray(x, dtype=float) for x in (t_s, values))
    if t.shape != v.shape or t.ndim != 1:
        raise DomainError("t_s and values must be 1-d arrays of one length")
    phase = (t - start_s) / period_s
    keep = phase >= 0
    index = np.floor(phase[keep] + 1e-9).astype(int)
    if index.size == 0:
        return np.empty(0)
    spacing = float(np.median(np.diff(t))) if t.size > 1 else period_s
    whole = int(math.floor((t[keep].max() + spacing / 2 - start_s) / period_s + 1e-9))
    sums = np.bincount(index, weights=v[keep], minlength=whole + 1)[:whole]
    counts = np.bincount(index, minlength=whole + 1)[:whole]
    return np.divide(sums, counts, out=np.full(whole, math.nan), where=counts > 0)


@dataclass(frozen=True)
class BlockedMean:
    """The mean of per-period values and its errors: ``stderr`` from :data:`BLOCKS` contiguous blocks (batch means:
    it sees correlations up to a block long), ``stderr_naive`` from the periods as if independent; ``n`` periods."""

    mean: float
    stderr: float
    stderr_naive: float
    n: int

    @property
    def error(self) -> float:
        """The larger of the two errors (NaN when neither is known)."""
        known = [e for e in (self.stderr, self.stderr_naive) if math.isfinite(e)]
        return max(known) if known else math.nan


def blocked_mean(values: ArrayLike, blocks: int = BLOCKS) -> BlockedMean:
    """:class:`BlockedMean` of per-period ``values``: the blocks are the last ``blocks * m`` values cut into
    ``blocks`` runs of ``m = n // blocks`` (the first ``n mod blocks`` periods join only the mean)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    n = int(v.size)
    if n < 2:
        return BlockedMean(float(v.mean()) if n else math.nan, math.nan, math.nan, n)
    naive = float(v.std(ddof=1) / math.sqrt(n))
    m = n // blocks
    if m < 1 or blocks < 2:
        return BlockedMean(float(v.mean()), math.nan, naive, n)
    means = v[n - blocks * m:].reshape(blocks, m).mean(axis=1)
    return BlockedMean(float(v.mean()), float(means.std(ddof=1) / math.sqrt(blocks)), naive, n)


def transient_end_period(height_m: ArrayLike, tolerance: float = TRANSIENT_TOLERANCE,
                         window: int = TRANSIENT_WINDOW, release_periods: int = RELEASE_PERIODS) -> int | None:
    """The first period of the steady drift: where the layer's centre-of-mass height (one value per period, m) has
    come within ``tolerance`` of its late value (the median over the last third of the periods), judged on the
    running median of ``window`` periods centred on it, and at least ``release_periods`` in.

    Returns
    -------
    int or None
        The index of that period; None when the height never settles that close (the layer compacts still).
    """
    z = np.asarray(height_m, dtype=float)
    if not 0 < tolerance < 1:
        raise DomainError(f"tolerance = {tolerance!r} must be in (0, 1) (a relative height)")
    if z.size < 3:
        return None
    late = float(np.nanmedian(z[-max(1, z.size // 3):]))
    deviation = np.abs(z - late) / abs(late)
    half = window // 2
    for k in range(release_periods, z.size):
        near = deviation[max(0, k - half): k + half + 1]
        if float(np.nanmedian(near)) <= tolerance:
            return k
    return None


@dataclass(frozen=True)
class DriftChange:
    """The drift of the first and the last third of the periods, their difference and its size in standard errors
    (the test of a drift linear in time: a displacement that grows as a line has one drift throughout)."""

    first: float
    last: float
    difference: float
    sigmas: float


def drift_change(values: ArrayLike) -> DriftChange:
    """:class:`DriftChange` of per-period drifts ``values`` (each third's mean and its error from its periods'
    scatter)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    third = v.size // 3
    if third < 2:
        return DriftChange(math.nan, math.nan, math.nan, math.nan)
    first, last = v[:third], v[-third:]
    difference = float(last.mean() - first.mean())
    error = math.sqrt(first.var(ddof=1) / third + last.var(ddof=1) / third)
    return DriftChange(float(first.mean()), float(last.mean()), difference,
                       abs(difference) / error if error > 0 else math.inf)
