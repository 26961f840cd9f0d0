"""Fits of one profile h(x): second-moment width and the paper's parabola. Pure functions.

Two widths describe a profile, both in metres:

* the second-moment width ``W = sqrt(20 <(x - x_cm)^2>)`` (exact for the parabola
  ``h = 3S/(2W) [1 - (2x/W)^2]``), robust and free of any threshold;
* the width of the paper's second-order polynomial fit ``h = c0 + c1 x + c2 x^2`` on the central part
  of the profile, the distance between the roots of the fitted parabola, with its maximum ``H``.

For the parabola ``S = 2 H W / 3``; :class:`ParabolaFit` reports the residuals of the fit relative
to ``H`` in the centre (``|x - x_c| < W/4``) and at the edges (``W/4 <= |x - x_c| < W/2``), which the
paper found below 4% and about 10%.

The shape deviation used to find the end of the initial transient is the flatness
``kappa = <x^4> / <x^2>^2`` of the profile relative to the parabola's ``15/7``:
0 for the parabola, -0.16 for a rectangle, +0.12 for a roof (triangle), +0.40 for a Gaussian.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: ``<x^4>/<x^2>^2`` of the parabola h ~ 1 - (2x/W)^2.
PARABOLA_FLATNESS = 15.0 / 7.0
#: The polynomial is fitted where |x - x_cm| < this fraction of W/2 (W from the second moment).
CENTRAL_FRACTION = 0.8


def width_from_variance(variance_m2: float) -> float:
    """``W = sqrt(20 <x^2>)`` (m) from the variance of the profile about its centre (m^2)."""
    return math.sqrt(20.0 * variance_m2) if variance_m2 >= 0 else math.nan


def shape_deviation(variance_m2: float, fourth_moment_m4: float) -> float:
    """``kappa / (15/7) - 1`` (dimensionless): how far the profile's flatness is from the parabola's."""
    if not variance_m2 > 0:
        return math.nan
    return fourth_moment_m4 / variance_m2**2 / PARABOLA_FLATNESS - 1.0


def profile_moments(x_m: ArrayLike, h_m: ArrayLike) -> tuple[float, float, float]:
    """Centre (m), variance (m^2) and fourth central moment (m^4) of a sampled profile h(x).

    Heights are used as they are (negative noise included), so noise of zero mean does not bias
    the moments; the samples must be evenly spaced.
    """
    x = np.asarray(x_m, dtype=float)
    h = np.asarray(h_m, dtype=float)
    total = h.sum()
    if x.size == 0 or not total > 0:
        return math.nan, math.nan, math.nan
    centre = float((h * x).sum() / total)
    dx = x - centre
    return centre, float((h * dx * dx).sum() / total), float((h * dx**4).sum() / total)


def second_moment_width(x_m: ArrayLike, h_m: ArrayLike) -> tuple[float, float]:
    """``(W, x_cm)``: the width ``sqrt(20 <(x - x_cm)^2>)`` (m) of a profile and its centre (m)."""
    centre, variance, _ = profile_moments(x_m, h_m)
    return width_from_variance(variance), centre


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
    return second_moment_width(x[low: high + 1], h[low: high + 1])


def fit_parabola(x_m: ArrayLike, h_m: ArrayLike, central_fraction: float = CENTRAL_FRACTION,
                 iterations: int = 2) -> ParabolaFit:
    """The paper's second-order polynomial fit of h(x) on the central part of the profile.

    Parameters
    ----------
    x_m, h_m : array_like
        Profile samples: positions (m) and heights (m), evenly spaced.
    central_fraction : float
        Fit where ``|x - x_c| < central_fraction * W/2``; ``W`` and ``x_c`` start from the second
        moment of the hump (samples above a tenth of the smoothed maximum, so that noise far from
        the layer does not count) and are then taken from the previous fit (``iterations`` times).
    iterations : int
        Number of fits (each refines the central window).

    Returns
    -------
    ParabolaFit
        Width, height, centre, ``S = 2HW/3`` and residuals relative to ``H`` (over the whole
        support ``|x - x_c| < W/2``, its centre ``< W/4`` and its edges).
    """
    x = np.asarray(x_m, dtype=float)
    h = np.asarray(h_m, dtype=float)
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


def parabola_profile(x_m: ArrayLike, width_m: float, section_m2: float, centre_m: float = 0.0) -> FloatArray:
    """The self-similar profile ``h = 3S/(2W) [1 - (2(x - x_c)/W)^2]`` (m), zero outside, Eq. (6)."""
    x = np.asarray(x_m, dtype=float)
    height = 1.5 * section_m2 / width_m
    return np.maximum(height * (1.0 - (2.0 * (x - centre_m) / width_m) ** 2), 0.0)
