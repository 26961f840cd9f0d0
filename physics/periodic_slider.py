"""A Coulomb slider on the vibrating tray under a driving force and a normal force that vary with the tray's phase.

The response factor of a half layer (:mod:`physics.closure`, docs/results.md) compares the half's measured motion
with this slider's under the half's measured forces. Phase ``phi = omega t`` from the release, velocity ``v``
relative to the tray in ``a omega``, forces in units of the block's weight ``M g``; the tray moves as
``a (cos phi - 1)`` (the decks' convention), so the block feels the pseudo-force ``+M a omega^2 cos phi``:

    dv/dphi = cos phi + (f(phi) - mu n(phi) sgn v) / Gamma     while it slides,
    v = 0                                                      while |Gamma cos phi + f(phi)| <= mu n(phi).

``f`` (driving force over weight) and ``n`` (normal force over weight, 1 for a block on a flat floor) are periodic,
given as samples at equally spaced phases and used as their trigonometric interpolants
(:class:`PeriodicForce`), whose first and second antiderivatives are in closed form: between events ``v`` and the
displacement are exact. A slip ends at the first zero of ``v`` (scanned on :data:`SCAN_POINTS_PER_PERIOD` points a
period, refined by Brent's method); there the block sticks if the static condition holds, else slips back. For a
constant ``f`` and ``n = 1`` this is :func:`physics.slider.mean_sliding_velocity`'s slider with the tray's phase
shifted, and the two agree (tests/test_periodic_slider.py).
"""
from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from physics.errors import ConvergenceError, DomainError

__all__ = ["PeriodicForce", "periodic_mean_velocity"]

TWO_PI = 2.0 * math.pi
#: Slip ends and stick ends are scanned on this many points a period, then refined by Brent's method.
SCAN_POINTS_PER_PERIOD = 512
_SCAN = np.arange(1, 2 * SCAN_POINTS_PER_PERIOD + 1) * (TWO_PI / SCAN_POINTS_PER_PERIOD)
#: The steady state is reached when the mean velocity of one period differs from the last one's by less than this.
STEADY_TOLERANCE = 1e-7
FloatArray = NDArray[np.float64]


class PeriodicForce:
    """The trigonometric interpolant of samples at the phases ``2 pi k / n`` (k = 0..n-1), with its first and second
    antiderivatives in closed form.

    Parameters
    ----------
    samples : array_like
        One period of values at equally spaced phases, the first at phase ``offset`` (any unit; here: a force over a
        weight).
    harmonics : int, optional
        Keep only the mean and the first ``harmonics`` harmonics (all by default).
    offset : float
        The phase of the first sample (rad).
    """

    def __init__(self, samples: ArrayLike, harmonics: int | None = None, offset: float = 0.0) -> None:
        values = np.atleast_1d(np.asarray(samples, dtype=float))
        if values.ndim != 1 or values.size == 0 or not np.all(np.isfinite(values)):
            raise DomainError(f"samples must be a non-empty 1-d array of finite numbers, got {values!r}")
        n = values.size
        coefficients = np.fft.rfft(values) / n
        if harmonics is not None:
            coefficients = coefficients[:harmonics + 1]
        self.mean = float(coefficients[0].real)
        amplitude = 2.0 * coefficients[1:]
        if n % 2 == 0 and coefficients.size == n // 2 + 1:
            amplitude[-1] *= 0.5  # the Nyquist term is counted once
        self._k = np.arange(1, coefficients.size, dtype=float)
        self._cos = amplitude.real
        self._sin = -amplitude.imag
        self.offset = float(offset)

    @classmethod
    def constant(cls, value: float) -> "PeriodicForce":
        """A constant ``value``."""
        return cls([float(value)])

    def __call__(self, phi: ArrayLike) -> FloatArray:
        x = (np.asarray(phi, dtype=float)[..., None] - self.offset) * self._k
        return self.mean + (self._cos * np.cos(x) + self._sin * np.sin(x)).sum(-1)

    def integral(self, phi: ArrayLike) -> FloatArray:
        """The antiderivative (mean term ``mean * phi``)."""
        p = np.asarray(phi, dtype=float)
        x = (p[..., None] - self.offset) * self._k
        return self.mean * p + ((self._cos * np.sin(x) - self._sin * np.cos(x)) / self._k).sum(-1)

    def double_integral(self, phi: ArrayLike) -> FloatArray:
        """The antiderivative of :meth:`integral`."""
        p = np.asarray(phi, dtype=float)
        x = (p[..., None] - self.offset) * self._k
        return 0.5 * self.mean * p * p - ((self._cos * np.cos(x) + self._sin * np.sin(x)) / self._k ** 2).sum(-1)


def _as_force(value: PeriodicForce | float | ArrayLike) -> PeriodicForce:
    if isinstance(value, PeriodicForce):
        return value
    return PeriodicForce(value)


class _Slider:
    """The slider's closed forms for one ``Gamma, mu, f, n``, with the coefficients of both slip directions
    combined once (the scans and Brent's method call them thousands of times)."""

    def __init__(self, gamma_: float, mu: float, force: PeriodicForce, normal: PeriodicForce) -> None:
        if force._k.size and normal._k.size and force.offset != normal.offset:
            raise DomainError(f"the force and the normal force must be sampled at the same phases (offsets "
                              f"{force.offset:g} and {normal.offset:g})")
        self.gamma, self.mu = gamma_, mu
        self.offset = force.offset if force._k.size else normal.offset
        size = max(force._k.size, normal._k.size)
        self.k = np.arange(1, size + 1, dtype=float)

        def padded(values: FloatArray) -> FloatArray:
            return np.concatenate([values, np.zeros(size - values.size)])

        self.f_mean, self.f_cos, self.f_sin = force.mean, padded(force._cos), padded(force._sin)
        self.n_mean, self.n_cos, self.n_sin = normal.mean, padded(normal._cos), padded(normal._sin)
        # per direction s: G = sin phi + m phi + sum(g_sin sin kx + g_cos cos kx), D = -cos phi + m phi^2/2 + sum(...)
        self.terms: dict[int, tuple[float, FloatArray, FloatArray, FloatArray, FloatArray]] = {}
        for direction in (1, -1):
            m = (self.f_mean - direction * mu * self.n_mean) / gamma_
            c = (self.f_cos - direction * mu * self.n_cos) / gamma_
            d = (self.f_sin - direction * mu * self.n_sin) / gamma_
            self.terms[direction] = (m, c / self.k, -d / self.k, -d / self.k ** 2, -c / self.k ** 2)

    def _trig(self, phi: float | FloatArray) -> tuple[FloatArray, FloatArray]:
        x = (np.asarray(phi, dtype=float)[..., None] - self.offset) * self.k
        return np.sin(x), np.cos(x)

    def push(self, phi: float | FloatArray) -> FloatArray:
        """Gamma cos phi + f: the force that friction must hold, over the weight."""
        sin, cos = self._trig(phi)
        return self.gamma * np.cos(phi) + self.f_mean + cos @ self.f_cos + sin @ self.f_sin

    def normal(self, phi: float | FloatArray) -> FloatArray:
        sin, cos = self._trig(phi)
        return self.n_mean + cos @ self.n_cos + sin @ self.n_sin

    def free(self, phi: float | FloatArray) -> FloatArray:
        """Where the block cannot stay stuck."""
        sin, cos = self._trig(phi)
        push = self.gamma * np.cos(phi) + self.f_mean + cos @ self.f_cos + sin @ self.f_sin
        return np.abs(push) > self.mu * (self.n_mean + cos @ self.n_cos + sin @ self.n_sin)

    def hold_margin(self, phi: float) -> float:
        """|Gamma cos phi + f| - mu n: positive where the block cannot stay stuck."""
        sin, cos = self._trig(phi)
        push = self.gamma * math.cos(phi) + self.f_mean + float(cos @ self.f_cos + sin @ self.f_sin)
        return abs(push) - self.mu * (self.n_mean + float(cos @ self.n_cos + sin @ self.n_sin))

    def velocity_primitive(self, phi: float | FloatArray, direction: int) -> FloatArray:
        """G with v(phi) = G(phi) - G(phi0) during a slip of this direction that starts at phi0 from rest."""
        m, g_sin, g_cos, _, _ = self.terms[direction]
        sin, cos = self._trig(phi)
        return np.sin(phi) + m * np.asarray(phi, dtype=float) + sin @ g_sin + cos @ g_cos

    def displacement_primitive(self, phi: float | FloatArray, direction: int) -> FloatArray:
        """The antiderivative of :meth:`velocity_primitive`."""
        m, _, _, d_sin, d_cos = self.terms[direction]
        sin, cos = self._trig(phi)
        p = np.asarray(phi, dtype=float)
        return -np.cos(phi) + 0.5 * m * p * p + sin @ d_sin + cos @ d_cos


def _next_start(slider: _Slider, phi: float) -> float | None:
    """The first phase after ``phi`` (within two periods) where a stuck block starts to slide, or None."""
    grid = phi + _SCAN
    free = slider.free(grid)
    if not free.any():
        return None
    k = int(np.argmax(free))
    low = phi if k == 0 else float(grid[k - 1])
    return float(brentq(slider.hold_margin, low, float(grid[k]), xtol=1e-14)) + 1e-12


def _slip_end(slider: _Slider, phi: float, direction: int) -> float:
    """Where a slip of ``direction`` that starts at ``phi`` with v = 0 ends (the first zero of v)."""
    start = float(slider.velocity_primitive(phi, direction))
    grid = phi + _SCAN
    v = direction * (slider.velocity_primitive(grid, direction) - start)
    ended = np.flatnonzero(v <= 0.0)
    if ended.size == 0:
        raise ConvergenceError(f"a slip longer than two periods (Gamma = {slider.gamma:g}, mu = {slider.mu:g}): the "
                               f"driving force exceeds friction on average")
    k = int(ended[0])
    low = phi + 1e-12 if k == 0 else float(grid[k - 1])
    return float(brentq(lambda x: direction * (float(slider.velocity_primitive(x, direction)) - start), low,
                        float(grid[k]), xtol=1e-14))


def periodic_mean_velocity(gamma_: float, mu: float, force: PeriodicForce | float | ArrayLike,
                           normal: PeriodicForce | float | ArrayLike = 1.0, *, min_periods: int = 4,
                           max_periods: int = 400) -> float:
    """The slider's mean velocity relative to the tray in its periodic steady state (module docstring).

    The block starts at rest at phase 0; its displacement is summed period by period (slip by slip, exactly) until
    two successive periods agree within :data:`STEADY_TOLERANCE` (after at least ``min_periods`` periods).

    Parameters
    ----------
    gamma_ : float
        ``Gamma = a omega^2 / g`` (dimensionless), > 0.
    mu : float
        Coulomb friction coefficient (dimensionless), > 0.
    force, normal : PeriodicForce, float or array_like
        The driving force and the normal force over the block's weight, as functions of the phase (samples at
        equally spaced phases from 0, or a constant); ``normal`` must stay positive.
    min_periods, max_periods : int
        At least / at most this many periods (:class:`~physics.errors.ConvergenceError` beyond the latter).

    Returns
    -------
    float
        ``v_bar`` in units of ``a omega``; 0 if the block never moves.
    """
    if not (gamma_ > 0 and mu > 0 and math.isfinite(gamma_) and math.isfinite(mu)):
        raise DomainError(f"gamma_ = {gamma_!r} and mu = {mu!r} must be positive and finite")
    slider = _Slider(float(gamma_), float(mu), _as_force(force), _as_force(normal))
    if np.any(slider.normal(np.linspace(0.0, TWO_PI, 64)) <= 0.0):
        raise DomainError("the normal force must stay positive over the period")
    travelled: dict[int, float] = {}
    phi, direction = 0.0, 0
    if slider.free(0.0):
        direction = 1 if float(slider.push(0.0)) > 0 else -1
    checked = 0
    while phi < max_periods * TWO_PI:
        if direction == 0:
            start = _next_start(slider, phi)
            if start is None:
                return 0.0  # stuck for two whole periods of a periodic drive: stuck for ever
            phi = start
            direction = 1 if float(slider.push(phi)) > 0 else -1
        stop = _slip_end(slider, phi, direction)
        level = float(slider.velocity_primitive(phi, direction))
        for period in range(int(phi // TWO_PI), int(stop // TWO_PI) + 1):
            low, high = max(phi, period * TWO_PI), min(stop, (period + 1) * TWO_PI)
            if high > low:
                travelled[period] = travelled.get(period, 0.0) + float(
                    slider.displacement_primitive(high, direction) - slider.displacement_primitive(low, direction)
                ) - level * (high - low)
        phi = stop
        direction = (1 if float(slider.push(phi)) > 0 else -1) if slider.free(phi) else 0
        phi += 1e-12 if direction else 0.0
        completed = int(phi // TWO_PI)  # every slip of the periods before this one is counted
        for period in range(max(checked, min_periods - 1, 1), completed):
            last, before = travelled.get(period, 0.0), travelled.get(period - 1, 0.0)
            if abs(last - before) / TWO_PI < STEADY_TOLERANCE:
                return last / TWO_PI
        checked = max(checked, completed)
    raise ConvergenceError(f"no periodic state after {max_periods} periods (Gamma = {gamma_:g}, mu = {mu:g})")
