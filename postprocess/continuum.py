"""The continuum spreading model, Eq. (5): ``d_t h = d_x(U d_x h^2)``, ``U = a omega beta(Gamma/mu)/(2 mu)``.

The cheapest model of a scene: it predicts the layer's profile ``h(x, t)``, its width ``W(t)`` and
maximum height ``H(t)`` in milliseconds, from any initial profile (the rectangle of the confining box,
a roof, a measured array), with ``mu`` constant or a friction law of the height
(:mod:`postprocess.frictionlaws`) evaluated at the maximum height ``H`` or at the local ``h``.

Scheme
------
Conservative finite volumes on a uniform grid of cell averages ``h_i``, zero flux through the ends:

    h_i <- h_i - dt/dx (q_{i+1/2} - q_{i-1/2}),      q_{i+1/2} = -U_{i+1/2} (h_{i+1}^2 - h_i^2)/dx,

with forward Euler in time. Fluxes telescope, so the section ``S = sum h_i dx`` is kept to round-off.
The update is a convex combination of neighbours (so it keeps ``0 <= h <= max h``) exactly when

    dt <= dx^2 / (4 U_max h_max),

and it blows up just above (the checkerboard mode grows by ``|1 - 2 dt/dt_max|`` per step where
``h = h_max``). With ``stability_control`` (the default) each step is ``courant`` times that limit,
recomputed as the layer flattens, and a requested ``time_step_s`` above the limit is sub-stepped.
For ``U`` depending on the local height, ``U_{i+1/2}`` is the mean of the two cells, and ``U(h)`` is
tabulated once on 4097 heights between 0 and the initial maximum (linear interpolation).

The discrete second moment obeys ``d/dt sum x^2 h dx = 2 U sum h^2 dx`` exactly, the continuous
identity behind ``W^3 = W(0)^3 + 72 S U t`` for the parabola, so the second-moment width
``W^2 = 20 <(x - <x>)^2>`` carries only the small error of ``sum h^2 dx``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from campaign.errors import RunError
from postprocess.frictionlaws import ConstantFriction, FrictionLaw
from postprocess.theory import spreading_coefficient_m_s

__all__ = [
    "SpreadingPrediction", "cell_centres", "rectangle_profile", "roof_profile", "parabola_profile",
    "measured_profile", "second_moment_width", "parabola_fit", "parabola_distance", "stable_time_step_s",
    "self_similar_time_s", "spread", "StepLimitError", "transient_time_s", "RECTANGLE_TRANSIENT_TAU",
    "ROOF_TRANSIENT_TAU",
]

FloatArray = NDArray[np.float64]
HeightArgument = Literal["max", "local"]
_TABLE_POINTS = 4097


@dataclass(frozen=True)
class SpreadingPrediction:
    """What :func:`spread` returns. Arrays over time have the length of ``t_s``.

    Attributes
    ----------
    x_m : cell centres (m).
    t_s : output times (s).
    height_m : ``h(x, t)`` (m), shape ``(len(t_s), len(x_m))``, cell averages.
    width_m : second-moment width ``W = sqrt(20 <(x - <x>)^2>)`` (m).
    parabola_width_m : width of a second-order polynomial fitted where ``h > 0.1 H`` (m).
    max_height_m : ``H(t)``, the largest cell average (m).
    section_m2 : ``S(t) = sum h dx`` (m^2), constant to round-off.
    steps : time steps taken.
    blew_up : the maximum principle was violated (only possible with ``stability_control=False``).
    reached_edge : the layer reached the ends of the grid (the grid was too short).
    """

    x_m: FloatArray
    t_s: FloatArray
    height_m: FloatArray
    width_m: FloatArray
    parabola_width_m: FloatArray
    max_height_m: FloatArray
    section_m2: FloatArray
    steps: int
    blew_up: bool
    reached_edge: bool

    def w3_slope_m3_s(self, start_s: float = 0.0, stop_s: float = math.inf) -> float:
        """Least-squares slope of ``W^3`` (second-moment width) against time on ``[start_s, stop_s]`` (m^3/s)."""
        keep = (self.t_s >= start_s) & (self.t_s <= stop_s) & np.isfinite(self.width_m)
        if np.count_nonzero(keep) < 2:
            raise ValueError(f"fewer than two output times in [{start_s}, {stop_s}] s; "
                             f"the prediction covers [{self.t_s[0]}, {self.t_s[-1]}] s")
        return float(np.polyfit(self.t_s[keep], self.width_m[keep] ** 3, 1)[0])


def cell_centres(half_length_m: float, cells: int) -> FloatArray:
    """Centres of ``cells`` equal cells covering ``[-half_length_m, half_length_m]`` (m)."""
    dx = 2.0 * half_length_m / cells
    return np.asarray(-half_length_m + dx * (np.arange(cells) + 0.5), dtype=np.float64)


def _edges(x_m: FloatArray) -> FloatArray:
    dx = _spacing(x_m)
    return np.concatenate([x_m - 0.5 * dx, [x_m[-1] + 0.5 * dx]])


def _spacing(x_m: FloatArray) -> float:
    x_m = np.asarray(x_m, dtype=float)
    if x_m.ndim != 1 or x_m.size < 3:
        raise ValueError("x_m must be a 1-D array of at least 3 cell centres")
    steps = np.diff(x_m)
    dx = float(steps.mean())
    if not np.allclose(steps, dx, rtol=1e-9, atol=0):
        raise ValueError("x_m must be uniformly spaced (use cell_centres)")
    return dx


def _piecewise_linear_cell_averages(x_m: FloatArray, knots_x: ArrayLike, knots_h: ArrayLike) -> FloatArray:
    """Exact cell averages of the piecewise-linear profile through the knots (zero outside them).

    Repeated knot abscissae make jumps (the walls of a rectangle).
    """
    kx = np.asarray(knots_x, dtype=float)
    kh = np.asarray(knots_h, dtype=float)
    area = np.concatenate([[0.0], np.cumsum(0.5 * (kh[1:] + kh[:-1]) * np.diff(kx))])
    edges = _edges(np.asarray(x_m, dtype=float))
    inside = np.clip(edges, kx[0], kx[-1])
    k = np.clip(np.searchsorted(kx, inside, side="right") - 1, 0, kx.size - 2)
    span = kx[k + 1] - kx[k]
    frac = np.divide(inside - kx[k], span, out=np.zeros_like(inside), where=span > 0)
    h_at = kh[k] + frac * (kh[k + 1] - kh[k])
    cumulative = area[k] + 0.5 * (kh[k] + h_at) * (inside - kx[k])
    return np.maximum(np.diff(cumulative) / np.diff(edges), 0.0)  # no -1e-20 from rounding


def rectangle_profile(x_m: ArrayLike, width_m: float, section_m2: float, centre_m: float = 0.0) -> FloatArray:
    """The layer as released from a confining box: height ``S/L`` over the box width ``L``.

    ``x_m`` uniform cell centres (m), ``width_m`` the box width ``L`` (m), ``section_m2`` the
    section ``S`` (m^2), ``centre_m`` the box centre (m). Returns exact cell averages (m).
    """
    h0 = section_m2 / width_m
    lo, hi = centre_m - 0.5 * width_m, centre_m + 0.5 * width_m
    return _piecewise_linear_cell_averages(np.asarray(x_m, dtype=float), [lo, lo, hi, hi], [0.0, h0, h0, 0.0])


def roof_profile(x_m: ArrayLike, base_width_m: float, section_m2: float, top_width_m: float = 0.0,
                 centre_m: float = 0.0) -> FloatArray:
    """A roof-like layer of section ``S``: trapezoidal, or triangular for ``top_width_m = 0``.

    ``x_m`` uniform cell centres (m), ``base_width_m`` and ``top_width_m`` the widths at the base
    and of the flat top (m), ``section_m2`` the section (m^2), ``centre_m`` its centre (m).
    Returns exact cell averages (m).
    """
    if not 0.0 <= top_width_m < base_width_m:
        raise ValueError(f"top_width_m={top_width_m} must be in [0, base_width_m={base_width_m}) m")
    top = 2.0 * section_m2 / (base_width_m + top_width_m)
    b, t = 0.5 * base_width_m, 0.5 * top_width_m
    knots = np.array([-b, -t, t, b]) + centre_m
    return _piecewise_linear_cell_averages(np.asarray(x_m, dtype=float), knots, [0.0, top, top, 0.0])


def parabola_profile(x_m: ArrayLike, width_m: ArrayLike, section_m2: ArrayLike,
                     centre_m: ArrayLike = 0.0) -> FloatArray:
    """The self-similar droplet, Eq. (6): ``h = 3S/(2W) [1 - (2x/W)^2]``, as exact cell averages.

    Parameters
    ----------
    x_m : array_like
        Uniform cell centres (m).
    width_m, section_m2, centre_m : array_like
        Full width ``W`` (m), section ``S`` (m^2) and centre (m); arrays of shape ``(n,)`` give
        ``n`` profiles (shape ``(n, len(x_m))``).

    Returns
    -------
    ndarray
        Cell averages (m).
    """
    x_m = np.asarray(x_m, dtype=float)
    edges = _edges(x_m)
    w = np.asarray(width_m, dtype=float)[..., None]
    s = np.asarray(section_m2, dtype=float)[..., None]
    c = np.asarray(centre_m, dtype=float)[..., None]
    xi = np.clip(edges - c, -0.5 * w, 0.5 * w)
    antiderivative = 1.5 * s / w * (xi - 4.0 * xi**3 / (3.0 * w * w))
    return np.diff(antiderivative, axis=-1) / np.diff(edges)


def measured_profile(x_m: ArrayLike, sample_x_m: ArrayLike, sample_height_m: ArrayLike) -> FloatArray:
    """A measured profile on the model's grid: exact cell averages of its linear interpolant.

    Parameters
    ----------
    x_m : array_like
        Uniform cell centres of the model (m).
    sample_x_m, sample_height_m : array_like
        Measured positions (m, increasing) and heights (m); negative heights are set to 0 and the
        profile is 0 outside the samples. The section is the trapezoid-rule area of the samples.

    Returns
    -------
    ndarray
        Cell averages (m).
    """
    sx = np.asarray(sample_x_m, dtype=float)
    sh = np.clip(np.asarray(sample_height_m, dtype=float), 0.0, None)
    if sx.ndim != 1 or sx.shape != sh.shape or np.any(np.diff(sx) <= 0):
        raise ValueError("sample_x_m must be increasing and match sample_height_m in shape")
    knots_x = np.concatenate([[sx[0]], sx, [sx[-1]]])
    knots_h = np.concatenate([[0.0], sh, [0.0]])
    return _piecewise_linear_cell_averages(np.asarray(x_m, dtype=float), knots_x, knots_h)


def second_moment_width(x_m: ArrayLike, height_m: ArrayLike) -> FloatArray:
    """Width from the second moment, ``W = sqrt(20 <(x - <x>)^2>)``, exact for the parabola.

    Parameters
    ----------
    x_m : array_like
        Cell centres (m).
    height_m : array_like
        Profiles (m), the last axis along ``x``.

    Returns
    -------
    ndarray
        ``W`` (m), one per profile.
    """
    x = np.asarray(x_m, dtype=float)
    h = np.asarray(height_m, dtype=float)
    mass = h.sum(axis=-1)
    centre = (h * x).sum(axis=-1) / mass
    variance = (h * x * x).sum(axis=-1) / mass - centre**2
    # For cell averages of a smooth profile the sum overestimates the moment by dx^2/12.
    dx = _spacing(x)
    return np.sqrt(20.0 * (variance - dx * dx / 12.0))


def parabola_fit(x_m: ArrayLike, height_m: ArrayLike, threshold: float = 0.1) -> tuple[FloatArray, FloatArray]:
    """The paper's width and height: a second-order polynomial fitted where ``h > threshold H``.

    Parameters
    ----------
    x_m : array_like
        Cell centres (m).
    height_m : array_like
        Profiles (m), the last axis along ``x``.
    threshold : float
        Fraction of the maximum height below which cells are left out of the fit.

    Returns
    -------
    width_m, max_height_m : ndarray
        Distance between the two roots of the fitted parabola (m) and its apex height (m); NaN
        where the fit is not a downward parabola.
    """
    x = np.asarray(x_m, dtype=float)
    h = np.atleast_2d(np.asarray(height_m, dtype=float))
    weight = (h > threshold * h.max(axis=-1, keepdims=True)).astype(float)
    # Centre the abscissa on the weighted mean for a well-conditioned 3x3 system.
    centre = (weight * x).sum(axis=-1, keepdims=True) / np.maximum(weight.sum(axis=-1, keepdims=True), 1.0)
    xc = x - centre
    powers = np.stack([np.ones_like(xc), xc, xc * xc], axis=-1)  # (n, nx, 3)
    normal = np.einsum("nxi,nx,nxj->nij", powers, weight, powers)
    rhs = np.einsum("nxi,nx,nx->ni", powers, weight, h)
    with np.errstate(invalid="ignore", divide="ignore"):
        solvable = np.abs(np.linalg.det(normal)) > 0
        identity = np.broadcast_to(np.eye(3), normal.shape)
        coeff = np.linalg.solve(np.where(solvable[:, None, None], normal, identity), rhs[..., None])[..., 0]
        c0, c1, c2 = coeff[:, 0], coeff[:, 1], coeff[:, 2]
        apex = c0 - c1 * c1 / (4.0 * c2)
        width = np.sqrt(c1 * c1 - 4.0 * c0 * c2) / np.abs(c2)
        good = solvable & (c2 < 0) & (apex > 0)
    width = np.where(good, width, np.nan)
    apex = np.where(good, apex, np.nan)
    if np.ndim(height_m) == 1:
        return width[0], apex[0]
    return width, apex


def parabola_distance(x_m: ArrayLike, height_m: ArrayLike) -> FloatArray:
    """How far profiles are from the self-similar parabola of the same section, centre and width.

    Parameters
    ----------
    x_m : array_like
        Uniform cell centres (m).
    height_m : array_like
        Profiles (m), the last axis along ``x``.

    Returns
    -------
    ndarray
        ``max |h - h_parabola| / max h_parabola`` (dimensionless), with the parabola of Eq. (6) of
        the same section, centre of mass and second-moment width.
    """
    x = np.asarray(x_m, dtype=float)
    h = np.atleast_2d(np.asarray(height_m, dtype=float))
    dx = _spacing(x)
    section = h.sum(axis=-1) * dx
    centre = (h * x).sum(axis=-1) / h.sum(axis=-1)
    reference = parabola_profile(x, second_moment_width(x, h), section, centre)
    distance = np.abs(h - reference).max(axis=-1) / reference.max(axis=-1)
    return distance[0] if np.ndim(height_m) == 1 else distance


def stable_time_step_s(dx_m: float, spreading_coefficient_m_s: float, max_height_m: float) -> float:
    """The explicit limit ``dt = dx^2 / (4 U h_max)`` (s) of the finite-volume scheme."""
    if spreading_coefficient_m_s <= 0 or max_height_m <= 0:
        return math.inf
    return dx_m * dx_m / (4.0 * spreading_coefficient_m_s * max_height_m)


def self_similar_time_s(section_m2: float, initial_width_m: float, spreading_coefficient_m_s: float) -> float:
    """``tau = W0^3 / (72 S U)`` (s): the time the spreading takes to double ``W^3``; inf if ``U = 0``."""
    if spreading_coefficient_m_s <= 0:
        return math.inf
    return initial_width_m**3 / (72.0 * section_m2 * spreading_coefficient_m_s)


def _coefficient_table(friction: float | FrictionLaw, amplitude_m: float, frequency_hz: float, g: float,
                       max_height_m: float) -> tuple[FloatArray, FloatArray]:
    law: FrictionLaw = ConstantFriction(float(friction)) if isinstance(friction, (int, float)) else friction
    heights = np.linspace(0.0, max_height_m * (1.0 + 1e-9), _TABLE_POINTS)
    mu = np.asarray(law(heights), dtype=float)
    if np.any(~np.isfinite(mu)) or np.any(mu <= 0):
        raise ValueError(f"the friction law gives mu outside (0, inf) between 0 and {max_height_m} m")
    return heights, spreading_coefficient_m_s(mu, amplitude_m, frequency_hz, g)


class StepLimitError(RunError):
    """:func:`spread` would take more than ``max_steps`` time steps; ``steps_needed`` estimates how many."""

    def __init__(self, max_steps: int, reached_s: float, end_s: float) -> None:
        self.max_steps, self.reached_s, self.end_s = max_steps, reached_s, end_s
        self.steps_needed = math.ceil(max_steps * end_s / reached_s) if reached_s > 0 else math.inf
        super().__init__(f"the continuum model needs about {self.steps_needed:,} time steps to reach "
                         f"t = {end_s:.3g} s (it reached {reached_s:.3g} s in max_steps = {max_steps:,}); coarsen "
                         f"the grid (fewer cells), shorten the prediction, use a larger friction, or raise max_steps")


def _integrate(h: FloatArray, frames: FloatArray, times: FloatArray, dx: float, table_h: FloatArray,
               table_u: FloatArray, height: HeightArgument, courant: float, stability_control: bool,
               time_step_s: float | None, max_steps: int) -> tuple[int, bool, bool]:
    """Step ``h`` in place through the output ``times``, filling ``frames``; see :func:`spread`."""
    constant = bool(np.all(table_u == table_u[0]))
    h_max0 = float(h.max())
    lam = 1.0 / dx
    t = 0.0
    steps = 0
    blew_up = False
    reached_edge = False
    flux = np.zeros(h.size + 1)  # the two end faces stay closed
    for k, t_out in enumerate(times):
        while t < t_out:
            h_max = float(h.max())
            if constant:
                u_face: float | FloatArray = float(table_u[0])
                u_max = float(table_u[0])
            elif height == "max":
                u_face = float(np.interp(h_max, table_h, table_u))
                u_max = u_face
            else:
                u_cell = np.interp(h, table_h, table_u)
                u_face = 0.5 * (u_cell[1:] + u_cell[:-1])
                u_max = float(u_face.max())
            if stability_control:
                dt = courant * stable_time_step_s(dx, u_max, h_max)
                if time_step_s is not None:
                    dt = min(dt, time_step_s)
            else:
                dt = float(time_step_s)  # type: ignore[arg-type]
            if not math.isfinite(dt):  # nothing moves (U = 0 or an empty layer)
                t = t_out
                break
            dt = min(dt, t_out - t)
            square = h * h
            flux[1:-1] = -u_face * (square[1:] - square[:-1]) * lam
            h -= (dt * lam) * np.diff(flux)
            t = t + dt if t + dt < t_out else t_out
            steps += 1
            if not stability_control:
                low, high = float(h.min()), float(h.max())
                if low < -1e-9 * h_max0 or high > h_max0 * (1 + 1e-9) or not math.isfinite(high):
                    blew_up = True
                if not np.all(np.isfinite(h)):
                    break
            if steps > max_steps:
                raise StepLimitError(max_steps, t, float(times[-1]))
        if not np.all(np.isfinite(h)):
            break
        frames[k] = h
        reached_edge = reached_edge or bool(h[0] > 0 or h[-1] > 0)
    return steps, blew_up, reached_edge


def spread(x_m: ArrayLike, initial_height_m: ArrayLike, times_s: ArrayLike, amplitude_m: float,
           frequency_hz: float, friction: float | FrictionLaw = 0.6, height: HeightArgument = "max",
           g: float = 9.81, courant: float = 0.9, stability_control: bool = True,
           time_step_s: float | None = None, max_steps: int = 5_000_000) -> SpreadingPrediction:
    """Integrate Eq. (5) from an initial profile and return ``h(x, t)``, ``W(t)`` and ``H(t)``.

    Parameters
    ----------
    x_m : array_like
        Uniform cell centres (m), e.g. from :func:`cell_centres`; the layer must stay inside.
    initial_height_m : array_like
        Initial cell averages (m), >= 0 (see :func:`rectangle_profile`, :func:`roof_profile`,
        :func:`measured_profile`).
    times_s : array_like
        Increasing output times (s), >= 0; 0 gives the initial profile.
    amplitude_m, frequency_hz : float
        Tray amplitude ``a`` (m) and frequency ``f`` (Hz).
    friction : float or FrictionLaw
        ``mu`` (dimensionless), or a law ``mu(height_m)`` from :mod:`postprocess.frictionlaws`.
    height : {"max", "local"}
        Evaluate a friction law at the maximum height ``H(t)`` (the paper's Eq. (10)) or at the
        local height ``h(x, t)``.
    g : float
        Gravity (m/s^2).
    courant : float
        Time step as a fraction of the explicit limit, in ``(0, 1]``.
    stability_control : bool
        If False, take exactly ``time_step_s`` per step whatever the limit (to see the scheme
        blow up); integration stops early at the first non-finite height.
    time_step_s : float, optional
        Largest time step (s); with stability control, steps above the limit are sub-stepped.
    max_steps : int
        Refuse (:class:`StepLimitError`, a ``campaign.errors.RunError``) to take more steps than this.

    Returns
    -------
    SpreadingPrediction
    """
    x = np.asarray(x_m, dtype=float)
    dx = _spacing(x)
    h = np.array(initial_height_m, dtype=float)
    times = np.asarray(times_s, dtype=float)
    if h.shape != x.shape or np.any(h < 0) or not np.all(np.isfinite(h)):
        raise ValueError("initial_height_m must be finite, >= 0 and have the shape of x_m")
    if times.ndim != 1 or times.size == 0 or times[0] < 0 or np.any(np.diff(times) < 0):
        raise ValueError("times_s must be a non-empty increasing array of times >= 0 s")
    if not 0 < courant <= 1:
        raise ValueError(f"courant={courant} must be in (0, 1]")
    if not stability_control and (time_step_s is None or time_step_s <= 0):
        raise ValueError("without stability control, give the fixed time_step_s (s)")
    if height not in ("max", "local"):
        raise ValueError(f"height={height!r} must be 'max' or 'local'")
    h_max0 = float(h.max())
    table_h, table_u = _coefficient_table(friction, amplitude_m, frequency_hz, g, h_max0)
    frames = np.full((times.size, x.size), np.nan)
    with np.errstate(over="ignore", invalid="ignore"):  # only a blow-up (no stability control) overflows
        steps, blew_up, reached_edge = _integrate(h, frames, times, dx, table_h, table_u, height, courant,
                                                  stability_control, time_step_s, max_steps)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        width = second_moment_width(x, frames)
        fit_width, _ = parabola_fit(x, frames)
        max_height = frames.max(axis=-1)
        section = frames.sum(axis=-1) * dx
    return SpreadingPrediction(x_m=x, t_s=times, height_m=frames, width_m=width, parabola_width_m=fit_width,
                               max_height_m=max_height, section_m2=section, steps=steps, blew_up=blew_up,
                               reached_edge=reached_edge)


def transient_time_s(prediction: SpreadingPrediction, tolerance: float = 0.05) -> float:
    """When the profile enters, for good, ``tolerance`` of the self-similar parabola (s).

    Parameters
    ----------
    prediction : SpreadingPrediction
        A prediction with enough output times to resolve the transient.
    tolerance : float
        Largest :func:`parabola_distance` accepted (dimensionless).

    Returns
    -------
    float
        The time (s), linearly interpolated between output frames; inf if the profile is still
        farther than ``tolerance`` at the last frame.
    """
    distance = parabola_distance(prediction.x_m, prediction.height_m)
    outside = np.flatnonzero(~(distance <= tolerance))
    if outside.size == 0:
        return float(prediction.t_s[0])
    last = int(outside[-1])
    if last == distance.size - 1:
        return math.inf
    t0, t1 = prediction.t_s[last], prediction.t_s[last + 1]
    d0, d1 = distance[last], distance[last + 1]
    return float(t0 + (t1 - t0) * (d0 - tolerance) / (d0 - d1))


#: Time, in units of ``tau = L^3/(72 S U)``, after which a layer released from a box of width ``L`` is
#: within 5% (:func:`parabola_distance`) of the self-similar parabola. With constant ``U`` the problem
#: has no other scale, so this is one number; measured with this scheme: 1.30 (64 cells across the
#: box), 1.36 (128), 1.38 (256), 1.40 (512), converging slowly because of the front.
RECTANGLE_TRANSIENT_TAU: float = 1.4
#: The same for a triangular roof of base width ``L``: 0.34, 0.38, 0.41, 0.41.
ROOF_TRANSIENT_TAU: float = 0.4

