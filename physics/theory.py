"""The inertial tribometer of the paper: beta(Gamma/mu), Eq. (8) and its inverse.

A block (or a slice of the sand layer) on a tray shaken as ``a sin(omega t)`` slides on average with
the velocity ``v_bar = beta(Gamma/mu) / mu * F/N`` (Eq. (2), velocity in units of ``a omega``) at
linear order in the driving force ratio ``F/N``. Here ``Gamma = a omega^2 / g`` is the rescaled
acceleration and ``mu`` the basal friction coefficient. Writing ``q = Gamma/mu``:

* ``q <= 1``: the block never moves, ``beta = 0``.
* ``1 < q <= q_b = sqrt(1 + pi^2/4)`` (stop/start motion, Eq. (4)):
  ``beta = (phi - arcsin(1/q))^2 / (2 pi q)``, where ``phi`` solves
  ``cos(phi) - sqrt(1 - 1/q^2) + (phi - arcsin(1/q))/q = 0``.
* ``q > q_b`` (continuous sliding, Eq. (3)): ``beta = (pi/2) sqrt(1 - pi^2/(4 q^2))``.

The phi equation has a double root at ``phi = arcsin(1/q)`` (the start of the slip), which defeats
a bracketing root finder as ``q -> 1``. With the slip duration ``u = phi - arcsin(1/q)`` and
``cos(arcsin(1/q)) = sqrt(1 - 1/q^2)`` it becomes, after dividing out ``u^2``,

    g(u) = (u - sin u) / (1 - cos u) = sqrt(q^2 - 1),        beta = u^2 / (2 pi q),

with ``g`` increasing from ``g(0) = 0`` (slope 1/3) to ``g(pi) = pi/2``, which is where the two regimes
meet (``u = pi``: the block no longer stops before the backward slip begins). ``g`` is evaluated
without cancellation (Taylor series for small ``u``) and inverted by Newton's method from above,
which converges monotonically because ``g`` is convex on ``(0, pi]``. Near threshold the series
reversion ``u^2 = 9 X - 27/5 X^2 + ...`` in ``X = q^2 - 1`` is used instead; its first term is
the asymptote ``beta ~ (9/pi)(1 - mu/Gamma)``.

Because ``P(q) = q beta(q)`` is ``u^2/(2 pi)`` below ``q_b`` and ``(pi/2) sqrt(q^2 - pi^2/4)`` above,
the inverse of Eq. (8) is in closed form: no root finding is needed to get ``mu`` from a slope.
"""
from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "GAMMA_OVER_MU_REGIME_BOUNDARY",
    "beta",
    "beta_derivative",
    "gamma",
    "inertial_number",
    "spreading_coefficient_m_s",
    "slope_from_mu",
    "mu_from_slope",
    "dmu_dslope",
    "slip_duration",
]

FloatArray = NDArray[np.float64]

#: Gamma/mu where stop/start motion gives way to continuous sliding: sqrt(1 + pi^2/4) ~ 1.862.
GAMMA_OVER_MU_REGIME_BOUNDARY: float = math.sqrt(1.0 + math.pi**2 / 4.0)

#: ``q beta(q)`` at the regime boundary (slip duration ``u = pi``): ``pi/2``.
_P_BOUNDARY = math.pi / 2.0

#: Series reversion of ``X = u^2 G(u^2)^2`` (``G = g(u)/u``): ``u^2 = sum_k c_k X^k``, k = 1..13.
#: Exact fractions, re-derived in tests/test_theory.py.
_THRESHOLD_SERIES = (
    9.0,
    -27 / 5,
    1377 / 350,
    -2187 / 700,
    28087641 / 10780000,
    -3143040489 / 1401400000,
    387256273731 / 196196000000,
    -58897178938953 / 33353320000000,
    178442536917858687 / 111533502080000000,
    -1633042573430530599 / 1115335020800000000,
    441512669570228035072119 / 326815467794816000000000,
    -4101444747199013754899889 / 3268154677948160000000000,
    8430184601911709239709839311 / 7189940291485952000000000000,
)
#: Below this ``X = q^2 - 1`` the series is used; its truncation error there is below 1e-14.
_SERIES_X_MAX = 0.1

#: Taylor coefficients of (u - sin u)/u^3 and (1 - cos u)/u^2 in y = u^2, enough for u <= 1.
_N_TAYLOR = tuple((-1) ** k / math.factorial(2 * k + 3) for k in range(10))
_D_TAYLOR = tuple((-1) ** k / math.factorial(2 * k + 2) for k in range(10))
_SMALL_U = 1.0


def _horner(coefficients: tuple[float, ...], y: FloatArray) -> FloatArray:
    result = np.full_like(y, coefficients[-1])
    for c in coefficients[-2::-1]:
        result = result * y + c
    return result


def _slip_function(u: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``g(u) = (u - sin u)/(1 - cos u)`` and ``g'(u)`` for ``0 <= u <= pi``, accurate for small u.

    ``g' = (D^2 - N sin u)/D^2`` with ``N = u - sin u`` and ``D = 1 - cos u``; below ``u = 1`` both are
    written through their Taylor series scaled by ``u^3`` and ``u^2`` (both terms of ``g'`` ~ u^4).
    """
    u = np.asarray(u, dtype=float)
    g = np.empty_like(u)
    dg = np.empty_like(u)
    small = u < _SMALL_U
    us = u[small]
    if us.size:
        y = us * us
        n_scaled = _horner(_N_TAYLOR, y)  # N / u^3
        d_scaled = _horner(_D_TAYLOR, y)  # D / u^2
        sinc = 1.0 - y * _horner(_N_TAYLOR, y)  # sin(u)/u = 1 - u^2 (N/u^3)
        g[small] = us * n_scaled / d_scaled
        dg[small] = 1.0 - n_scaled * sinc / (d_scaled * d_scaled)
    large = ~small
    ul = u[large]
    if ul.size:
        sin_u = np.sin(ul)
        numerator = ul - sin_u
        denominator = 2.0 * np.sin(0.5 * ul) ** 2
        g[large] = numerator / denominator
        dg[large] = 1.0 - numerator * sin_u / (denominator * denominator)
    return g, dg


def _newton_slip_duration(x: FloatArray, u: FloatArray) -> FloatArray:
    """Newton's method on ``g(u) = x`` from ``u``; stops once every step is below 1e-8 relative.

    Convergence is quadratic (``error ~ step^2``), so the last step leaves an error below 1e-16.
    """
    for _ in range(40):
        g, dg = _slip_function(u)
        step = (g - x) / dg
        u = u - step
        if not np.any(np.abs(step) > 1e-8 * u):
            break
    return u


def _start_table() -> tuple[FloatArray, FloatArray]:
    """``u(x)`` on 513 points of the Newton range, by Newton from above (``u = min(3x, pi)``).

    Starting there is safe: ``u* <= 3x`` since ``g(u) >= u/3``, ``u* <= pi`` since ``g(pi) = pi/2 >= x``,
    and ``g`` is convex, so the iterates decrease monotonically to the root.
    """
    x = np.linspace(math.sqrt(_SERIES_X_MAX) * (1 - 1e-3), 0.5 * math.pi, 513)
    return x, _newton_slip_duration(x, np.minimum(3.0 * x, math.pi))


def _solve_slip_duration(big_x: FloatArray) -> FloatArray:
    """Solve ``g(u) = sqrt(X)`` for ``u`` in ``(0, pi]``, given ``0 < X = q^2 - 1 <= pi^2/4``.

    The threshold series below ``X = 0.1``; above, Newton's method from a tabulated start (accurate
    to ~1e-6, so two steps reach rounding).
    """
    u = np.empty_like(big_x)
    series = big_x < _SERIES_X_MAX
    xs = big_x[series]
    u[series] = np.sqrt(xs * _horner(_THRESHOLD_SERIES, xs))
    newton = ~series
    x = np.sqrt(big_x[newton])
    u[newton] = _newton_slip_duration(x, np.interp(x, _START_X, _START_U))
    return u


_START_X, _START_U = _start_table()


def slip_duration(gamma_over_mu: ArrayLike) -> FloatArray:
    """Duration of one slip of the stop/start regime, ``u = phi - arcsin(mu/Gamma)``.

    Parameters
    ----------
    gamma_over_mu : array_like
        ``Gamma/mu`` (dimensionless), meaningful in ``(1, sqrt(1 + pi^2/4)]``.

    Returns
    -------
    ndarray
        ``u`` in units of ``1/omega`` (radians of the vibration phase); 0 at and below 1, NaN above
        the regime boundary (the block never sticks there) and for NaN.
    """
    q = np.asarray(gamma_over_mu, dtype=float)
    u = np.full(q.shape, np.nan)
    with np.errstate(invalid="ignore"):
        u[q <= 1.0] = 0.0
        inside = (q > 1.0) & (q <= GAMMA_OVER_MU_REGIME_BOUNDARY)
    qi = q[inside]
    u[inside] = _solve_slip_duration((qi - 1.0) * (qi + 1.0))  # q^2 - 1 without cancellation
    return u if u.ndim else u[()]


def _scalar_if_0d(values: FloatArray) -> FloatArray:
    return values[()] if values.ndim == 0 else values


def beta(gamma_over_mu: ArrayLike) -> FloatArray:
    """The tribometer function ``beta(Gamma/mu)`` of Eqs. (2)-(4).

    Parameters
    ----------
    gamma_over_mu : array_like
        ``Gamma/mu`` (dimensionless): rescaled tray acceleration ``a omega^2/g`` over the basal
        friction coefficient.

    Returns
    -------
    ndarray
        ``beta`` (dimensionless), the mean sliding velocity in units of ``a omega`` per unit
        ``(F/N)/mu``. Exactly 0 for ``Gamma/mu <= 1``, stop/start formula up to
        ``sqrt(1 + pi^2/4)``, continuous-sliding formula above; ``pi/2`` at infinity, NaN for NaN.
        Accurate to about 1e-13 relative everywhere above 1.
    """
    q = np.asarray(gamma_over_mu, dtype=float)
    result = np.full(q.shape, np.nan)
    with np.errstate(invalid="ignore"):
        result[q <= 1.0] = 0.0
        low = (q > 1.0) & (q <= GAMMA_OVER_MU_REGIME_BOUNDARY)
        high = q > GAMMA_OVER_MU_REGIME_BOUNDARY
    ql = q[low]
    u = _solve_slip_duration((ql - 1.0) * (ql + 1.0))
    result[low] = u * u / (2.0 * math.pi * ql)
    result[high] = 0.5 * math.pi * np.sqrt(1.0 - (0.5 * math.pi / q[high]) ** 2)
    return _scalar_if_0d(result)


def beta_derivative(gamma_over_mu: ArrayLike) -> FloatArray:
    """``d beta / d(Gamma/mu)``.

    Parameters
    ----------
    gamma_over_mu : array_like
        ``Gamma/mu`` (dimensionless).

    Returns
    -------
    ndarray
        The derivative (dimensionless): 0 below 1, ``9/pi`` just above threshold, the left
        (stop/start) derivative at the regime boundary, where the slope of ``beta`` jumps.
    """
    q = np.asarray(gamma_over_mu, dtype=float)
    result = np.full(q.shape, np.nan)
    with np.errstate(invalid="ignore"):
        result[q <= 1.0] = 0.0
        low = (q > 1.0) & (q <= GAMMA_OVER_MU_REGIME_BOUNDARY)
        high = q > GAMMA_OVER_MU_REGIME_BOUNDARY
    ql = q[low]
    big_x = (ql - 1.0) * (ql + 1.0)
    u = _solve_slip_duration(big_x)
    _, dg = _slip_function(u)
    # beta = u^2/(2 pi q), g(u) = x = sqrt(q^2 - 1), dx/dq = q/x: d(u^2)/dq = 2 q (u/x) / g'(u).
    # u/x = sqrt(u^2/X) is finite at threshold (-> 3); near it, take it from the series.
    series = big_x < _SERIES_X_MAX
    u_over_x = np.empty_like(u)
    u_over_x[series] = np.sqrt(_horner(_THRESHOLD_SERIES, big_x[series]))
    u_over_x[~series] = u[~series] / np.sqrt(big_x[~series])
    result[low] = u_over_x / (math.pi * dg) - u * u / (2.0 * math.pi * ql * ql)
    qh = q[high]
    result[high] = (math.pi**3 / (8.0 * qh**3)) / np.sqrt(1.0 - (0.5 * math.pi / qh) ** 2)
    return _scalar_if_0d(result)


def gamma(amplitude_m: ArrayLike, frequency_hz: ArrayLike, g: float = 9.81) -> FloatArray:
    """Rescaled tray acceleration ``Gamma = a omega^2 / g``.

    Parameters
    ----------
    amplitude_m : array_like
        Tray amplitude ``a`` (m).
    frequency_hz : array_like
        Vibration frequency ``f`` (Hz), ``omega = 2 pi f``.
    g : float
        Gravity (m/s^2).

    Returns
    -------
    ndarray
        ``Gamma`` (dimensionless).
    """
    omega = 2.0 * math.pi * np.asarray(frequency_hz, dtype=float)
    return np.asarray(amplitude_m, dtype=float) * omega**2 / g


def inertial_number(amplitude_m: ArrayLike, frequency_hz: ArrayLike, grain_diameter_m: ArrayLike,
                    g: float = 9.81) -> FloatArray:
    """The vibration's inertial number ``I = a omega / sqrt(g d)`` of Fig. 3c.

    Parameters
    ----------
    amplitude_m : array_like
        Tray amplitude ``a`` (m).
    frequency_hz : array_like
        Vibration frequency ``f`` (Hz).
    grain_diameter_m : array_like
        Grain diameter ``d`` (m).
    g : float
        Gravity (m/s^2).

    Returns
    -------
    ndarray
        ``I`` (dimensionless): peak tray velocity over the free-fall velocity from one grain size.
    """
    omega = 2.0 * math.pi * np.asarray(frequency_hz, dtype=float)
    return np.asarray(amplitude_m, dtype=float) * omega / np.sqrt(g * np.asarray(grain_diameter_m, dtype=float))


def spreading_coefficient_m_s(mu: ArrayLike, amplitude_m: ArrayLike, frequency_hz: ArrayLike,
                               g: float = 9.81) -> FloatArray:
    """The coefficient ``U = a omega beta(Gamma/mu) / (2 mu)`` of Eq. (5), ``d_t h = d_x(U d_x h^2)``.

    Parameters
    ----------
    mu : array_like
        Basal friction coefficient (dimensionless), > 0.
    amplitude_m : array_like
        Tray amplitude ``a`` (m).
    frequency_hz : array_like
        Vibration frequency ``f`` (Hz).
    g : float
        Gravity (m/s^2).

    Returns
    -------
    ndarray
        ``U`` (m/s): a velocity (the paper notes it does not depend on the sliding velocity);
        0 where ``mu >= Gamma``.
    """
    mu_arr = np.asarray(mu, dtype=float)
    omega = 2.0 * math.pi * np.asarray(frequency_hz, dtype=float)
    gam = gamma(amplitude_m, frequency_hz, g)
    return np.asarray(amplitude_m, dtype=float) * omega * beta(gam / mu_arr) / (2.0 * mu_arr)


def _slope_scale(section_m2: ArrayLike, frequency_hz: ArrayLike, g: float) -> FloatArray:
    """``18 g S / (pi f)`` (m^3/s), the prefactor of Eq. (8)."""
    return 18.0 * g * np.asarray(section_m2, dtype=float) / (math.pi * np.asarray(frequency_hz, dtype=float))


def slope_from_mu(mu: ArrayLike, section_m2: ArrayLike, frequency_hz: ArrayLike, amplitude_m: ArrayLike,
                  g: float = 9.81) -> FloatArray:
    """Spreading rate of Eq. (8): ``dW^3/dt = (18 g S/(pi f)) (Gamma/mu) beta(Gamma/mu)``.

    Parameters
    ----------
    mu : array_like
        Effective basal friction coefficient (dimensionless), > 0.
    section_m2 : array_like
        Cross-section ``S`` of the layer (m^2).
    frequency_hz : array_like
        Vibration frequency ``f`` (Hz).
    amplitude_m : array_like
        Tray amplitude ``a`` (m).
    g : float
        Gravity (m/s^2).

    Returns
    -------
    ndarray
        ``dW^3/dt`` (m^3/s), equal to ``72 S U``; 0 where ``mu >= Gamma``.
    """
    q = gamma(amplitude_m, frequency_hz, g) / np.asarray(mu, dtype=float)
    return _slope_scale(section_m2, frequency_hz, g) * q * beta(q)


def _gamma_over_mu_from_p(p: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Invert ``P = q beta(q)`` in closed form for ``P > 0``; return ``q`` and ``dq/dP``.

    Below the regime boundary ``P = u^2/(2 pi)`` gives the slip duration ``u`` and then
    ``q = sqrt(1 + g(u)^2)``; above it ``q^2 = (2P/pi)^2 + pi^2/4``.
    """
    q = np.empty_like(p)
    dq = np.empty_like(p)
    low = p < _P_BOUNDARY
    u = np.sqrt(2.0 * math.pi * p[low])
    x, dg = _slip_function(u)
    q_low = np.sqrt(1.0 + x * x)
    # q dq = x dx, dx = g'(u) du, du/dP = pi/u; x/u = g(u)/u is finite at u = 0.
    x_over_u = np.divide(x, u, out=np.full_like(u, 1.0 / 3.0), where=u > 0)
    q[low] = q_low
    dq[low] = x_over_u * dg * math.pi / q_low
    ph = p[~low]
    q_high = np.sqrt((2.0 * ph / math.pi) ** 2 + math.pi**2 / 4.0)
    q[~low] = q_high
    dq[~low] = 4.0 * ph / (math.pi**2 * q_high)
    return q, dq


def mu_from_slope(slope_m3_s: ArrayLike, section_m2: ArrayLike, frequency_hz: ArrayLike,
                  amplitude_m: ArrayLike, g: float = 9.81) -> FloatArray:
    """The effective friction coefficient from a measured spreading rate: the inverse of Eq. (8).

    ``(Gamma/mu) beta(Gamma/mu)`` increases strictly from 0 (at ``mu = Gamma``), so a positive slope
    gives exactly one ``mu`` in ``(0, Gamma)``.

    Parameters
    ----------
    slope_m3_s : array_like
        Measured ``dW^3/dt`` (m^3/s).
    section_m2 : array_like
        Cross-section ``S`` of the layer (m^2).
    frequency_hz : array_like
        Vibration frequency ``f`` (Hz).
    amplitude_m : array_like
        Tray amplitude ``a`` (m).
    g : float
        Gravity (m/s^2).

    Returns
    -------
    ndarray
        ``mu`` (dimensionless); NaN where the slope is <= 0 or not finite (no spreading only says
        ``mu >= Gamma``).
    """
    slope = np.asarray(slope_m3_s, dtype=float)
    gam = gamma(amplitude_m, frequency_hz, g)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = slope / _slope_scale(section_m2, frequency_hz, g)
        valid = np.isfinite(p) & (p > 0.0)
        q, _ = _gamma_over_mu_from_p(np.where(valid, p, 1.0))
        return _scalar_if_0d(np.where(valid, gam / q, np.nan))


def dmu_dslope(slope_m3_s: ArrayLike, section_m2: ArrayLike, frequency_hz: ArrayLike,
               amplitude_m: ArrayLike, g: float = 9.81) -> FloatArray:
    """Sensitivity ``d mu / d(dW^3/dt)`` of :func:`mu_from_slope`, for error bars.

    ``sigma_mu = |dmu_dslope| * sigma_slope`` at first order.

    Parameters
    ----------
    slope_m3_s : array_like
        Measured ``dW^3/dt`` (m^3/s).
    section_m2 : array_like
        Cross-section ``S`` (m^2).
    frequency_hz : array_like
        Vibration frequency ``f`` (Hz).
    amplitude_m : array_like
        Tray amplitude ``a`` (m).
    g : float
        Gravity (m/s^2).

    Returns
    -------
    ndarray
        ``d mu / d slope`` (s/m^3), negative (more spreading means less friction) and small near
        threshold, where ``mu`` is set by ``Gamma`` almost alone; NaN where the slope is <= 0 or not
        finite.
    """
    slope = np.asarray(slope_m3_s, dtype=float)
    gam = gamma(amplitude_m, frequency_hz, g)
    scale = _slope_scale(section_m2, frequency_hz, g)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = slope / scale
        valid = np.isfinite(p) & (p > 0.0)
        q, dq_dp = _gamma_over_mu_from_p(np.where(valid, p, 1.0))
        return _scalar_if_0d(np.where(valid, -gam / q**2 * dq_dp / scale, np.nan))
