"""The one set of profile measures: widths, shape, the parabola and its fit, the W^3 line. Pure functions.

Every measure of a height profile ``h(x)`` (m) and of a width series ``W(t)`` is written once, here,
and used by the continuum model, the DEM pipeline and measured profiles alike.

* The second-moment width ``W = sqrt(20 <(x - x_cm)^2>)`` (:func:`width_from_variance`,
  :func:`second_moment_width`): exact for the parabola ``h = 3S/(2W) [1 - (2x/W)^2]`` of Eq. (6),
  robust and free of any threshold.
* The shape deviation (:func:`shape_deviation`): the flatness ``kappa = <x^4>/<x^2>^2`` relative to
  the parabola's ``15/7``: 0 for the parabola, -0.16 for a rectangle, +0.12 for a roof (triangle),
  +0.40 for a Gaussian; and :func:`parabola_distance`, the largest gap to the parabola of the same
  section, centre and width.
* The parabola of Eq. (6) (:func:`parabola_profile`), sampled or as exact cell averages.
* The paper's second-order polynomial fit ``h = c0 + c1 x + c2 x^2`` on the central part of the
  profile (:func:`fit_parabola`): the distance between its roots is the width, its apex ``H``;
  for the parabola ``S = 2 H W / 3``. :class:`ParabolaFit` reports the residuals relative to ``H`` in
  the centre (``|x - x_c| < W/4``) and at the edges (``W/4 <= |x - x_c| < W/2``), which the paper
  found below 4% and about 10%.
* The profile's deviation from the parabola (:func:`parabola_deviation`): the rms gap, relative to
  ``H``, between the profile and the parabola of its own section, centre and width over the central
  part, measured on a smooth (Legendre) projection of the gap with the noise's share taken off, so
  that the binning noise of a DEM profile does not count as a deviation.

The W^3 line and its errors are :mod:`physics.linefit`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from physics.grid import cell_edges, uniform_spacing

__all__ = ["CENTRAL_FRACTION", "DEVIATION_DEGREE", "PARABOLA_FLATNESS", "ParabolaFit", "fit_parabola",
           "parabola_deviation", "parabola_distance", "parabola_profile", "profile_moments", "second_moment_width",
           "shape_deviation", "width_from_variance"]

FloatArray = NDArray[np.float64]

#: ``<x^4>/<x^2>^2`` of the parabola h ~ 1 - (2x/W)^2.
PARABOLA_FLATNESS = 15.0 / 7.0
#: The polynomial is fitted where |x - x_cm| < this fraction of W/2 (W from the second moment).
CENTRAL_FRACTION = 0.8
#: Highest Legendre degree of the smooth part of a profile's gap to the parabola (:func:`parabola_deviation`).
DEVIATION_DEGREE = 6


def _scalar_if_0d(values: FloatArray) -> FloatArray | float:
    return float(values) if np.ndim(values) == 0 else values


# --- widths and shape ------------------------------------------------------------------------------

def width_from_variance(variance_m2: ArrayLike) -> FloatArray | float:
    """``W = sqrt(20 <x^2>)`` (m) from the variance of a profile about its centre (m^2).

    The one place where ``W^2 = 20 var`` is written: exact for the parabola of Eq. (6). NaN for a
    negative (or NaN) variance; a float for a scalar, an array for an array.
    """
    variance = np.asarray(variance_m2, dtype=float)
    with np.errstate(invalid="ignore"):
        width = np.where(variance >= 0, np.sqrt(np.where(variance >= 0, 20.0 * variance, 0.0)), np.nan)
    return _scalar_if_0d(width)


def profile_moments(x_m: ArrayLike, height_m: ArrayLike) -> tuple[FloatArray | float, ...]:
    """Centre (m), variance (m^2) and fourth central moment (m^4) of sampled profiles h(x).

    Heights are used as they are (negative noise included), so noise of zero mean does not bias the
    moments; the samples must be evenly spaced. ``height_m`` may hold several profiles, the last axis
    along ``x``; NaN where a profile holds no positive total.
    """
    x = np.asarray(x_m, dtype=float)
    h = np.asarray(height_m, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        total = h.sum(axis=-1)
        empty = ~(total > 0) | (x.size == 0)
        centre = np.where(empty, np.nan, (h * x).sum(axis=-1) / np.where(empty, 1.0, total))
        dx = x - np.asarray(centre)[..., None]
        safe_total = np.where(empty, 1.0, total)
        variance = np.where(empty, np.nan, (h * dx * dx).sum(axis=-1) / safe_total)
        fourth = np.where(empty, np.nan, (h * dx**4).sum(axis=-1) / safe_total)
    return _scalar_if_0d(centre), _scalar_if_0d(variance), _scalar_if_0d(fourth)


def second_moment_width(x_m: ArrayLike, height_m: ArrayLike,
                        cell_averages: bool = False) -> tuple[FloatArray | float, FloatArray | float]:
    """``(W, x_cm)``: the second-moment width ``sqrt(20 <(x - x_cm)^2>)`` (m) of profiles and their centre (m).

    Parameters
    ----------
    x_m : array_like
        Sample positions or cell centres (m), evenly spaced.
    height_m : array_like
        Profiles (m), the last axis along ``x``.
    cell_averages : bool
        The heights are averages over uniform cells of width ``dx`` (the continuum model): the sum
        then overestimates the variance of a smooth profile by ``dx^2/12``, which is taken off.
    """
    centre, variance, _ = profile_moments(x_m, height_m)
    if cell_averages:
        dx = uniform_spacing(x_m)
        variance = np.asarray(variance) - dx * dx / 12.0
    return width_from_variance(variance), centre


def shape_deviation(variance_m2: float, fourth_moment_m4: float) -> float:
    """``kappa / (15/7) - 1`` (dimensionless): how far the profile's flatness is from the parabola's."""
    if not variance_m2 > 0:
        return math.nan
    return fourth_moment_m4 / variance_m2**2 / PARABOLA_FLATNESS - 1.0


# --- the parabola ----------------------------------------------------------------------------------

def parabola_profile(x_m: ArrayLike, width_m: ArrayLike, section_m2: ArrayLike, centre_m: ArrayLike = 0.0,
                     cell_averages: bool = False) -> FloatArray:
    """The self-similar droplet of Eq. (6): ``h = 3S/(2W) [1 - (2(x - x_c)/W)^2]`` (m), zero outside.

    Parameters
    ----------
    x_m : array_like
        Sample positions, or uniform cell centres with ``cell_averages`` (m).
    width_m, section_m2, centre_m : array_like
        Full width ``W`` (m), section ``S`` (m^2) and centre (m); arrays of shape ``(n,)`` give
        ``n`` profiles (shape ``(n, len(x_m))``).
    cell_averages : bool
        Return the exact averages over the cells centred on ``x_m`` (the continuum model's initial
        condition), not the values at ``x_m``.

    Returns
    -------
    ndarray
        Heights (m).
    """
    x = np.asarray(x_m, dtype=float)
    w = np.asarray(width_m, dtype=float)[..., None]
    s = np.asarray(section_m2, dtype=float)[..., None]
    c = np.asarray(centre_m, dtype=float)[..., None]
    if cell_averages:
        edges = cell_edges(x)
        xi = np.clip(edges - c, -0.5 * w, 0.5 * w)
        antiderivative = 1.5 * s / w * (xi - 4.0 * xi**3 / (3.0 * w * w))
        heights = np.diff(antiderivative, axis=-1) / np.diff(edges)
    else:
        heights = np.maximum(1.5 * s / w * (1.0 - (2.0 * (x - c) / w) ** 2), 0.0)
    return heights


def parabola_distance(x_m: ArrayLike, height_m: ArrayLike) -> FloatArray | float:
    """How far cell-averaged profiles are from the self-similar parabola of the same section, centre and width.

    Parameters
    ----------
    x_m : array_like
        Uniform cell centres (m).
    height_m : array_like
        Profiles (m) as cell averages, the last axis along ``x``.

    Returns
    -------
    ndarray
        ``max |h - h_parabola| / max h_parabola`` (dimensionless), with the parabola of Eq. (6) of
        the same section, centre of mass and second-moment width.
    """
    x = np.asarray(x_m, dtype=float)
    h = np.atleast_2d(np.asarray(height_m, dtype=float))
    dx = uniform_spacing(x)
    width, centre = second_moment_width(x, h, cell_averages=True)
    reference = parabola_profile(x, width, h.sum(axis=-1) * dx, centre, cell_averages=True)
    distance = np.abs(h - reference).max(axis=-1) / reference.max(axis=-1)
    return float(distance[0]) if np.ndim(height_m) == 1 else distance


@dataclass(frozen=True)
class ParabolaFit:
    """The polynomial fit ``h = c0 + c1 x + c2 x^2`` of one profile (SI units).

    ``width_m`` is the distance between the roots, ``height_m`` the maximum, ``centre_m`` where it
    is, ``section_m2 = 2 H W / 3``; residuals are root-mean-square of ``(h - fit)/H``.
    ``ok`` is False when the fitted curve is not a cap (``c2 >= 0``) or too few points were fitted.
    """

    width_m: float
    height_m: float
    centre_m: float
    section_m2: float
    residual_rms: float
    residual_centre: float
    residual_edge: float
    n_points: int
    coefficients: tuple[float, float, float]
    ok: bool

    @classmethod
    def failed(cls, n_points: int = 0) -> "ParabolaFit":
        nan = math.nan
        return cls(nan, nan, nan, nan, nan, nan, nan, n_points, (nan, nan, nan), False)


def _rms(values: FloatArray) -> float:
    return float(np.sqrt(np.mean(values**2))) if values.size else math.nan


def _first_guess(x: FloatArray, h: FloatArray) -> tuple[float, float]:
    """Width and centre from the second moment of the hump: the contiguous samples around the
    maximum of a 5-sample running mean that stay above a tenth of it (noise far away left out)."""
    if x.size < 3:
        return math.nan, math.nan
    smooth = np.convolve(h, np.ones(5) / 5.0, mode="same") if h.size >= 5 else h
    peak = int(np.argmax(smooth))
    above = smooth > 0.1 * smooth[peak]
    low = peak
    while low > 0 and above[low - 1]:
        low -= 1
    high = peak
    while high < h.size - 1 and above[high + 1]:
        high += 1
    width, centre = second_moment_width(x[low: high + 1], h[low: high + 1])
    return float(width), float(centre)


def fit_parabola(x_m: ArrayLike, h_m: ArrayLike, central_fraction: float = CENTRAL_FRACTION,
                 iterations: int = 2) -> ParabolaFit:
    """The paper's second-order polynomial fit of h(x) on the central part of the profile.

    Parameters
    ----------
    x_m, h_m : array_like
        Profile samples: positions (m) and heights (m), evenly spaced.
    central_fraction : float
        The window: fit where ``|x - x_c| < central_fraction * W/2``; ``W`` and ``x_c`` start from
        the second moment of the hump (samples above a tenth of the smoothed maximum, so that noise
        far from the layer does not count) and are then taken from the previous fit (``iterations``
        times).
    iterations : int
        Number of fits (each refines the central window).

    Returns
    -------
    ParabolaFit
        Width, height, centre, ``S = 2HW/3`` and residuals relative to ``H`` (over the whole
        support ``|x - x_c| < W/2``, its centre ``< W/4`` and its edges); not ``ok`` for a profile
        that is not a finite hump.
    """
    x = np.asarray(x_m, dtype=float)
    h = np.asarray(h_m, dtype=float)
    if not (np.all(np.isfinite(h)) and np.all(np.isfinite(x))):
        return ParabolaFit.failed()
    width, centre = _first_guess(x, h)
    if not math.isfinite(width) or width <= 0:
        return ParabolaFit.failed()
    n_points = 0
    height = math.nan
    for _ in range(max(1, iterations)):
        window = np.abs(x - centre) < central_fraction * width / 2.0
        n_points = int(window.sum())
        if n_points < 4:
            return ParabolaFit.failed(n_points)
        scale = width / 2.0
        u = (x[window] - centre) / scale  # well-conditioned variable
        b2, b1, b0 = np.polyfit(u, h[window], 2)
        if not b2 < 0:
            return ParabolaFit.failed(n_points)
        vertex_u = -b1 / (2.0 * b2)
        height = b0 - b1 * b1 / (4.0 * b2)
        if not height > 0:
            return ParabolaFit.failed(n_points)
        centre, width = centre + vertex_u * scale, 2.0 * math.sqrt(-height / b2) * scale
    height_fit = height
    a = -height_fit / (width / 2.0) ** 2  # h = H + a (x - x_c)^2
    c2 = a
    c1 = -2.0 * a * centre
    c0 = height_fit + a * centre * centre
    fit = np.maximum(height_fit + a * (x - centre) ** 2, 0.0)
    relative = (h - fit) / height_fit
    distance = np.abs(x - centre)
    support = distance < width / 2.0
    inner = distance < width / 4.0
    return ParabolaFit(width_m=float(width), height_m=float(height_fit), centre_m=float(centre),
                       section_m2=float(2.0 * height_fit * width / 3.0),
                       residual_rms=_rms(relative[support]), residual_centre=_rms(relative[inner]),
                       residual_edge=_rms(relative[support & ~inner]), n_points=n_points,
                       coefficients=(float(c0), float(c1), float(c2)), ok=True)


def parabola_deviation(x_m: ArrayLike, h_m: ArrayLike, width_m: float, section_m2: float, centre_m: float,
                       central_fraction: float = CENTRAL_FRACTION, degree: int = DEVIATION_DEGREE) -> float:
    """How far a profile is from the parabola of Eq. (6) with its own section, centre and width: an rms, relative to H.

    The gap ``r = (h - p)/H`` between the profile and the parabola ``p`` of section ``S``, centre
    ``x_c`` and second-moment width ``W`` (as exact cell averages, ``H`` its apex) is taken over the
    central part ``|x - x_c| < central_fraction * W/2``. Its smooth part is the least-squares
    Legendre series of degree ``degree`` in ``u = 2(x - x_c)/(central_fraction W)``; the binning noise
    of a DEM profile (about 4% of H per 2 d bin, frozen in the packing) lives at the bin scale and
    leaves through the residual. The result is the rms of the smooth part with the noise's expected
    share taken off: ``sqrt(max(0, mean(s^2) - sigma^2 (degree + 1)/m))``, ``sigma^2`` the residual
    variance and ``m`` the number of samples, which is unbiased for white noise.

    For the continuum model's releases (:mod:`physics.continuum`) a deviation of 2% is where the
    largest gap anywhere (:func:`parabola_distance`) falls to 5%: at 1.38 tau for the box release
    (rectangle) and 0.40 tau for a roof, tau = L^3/(72 S U).

    Parameters
    ----------
    x_m, h_m : array_like
        Profile samples: evenly spaced positions (m) and heights (m).
    width_m, section_m2, centre_m : float
        ``W`` (m), ``S`` (m^2) and ``x_c`` (m) of the reference parabola, e.g. the second-moment width,
        ``sum(h) dx`` and the centre of mass.
    central_fraction : float
        The part of the width compared (the paper's central part; the polynomial fit's window).
    degree : int
        Legendre degree of the smooth part (6 resolves the box release's gap from 0.3 tau on).

    Returns
    -------
    float
        The deviation (dimensionless); NaN for a profile with fewer than ``degree + 5`` samples
        in the central part or a parabola that is not a finite hump.
    """
    x = np.asarray(x_m, dtype=float)
    h = np.asarray(h_m, dtype=float)
    if not (width_m > 0 and section_m2 > 0 and math.isfinite(centre_m)) or x.size < 2:
        return math.nan
    reference = parabola_profile(x, width_m, section_m2, centre_m, cell_averages=True)
    apex = float(reference.max())
    u = 2.0 * (x - centre_m) / (central_fraction * width_m)
    inside = np.abs(u) < 1.0
    m = int(inside.sum())
    terms = degree + 1
    if not apex > 0 or m < terms + 4 or not np.all(np.isfinite(h[inside])):
        return math.nan
    gap = (h[inside] - reference[inside]) / apex
    basis = np.polynomial.legendre.legvander(u[inside], degree)
    coefficients, *_ = np.linalg.lstsq(basis, gap, rcond=None)
    smooth = basis @ coefficients
    noise_variance = float(((gap - smooth) ** 2).sum()) / (m - terms)
    mean_square = float(np.mean(smooth**2)) - noise_variance * terms / m
    return math.sqrt(max(mean_square, 0.0))
