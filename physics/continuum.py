"""The continuum spreading model, Eq. (5): ``d_t h = d_x(U d_x h^2)``, ``U = a omega beta(Gamma/mu)/(2 mu)``.

The cheapest model of a scene: it predicts the layer's profile ``h(x, t)``, its width ``W(t)`` and
maximum height ``H(t)`` in milliseconds, from any initial profile (the rectangle of the confining box,
a roof, a measured array), with ``mu`` constant or a friction law of the height
(:mod:`physics.frictionlaws`) evaluated at the maximum height ``H`` or at the local ``h``.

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
identity behind ``W^3 = W(0)^3 + 72 S U t`` (Eq. (7)) for the parabola, so the second-moment width
(:func:`physics.measures.second_moment_width`) carries only the small error of ``sum h^2 dx``.
Widths, the parabola and its distance to a profile are the measures of :mod:`physics.measures`; the grid
and exact cell averages are :mod:`physics.grid`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from physics.errors import DomainError, StepLimitError
from physics.frictionlaws import ConstantFriction, FrictionLaw
from physics.grid import piecewise_linear_cell_averages, uniform_spacing
from physics.linefit import fit_line
from physics.measures import fit_parabola, parabola_distance, second_moment_width
from physics.theory import spreading_coefficient_m_s

__all__ = [
    "SpreadingPrediction", "rectangle_profile", "roof_profile", "measured_profile", "stable_time_step_s",
    "self_similar_time_s", "spread", "StepLimitError", "transient_time_s", "RECTANGLE_TRANSIENT_TAU",
    "ROOF_TRANSIENT_TAU", "MEASURING_WINDOW_PERIODS", "box_release_transient_s", "required_shake_time_s",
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
    width_m : second-moment width ``W = sqrt(20 <(x - <x>)^2>)`` (m), from the cell averages.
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
    max_height_m: FloatArray
    section_m2: FloatArray
    steps: int
    blew_up: bool
    reached_edge: bool

    @property
    def parabola_width_m(self) -> FloatArray:
        """The paper's width per output time: the polynomial fit the DEM and measured profiles get
        (:func:`physics.measures.fit_parabola`), so that model and data are measured alike (m)."""
        return np.array([fit_parabola(self.x_m, h).width_m for h in self.height_m])

    def w3_slope_m3_s(self, start_s: float = 0.0, stop_s: float = math.inf) -> float:
        """Least-squares slope of ``W^3`` (second-moment width) against time on ``[start_s, stop_s]`` (m^3/s)."""
        keep = (self.t_s >= start_s) & (self.t_s <= stop_s) & np.isfinite(self.width_m)
        if np.count_nonzero(keep) < 2:
            raise DomainError(f"fewer than two output times in [{start_s}, {stop_s}] s; "
                              f"the prediction covers [{self.t_s[0]}, {self.t_s[-1]}] s")
        return fit_line(self.t_s[keep], self.width_m[keep] ** 3, resamples=0).slope


def rectangle_profile(x_m: ArrayLike, width_m: float, section_m2: float, centre_m: float = 0.0) -> FloatArray:
    """The layer as released from a confining box: height ``S/L`` over the box width ``L``.

    ``x_m`` uniform cell centres (m), ``width_m`` the box width ``L`` (m), ``section_m2`` the
    section ``S`` (m^2), ``centre_m`` the box centre (m). Returns exact cell averages (m).
    """
    h0 = section_m2 / width_m
    lo, hi = centre_m - 0.5 * width_m, centre_m + 0.5 * width_m
    return piecewise_linear_cell_averages(np.asarray(x_m, dtype=float), [lo, lo, hi, hi], [0.0, h0, h0, 0.0])


def roof_profile(x_m: ArrayLike, base_width_m: float, section_m2: float, top_width_m: float = 0.0,
                 centre_m: float = 0.0) -> FloatArray:
    """A roof-like layer of section ``S``: trapezoidal, or triangular for ``top_width_m = 0``.

    ``x_m`` uniform cell centres (m), ``base_width_m`` and ``top_width_m`` the widths at the base
    and of the flat top (m), ``section_m2`` the section (m^2), ``centre_m`` its centre (m).
    Returns exact cell averages (m).
    """
    if not 0.0 <= top_width_m < base_width_m:
        raise DomainError(f"top_width_m={top_width_m} must be in [0, base_width_m={base_width_m}) m")
    top = 2.0 * section_m2 / (base_width_m + top_width_m)
    b, t = 0.5 * base_width_m, 0.5 * top_width_m
    knots = np.array([-b, -t, t, b]) + centre_m
    return piecewise_linear_cell_averages(np.asarray(x_m, dtype=float), knots, [0.0, top, top, 0.0])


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
        raise DomainError("sample_x_m must be increasing and match sample_height_m in shape")
    knots_x = np.concatenate([[sx[0]], sx, [sx[-1]]])
    knots_h = np.concatenate([[0.0], sh, [0.0]])
    return piecewise_linear_cell_averages(np.asarray(x_m, dtype=float), knots_x, knots_h)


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
        raise DomainError(f"the friction law gives mu outside (0, inf) between 0 and {max_height_m} m")
    return heights, spreading_coefficient_m_s(mu, amplitude_m, frequency_hz, g)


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
        Uniform cell centres (m), e.g. from :func:`physics.grid.cell_centres`; the layer must stay inside.
    initial_height_m : array_like
        Initial cell averages (m), >= 0 (see :func:`rectangle_profile`, :func:`roof_profile`,
        :func:`measured_profile`).
    times_s : array_like
        Increasing output times (s), >= 0; 0 gives the initial profile.
    amplitude_m, frequency_hz : float
        Tray amplitude ``a`` (m) and frequency ``f`` (Hz).
    friction : float or FrictionLaw
        ``mu`` (dimensionless), or a law ``mu(height_m)`` from :mod:`physics.frictionlaws`.
    height : {"max", "local"}
        Evaluate a friction law at the maximum height ``H(t)`` (the paper's Eq. (9)) or at the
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
        Refuse (:class:`~physics.errors.StepLimitError`) to take more steps than this.

    Returns
    -------
    SpreadingPrediction
    """
    x = np.asarray(x_m, dtype=float)
    dx = uniform_spacing(x)
    h = np.array(initial_height_m, dtype=float)
    times = np.asarray(times_s, dtype=float)
    if h.shape != x.shape or np.any(h < 0) or not np.all(np.isfinite(h)):
        raise DomainError("initial_height_m must be finite, >= 0 and have the shape of x_m")
    if times.ndim != 1 or times.size == 0 or times[0] < 0 or np.any(np.diff(times) < 0):
        raise DomainError("times_s must be a non-empty increasing array of times >= 0 s")
    if not 0 < courant <= 1:
        raise DomainError(f"courant={courant} must be in (0, 1]")
    if not stability_control and (time_step_s is None or time_step_s <= 0):
        raise DomainError("without stability control, give the fixed time_step_s (s)")
    if height not in ("max", "local"):
        raise DomainError(f"height={height!r} must be 'max' or 'local'")
    h_max0 = float(h.max())
    table_h, table_u = _coefficient_table(friction, amplitude_m, frequency_hz, g, h_max0)
    frames = np.full((times.size, x.size), np.nan)
    with np.errstate(over="ignore", invalid="ignore"):  # only a blow-up (no stability control) overflows
        steps, blew_up, reached_edge = _integrate(h, frames, times, dx, table_h, table_u, height, courant,
                                                  stability_control, time_step_s, max_steps)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        width, _ = second_moment_width(x, frames, cell_averages=True)
        max_height = frames.max(axis=-1)
        section = frames.sum(axis=-1) * dx
    return SpreadingPrediction(x_m=x, t_s=times, height_m=frames, width_m=width,
                               max_height_m=max_height, section_m2=section, steps=steps, blew_up=blew_up,
                               reached_edge=reached_edge)


def transient_time_s(prediction: SpreadingPrediction, tolerance: float = 0.05) -> float:
    """When the profile enters, for good, ``tolerance`` of the self-similar parabola (s).

    Parameters
    ----------
    prediction : SpreadingPrediction
        A prediction with enough output times to resolve the transient.
    tolerance : float
        Largest :func:`physics.measures.parabola_distance` accepted (dimensionless).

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
#: within 5% (:func:`physics.measures.parabola_distance`) of the self-similar parabola. With constant ``U`` the problem
#: has no other scale, so this is one number; measured with this scheme: 1.30 (64 cells across the
#: box), 1.36 (128), 1.38 (256), 1.40 (512), converging slowly because of the front.
RECTANGLE_TRANSIENT_TAU: float = 1.4
#: The same for a triangular roof of base width ``L``: 0.34, 0.38, 0.41, 0.41.
ROOF_TRANSIENT_TAU: float = 0.4
#: The W^3 slope is fitted over at least this many vibration periods after the transient.
MEASURING_WINDOW_PERIODS = 10


def box_release_transient_s(amplitude_m: float, frequency_hz: float, section_m2: float, box_width_m: float,
                            mu: float, g: float = 9.81) -> float:
    """How long the initial transient of a layer released from a box lasts (s).

    ``1.4 tau``, ``tau = L^3/(72 S U)``: after it the profile stays within 5% of the parabola.

    Parameters
    ----------
    amplitude_m, frequency_hz : float
        Tray amplitude ``a`` (m) and frequency ``f`` (Hz).
    section_m2 : float
        Cross-section ``S`` (m^2).
    box_width_m : float
        Box width ``L`` (m).
    mu : float
        Assumed basal friction (dimensionless).
    g : float
        Gravity (m/s^2).

    Returns
    -------
    float
        The transient (s); inf if the layer does not spread (``mu >= Gamma``).
    """
    u = float(spreading_coefficient_m_s(mu, amplitude_m, frequency_hz, g))
    return RECTANGLE_TRANSIENT_TAU * self_similar_time_s(section_m2, box_width_m, u)


def required_shake_time_s(amplitude_m: float, frequency_hz: float, section_m2: float, box_width_m: float,
                          mu: float) -> float:
    """Shaking needed to leave the initial transient and then fit the W^3 slope (s).

    ``1.4 tau + max(tau, 10 / f)`` with ``tau = L^3/(72 S U)`` and ``U = a omega beta(Gamma/mu)/(2 mu)``.

    Parameters
    ----------
    amplitude_m : float
        Tray amplitude ``a`` (m).
    frequency_hz : float
        Vibration frequency ``f`` (Hz).
    section_m2 : float
        Cross-section ``S`` of the layer (m^2).
    box_width_m : float
        Width ``L`` of the confining box along the vibration (m).
    mu : float
        Assumed basal friction (dimensionless).

    Returns
    -------
    float
        The shaking time (s); inf if ``mu >= Gamma`` (the layer does not spread at all).
    """
    transient = box_release_transient_s(amplitude_m, frequency_hz, section_m2, box_width_m, mu)
    if math.isinf(transient):
        return math.inf
    tau = transient / RECTANGLE_TRANSIENT_TAU
    return transient + max(tau, MEASURING_WINDOW_PERIODS / frequency_hz)
