"""An event-accurate integrator of the solid slider on a vibrating tray (Fig. 1d of the paper).

The form integrated here
------------------------
A block of mass ``m`` on a tray moving as ``a sin(omega t)``, pushed by a constant force ``F`` and
pressed by ``N = m g``, with Coulomb friction ``mu`` (static = dynamic). In the tray frame the block
feels the inertial force ``m a omega^2 sin(omega t)``. With time in ``1/omega`` and the velocity
``v`` relative to the tray in ``a omega``, and ``Gamma = a omega^2 / g``:

    Gamma dv/dt = Gamma sin t - mu sgn(v) + F/N      while the block slides,
    v = 0                                             while |Gamma sin t + F/N| <= mu (stuck).

The paper's Eq. (1) prints ``Gamma dv/dt = sin t - mu v/|v| + F/N``. That is not dimensionally
consistent with the rest of the paper: its forcing term would make the block start when
``|sin t| > mu`` (a threshold independent of the driving), whereas the text (motion starts at
``|sin t| = mu/Gamma``) and the beta formulas Eqs. (3)-(4) follow from the form above. The tests
check that this form reproduces Eqs. (3)-(4) of :mod:`physics.theory` numerically.

How it is integrated
--------------------
Between events the velocity is known in closed form. With a slip that starts at ``t_s`` with
``v(t_s) = 0``, direction ``sigma = +-1`` and ``b = (F/N - sigma mu)/Gamma``:

    v(t_s + tau) = cos(t_s) (1 - cos tau) + sin(t_s) sin(tau) + b tau.

Stick phases end where ``sin t`` crosses ``(mu - F/N)/Gamma`` upwards (forward start) or
``-(mu + F/N)/Gamma`` downwards (backward start): solved with ``arcsin``. Slips end at the first
zero of ``v`` after ``t_s``: ``v/tau^2`` is scanned on a fine grid (dividing by ``tau^2`` removes the
root at ``tau = 0``, a double root when the slip starts from rest at the threshold) and the bracketed
root is refined with Brent's method to machine precision. A zero of ``v`` either sticks the block
(if the static condition holds there) or reverses the slip. The displacement of each slip is also in
closed form, so the mean velocity over a period has no time-step error at all. This is a route to
beta independent of the formulas in :mod:`physics.theory` (no linearisation in ``F/N``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from physics.errors import ConvergenceError, DomainError

__all__ = ["SliderPhase", "slider_phases", "mean_sliding_velocity", "measure_beta", "sliding_fraction"]

TWO_PI = 2.0 * math.pi
#: Slip durations are scanned on this many points per vibration period (then refined by Brent).
_SCAN_POINTS_PER_PERIOD = 512
_SCAN = np.arange(1, 2 * _SCAN_POINTS_PER_PERIOD + 1) * (TWO_PI / _SCAN_POINTS_PER_PERIOD)


@dataclass(frozen=True)
class SliderPhase:
    """One phase of the slider's motion (times in ``1/omega``, displacement in ``a``).

    ``direction`` is +1 for a forward slip (``v > 0``), -1 for a backward slip, 0 while stuck.
    """

    start: float
    end: float
    direction: int
    displacement: float


def _one_minus_cos(tau: np.ndarray | float) -> np.ndarray | float:
    return 2.0 * np.sin(0.5 * tau) ** 2


def _tau_minus_sin_over_tau2(tau: np.ndarray | float) -> np.ndarray | float:
    """``(tau - sin tau)/tau^2``, Taylor series below tau = 0.5."""
    tau = np.asarray(tau, dtype=float)
    y = tau * tau
    series = tau * (1 / 6 - y * (1 / 120 - y * (1 / 5040 - y * (1 / 362880 - y / 39916800))))
    safe = np.where(tau > 0, tau, 1.0)
    direct = (safe - np.sin(safe)) / (safe * safe)
    return np.where(tau < 0.5, series, direct)


def _velocity_over_tau2(tau: np.ndarray | float, cos_s: float, sin_s: float, a0: float,
                        direction: int) -> np.ndarray | float:
    """``sigma v(t_s + tau) / tau^2``: positive during the slip, zero where it ends."""
    tau = np.asarray(tau, dtype=float)
    one_minus_cos_over_tau2 = np.where(tau < 1e-4, 0.5 - tau * tau / 24.0,
                                       _one_minus_cos(tau) / np.where(tau > 0, tau * tau, 1.0))
    value = cos_s * one_minus_cos_over_tau2 + a0 / tau - sin_s * _tau_minus_sin_over_tau2(tau)
    return direction * value


def _slip(t_s: float, sin_s: float, cos_s: float, a0: float, direction: int) -> tuple[float, float]:
    """Duration and displacement of a slip starting at rest at ``t_s``.

    ``a0`` is the initial acceleration ``dv/dt`` (exactly 0 when the slip starts from a stick).
    """
    values = _velocity_over_tau2(_SCAN, cos_s, sin_s, a0, direction)
    nonpositive = np.flatnonzero(values <= 0.0)
    if nonpositive.size == 0:
        raise DomainError("the slider never stops within two periods: is F/N < mu?")
    k = int(nonpositive[0])
    if k == 0:
        lo, hi = _SCAN[0] * 1e-12, _SCAN[0]
    else:
        lo, hi = _SCAN[k - 1], _SCAN[k]

    def f(tau: float) -> float:
        return float(_velocity_over_tau2(tau, cos_s, sin_s, a0, direction))

    tau = brentq(f, lo, hi, xtol=1e-15, rtol=8.9e-16, maxiter=200) if f(hi) != 0.0 else hi
    tau_minus_sin = tau * tau * float(_tau_minus_sin_over_tau2(tau))
    displacement = (cos_s * tau_minus_sin + a0 * tau * tau / 2.0
                    - sin_s * (tau * tau / 2.0 - float(_one_minus_cos(tau))))
    return tau, displacement


def _next_start(t: float, forward_level: float, backward_level: float) -> tuple[float, int] | None:
    """First time after ``t`` where a stuck block starts to slide, and the direction."""
    candidates: list[tuple[float, int]] = []
    if forward_level < 1.0:  # sin t crosses forward_level upwards at arcsin + 2 pi k
        base = math.asin(forward_level)
        k = math.floor((t - base) / TWO_PI) + 1
        candidates.append((base + k * TWO_PI, +1))
    if backward_level > -1.0:  # sin t crosses backward_level downwards at pi - arcsin + 2 pi k
        base = math.pi - math.asin(backward_level)
        k = math.floor((t - base) / TWO_PI) + 1
        candidates.append((base + k * TWO_PI, -1))
    return min(candidates) if candidates else None


def slider_phases(gamma_: float, mu: float, force_ratio: float, duration: float,
                  start: float = 0.0) -> list[SliderPhase]:
    """Integrate the slider from rest at phase ``start`` for ``duration`` (both in ``1/omega``).

    Parameters
    ----------
    gamma_ : float
        ``Gamma = a omega^2 / g`` (dimensionless).
    mu : float
        Coulomb friction coefficient (dimensionless), > 0.
    force_ratio : float
        ``F/N`` (dimensionless), ``|F/N| < mu``.
    duration : float
        How long to integrate (units of ``1/omega``; one period is ``2 pi``).
    start : float
        Phase of the tray motion at which the block is released at rest (``1/omega``).

    Returns
    -------
    list of SliderPhase
        Consecutive stick and slip phases; the last one may extend past ``start + duration``.
    """
    if not abs(force_ratio) < mu:
        raise DomainError(f"force_ratio={force_ratio!r} must be smaller than mu={mu!r} in magnitude")
    forward_level = (mu - force_ratio) / gamma_
    backward_level = -(mu + force_ratio) / gamma_
    phases: list[SliderPhase] = []
    t = start
    end = start + duration
    stuck = abs(gamma_ * math.sin(t) + force_ratio) <= mu
    direction = 0
    a0 = 0.0
    if not stuck:
        direction = 1 if gamma_ * math.sin(t) + force_ratio > 0 else -1
        a0 = math.sin(t) + (force_ratio - direction * mu) / gamma_
    while t < end:
        if stuck:
            nxt = _next_start(t, forward_level, backward_level)
            if nxt is None:
                phases.append(SliderPhase(t, math.inf, 0, 0.0))
                break
            t_next, direction = nxt
            phases.append(SliderPhase(t, t_next, 0, 0.0))
            t = t_next
            level = forward_level if direction > 0 else backward_level
            sin_s, cos_s, a0 = level, math.cos(t), 0.0  # exactly at the threshold: a0 = 0
            stuck = False
        else:
            sin_s, cos_s = math.sin(t), math.cos(t)
        if not stuck:
            tau, displacement = _slip(t, sin_s, cos_s, a0, direction)
            phases.append(SliderPhase(t, t + tau, direction, displacement))
            t += tau
            push = gamma_ * math.sin(t) + force_ratio
            if abs(push) <= mu:
                stuck = True
            else:
                direction = -direction
                a0 = math.sin(t) + (force_ratio - direction * mu) / gamma_
    return phases


def mean_sliding_velocity(gamma_: float, mu: float, force_ratio: float,
                          max_periods: int = 2000) -> float:
    """Mean velocity of the slider relative to the tray in the periodic steady state.

    With stick phases the motion is exactly periodic from the first start after a stick (a stick
    erases the memory of the past); the mean is taken over one period from there. Without them
    (continuous sliding) the zero crossings converge to a periodic orbit; the mean is taken over the
    last period once the phase of the crossings has converged to 1e-13.

    Parameters
    ----------
    gamma_ : float
        ``Gamma`` (dimensionless).
    mu : float
        Coulomb friction coefficient (dimensionless).
    force_ratio : float
        ``F/N`` (dimensionless), ``|F/N| < mu``.
    max_periods : int
        Give up (:class:`~physics.errors.ConvergenceError`) after this many periods without convergence.

    Returns
    -------
    float
        ``v_bar`` in units of ``a omega``; 0 if the block never moves (``Gamma <= mu - |F/N|``).
    """
    first = slider_phases(gamma_, mu, force_ratio, 4 * TWO_PI)
    if first[0].direction == 0 and math.isinf(first[0].end):
        return 0.0
    # A stick that follows a slip (not the release from rest) makes the motion periodic from its
    # beginning: where the block next starts depends only on the phase of the tray.
    sticks = [p for p in first[1:] if p.direction == 0]
    if sticks:
        begin = sticks[0].start
        window = slider_phases(gamma_, mu, force_ratio, TWO_PI, start=begin)
        return _mean_over(window, begin, begin + TWO_PI)
    # Continuous sliding: the phase of the reversals from backward to forward slip (v = 0, pushed
    # forward) maps onto itself, one period later, and converges linearly to the periodic orbit
    # (slowly at large Gamma/mu, where friction damps little). A few plain iterations bring it
    # close, then the secant method solves  next(theta) - 2 pi - theta = 0  to rounding.
    crossing = next(p.start for before, p in zip(first, first[1:]) if before.direction < 0 < p.direction)

    def cycle(theta: float) -> tuple[float, list[SliderPhase]]:
        phases = slider_phases(gamma_, mu, force_ratio, 1.5 * TWO_PI, start=theta)
        if any(p.direction == 0 for p in phases):
            raise _FoundStick(next(p.start for p in phases if p.direction == 0))
        following = next(p.start for p in phases[1:] if p.direction > 0)
        return following - TWO_PI - theta, phases

    theta = crossing % TWO_PI
    try:
        for _ in range(8):
            drift, _phases = cycle(theta)
            theta = (theta + drift) % TWO_PI
        previous, drift_previous = theta, cycle(theta)[0]
        current = (previous + drift_previous) % TWO_PI
        if current - previous > math.pi:  # keep the two secant points on the same branch
            current -= TWO_PI
        elif previous - current > math.pi:
            current += TWO_PI
        for _ in range(max_periods):
            drift, phases = cycle(current)
            if abs(drift) < 1e-15 or drift == drift_previous:
                return _mean_over(phases, current, current + TWO_PI + drift)
            step = drift * (current - previous) / (drift - drift_previous)
            previous, drift_previous = current, drift
            current = current - step
    except _FoundStick as found:  # the orbit met a stick after all: periodic from there
        window = slider_phases(gamma_, mu, force_ratio, TWO_PI, start=found.time)
        return _mean_over(window, found.time, found.time + TWO_PI)
    raise ConvergenceError(f"no periodic state after {max_periods} periods (Gamma={gamma_}, mu={mu})")


class _FoundStick(Exception):
    def __init__(self, time: float) -> None:
        super().__init__(time)
        self.time = time


def _mean_over(phases: list[SliderPhase], t0: float, t1: float) -> float:
    """Mean velocity over ``[t0, t1]``, which must be made of whole phases (to rounding)."""
    total = 0.0
    for phase in phases:
        if phase.start >= t1 - 1e-9:
            break
        total += phase.displacement
    return total / (t1 - t0)


def measure_beta(gamma_over_mu: float, force_ratio_over_mu: float | None = None) -> float:
    """Measure ``beta(Gamma/mu) = mu v_bar / (F/N)`` on the integrated slider at small ``F/N``.

    Parameters
    ----------
    gamma_over_mu : float
        ``Gamma/mu`` (dimensionless).
    force_ratio_over_mu : float, optional
        ``(F/N)/mu``. By default ``1e-4 min(1, Gamma/mu - 1)``: small against the distance to the
        threshold, where the response stops being linear.

    Returns
    -------
    float
        ``beta`` (dimensionless), exact up to a relative error of order ``(F/N)^2`` (the response
        is odd in ``F/N``).
    """
    if force_ratio_over_mu is None:
        force_ratio_over_mu = 1e-4 * min(1.0, max(gamma_over_mu - 1.0, 0.0))
        if force_ratio_over_mu == 0.0:
            return 0.0
    # Only Gamma/mu and (F/N)/mu matter: take mu = 1.
    return mean_sliding_velocity(gamma_over_mu, 1.0, force_ratio_over_mu) / force_ratio_over_mu



def sliding_fraction(gamma_: float, mu: float, threshold: float = 0.0) -> float:
    """Fraction of a period the slider slides faster than ``threshold`` relative to the tray, in its periodic
    state with no pushing force (``F = 0``: both slips of a period alike, mirrored).

    Parameters
    ----------
    gamma_ : float
        ``Gamma = a omega^2 / g`` (dimensionless), > 0.
    mu : float
        Coulomb friction coefficient (dimensionless), > 0.
    threshold : float
        Count only the time where ``|v| > threshold`` (units of ``a omega``), as a measurement that cannot tell a
        slow slip from a stick does; 0 counts every slip.

    Returns
    -------
    float
        0 when the block never moves (``Gamma <= mu``); with ``threshold = 0``, 1 in continuous sliding
        (``Gamma/mu`` above ``sqrt(1 + pi^2/4)``) and else ``u/pi``, ``u`` the slip duration of Eq. (4) (the tests
        check that against :func:`physics.theory.slip_duration`).
    """
    if not (gamma_ > 0.0 and mu > 0.0 and math.isfinite(gamma_) and math.isfinite(mu)):
        raise DomainError(f"Gamma = {gamma_!r} and mu = {mu!r} must be positive and finite")
    if not (threshold >= 0.0 and math.isfinite(threshold)):
        raise DomainError(f"threshold = {threshold!r} must be a finite number >= 0 (units of a omega)")
    q = gamma_ / mu
    if q <= 1.0:
        return 0.0
    if q * q <= 1.0 + math.pi ** 2 / 4.0:
        # stop/start: the forward slip starts from a stick where sin t = mu/Gamma, with no acceleration
        start = math.asin(1.0 / q)
        duration, _ = _slip(start, 1.0 / q, math.cos(start), 0.0, +1)
    else:
        # continuous sliding: forward slips of half a period, from v = 0 at cos t = pi mu / (2 Gamma)
        start, duration = math.acos(math.pi / (2.0 * q)), math.pi
    if threshold == 0.0:
        return duration / math.pi
    tau = np.linspace(0.0, duration, 100_001)
    velocity = math.cos(start) * _one_minus_cos(tau) + math.sin(start) * np.sin(tau) - tau / q
    return float(duration * np.mean(velocity > threshold) / math.pi)
