"""Friction laws of the vibrated layer: Eqs. (9)-(10) of the paper, as pure functions and small classes.

The effective basal friction of the paper depends on the layer height (and, through the deep-layer
value, on the driving):

* Eq. (9): ``mu(H) = mu_inf + (mu_0 - mu_inf) exp(-H/(N d))`` with ``mu_0 ~ 0.37`` and
  ``N ~ 7.8`` for every run (``H`` the maximum height, ``d`` the grain diameter).
* Fig. 3c: ``mu_inf(I) ~ mu_P(I) = 0.67 - 0.22 (I - 1.5)^2`` with ``I = a omega/sqrt(g d)``.
* Eq. (10): ``mu = mu_0 + (mu_P(I) - mu_0) zeta(h/d)``, ``zeta(x) = 1 - exp(-x/N)``.

Eq. (10) is Eq. (9) with ``mu_inf = mu_P(I)``. Note that the caption of Fig. 3d defines
``zeta = (mu_P - mu)/(mu_P - mu_0)``, which with ``zeta = 1 - exp(-x/N)`` would send ``mu`` to ``mu_0``
in deep layers, against Eqs. (9)-(10); the code follows Eq. (10), i.e.
``zeta = (mu - mu_0)/(mu_P - mu_0)``.

Every law is a callable ``law(height_m) -> mu`` vectorized over heights, so that the continuum model
(:mod:`physics.continuum`) can evaluate it at the maximum height ``H`` or at the local ``h``,
and campaign-level fits can reuse the pure functions with their parameters. :func:`fit_height_law`
fits Eq. (9) to local ``(H, mu)`` points.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import curve_fit

from physics.theory import inertial_number

__all__ = [
    "MU_0",
    "N_GRAINS",
    "MU_P_PEAK",
    "MU_P_CURVATURE",
    "MU_P_PEAK_INERTIAL_NUMBER",
    "FrictionLaw",
    "ConstantFriction",
    "ExponentialHeightFriction",
    "InertialHeightFriction",
    "height_friction",
    "height_factor",
    "deep_layer_friction",
    "HeightLawFit",
    "fit_height_law",
]

FloatArray = NDArray[np.float64]

#: Friction of a vanishingly thin layer, Eq. (9) (same for every run of the paper).
MU_0: float = 0.37
#: Number of grain diameters over which the friction reaches its deep-layer value, Eq. (9).
N_GRAINS: float = 7.8
#: The parabola mu_P(I) = MU_P_PEAK - MU_P_CURVATURE (I - MU_P_PEAK_INERTIAL_NUMBER)^2 fitted to mu_inf in Fig. 3c.
MU_P_PEAK: float = 0.67
MU_P_CURVATURE: float = 0.22
MU_P_PEAK_INERTIAL_NUMBER: float = 1.5


def height_factor(height_over_diameter: ArrayLike, n_grains: float = N_GRAINS) -> FloatArray:
    """The height dependence ``zeta(x) = 1 - exp(-x/N)`` of Fig. 3d and Eq. (10).

    Parameters
    ----------
    height_over_diameter : array_like
        Layer height in grain diameters, ``h/d`` (dimensionless), >= 0.
    n_grains : float
        ``N`` (grain diameters).

    Returns
    -------
    ndarray
        ``zeta`` (dimensionless), 0 for a vanishing layer, -> 1 for a deep one.
    """
    return -np.expm1(-np.asarray(height_over_diameter, dtype=float) / n_grains)


def height_friction(height_m: ArrayLike, mu_inf: ArrayLike, mu_0: float = MU_0, n_grains: float = N_GRAINS,
                    grain_diameter_m: float = 300e-6) -> FloatArray:
    """Eq. (9): ``mu = mu_inf + (mu_0 - mu_inf) exp(-H/(N d))``.

    Parameters
    ----------
    height_m : array_like
        Layer height (m): the maximum height ``H`` in the paper, or a local height ``h``.
    mu_inf : array_like
        Friction of a deep layer (dimensionless).
    mu_0 : float
        Friction of a vanishing layer (dimensionless).
    n_grains : float
        ``N`` (grain diameters).
    grain_diameter_m : float
        ``d`` (m).

    Returns
    -------
    ndarray
        ``mu`` (dimensionless).
    """
    mu_inf = np.asarray(mu_inf, dtype=float)
    zeta = height_factor(np.asarray(height_m, dtype=float) / grain_diameter_m, n_grains)
    return mu_0 + (mu_inf - mu_0) * zeta


def deep_layer_friction(inertial_number_: ArrayLike, peak: float = MU_P_PEAK, curvature: float = MU_P_CURVATURE,
                        peak_inertial_number: float = MU_P_PEAK_INERTIAL_NUMBER) -> FloatArray:
    """The parabola ``mu_P(I) = 0.67 - 0.22 (I - 1.5)^2`` fitted to ``mu_inf`` in Fig. 3c.

    Parameters
    ----------
    inertial_number_ : array_like
        ``I = a omega / sqrt(g d)`` (dimensionless).
    peak, curvature, peak_inertial_number : float
        The parabola's maximum, curvature and position (dimensionless).

    Returns
    -------
    ndarray
        ``mu_P`` (dimensionless). A fit over the paper's range of ``I`` (about 0.5 to 2.5); it turns
        negative far outside it, which the caller should not ask for.
    """
    i = np.asarray(inertial_number_, dtype=float)
    return peak - curvature * (i - peak_inertial_number) ** 2


@runtime_checkable
class FrictionLaw(Protocol):
    """A friction coefficient as a function of the layer height: ``law(height_m) -> mu``."""

    def __call__(self, height_m: ArrayLike) -> FloatArray:
        ...


@dataclass(frozen=True)
class ConstantFriction:
    """``mu`` independent of the height (the paper's Eq. (5) with constant ``U``)."""

    mu: float

    def __call__(self, height_m: ArrayLike) -> FloatArray:
        return np.full(np.shape(height_m), float(self.mu))


@dataclass(frozen=True)
class ExponentialHeightFriction:
    """Eq. (9) with a free deep-layer friction ``mu_inf`` (see :func:`height_friction`)."""

    mu_inf: float
    mu_0: float = MU_0
    n_grains: float = N_GRAINS
    grain_diameter_m: float = 300e-6

    def __call__(self, height_m: ArrayLike) -> FloatArray:
        return height_friction(height_m, self.mu_inf, self.mu_0, self.n_grains, self.grain_diameter_m)


@dataclass(frozen=True)
class InertialHeightFriction:
    """Eq. (10): ``mu = mu_0 + (mu_P(I) - mu_0) zeta(h/d)``, the driving entering through ``I``."""

    inertial_number: float
    grain_diameter_m: float = 300e-6
    mu_0: float = MU_0
    n_grains: float = N_GRAINS
    peak: float = 0.67
    curvature: float = 0.22
    peak_inertial_number: float = 1.5

    @classmethod
    def from_driving(cls, amplitude_m: float, frequency_hz: float, grain_diameter_m: float = 300e-6,
                     g: float = 9.81, **parameters: float) -> "InertialHeightFriction":
        """The law for a tray amplitude ``a`` (m), frequency ``f`` (Hz) and grain diameter ``d`` (m)."""
        i = float(inertial_number(amplitude_m, frequency_hz, grain_diameter_m, g))
        return cls(inertial_number=i, grain_diameter_m=grain_diameter_m, **parameters)

    @property
    def mu_inf(self) -> float:
        """Deep-layer friction ``mu_P(I)`` (dimensionless)."""
        return float(deep_layer_friction(self.inertial_number, self.peak, self.curvature,
                                         self.peak_inertial_number))

    def __call__(self, height_m: ArrayLike) -> FloatArray:
        return height_friction(height_m, self.mu_inf, self.mu_0, self.n_grains, self.grain_diameter_m)


@dataclass(frozen=True)
class HeightLawFit:
    """Eq. (9) fitted to local (H, mu) points; errors from the fit's covariance (0 for fixed values)."""

    mu_inf: float
    mu_0: float
    n_grains: float
    mu_inf_stderr: float
    mu_0_stderr: float
    n_grains_stderr: float
    free: tuple[str, ...]
    n_points: int
    ok: bool

    def as_dict(self) -> dict:
        return {"law": "mu = mu_inf + (mu_0 - mu_inf) exp(-H/(N d))", "mu_inf": self.mu_inf, "mu_0": self.mu_0,
                "n_grains": self.n_grains, "mu_inf_stderr": self.mu_inf_stderr, "mu_0_stderr": self.mu_0_stderr,
                "n_grains_stderr": self.n_grains_stderr, "free": list(self.free), "n_points": self.n_points,
                "ok": self.ok}


def fit_height_law(height_m: ArrayLike, mu: ArrayLike, grain_diameter_m: float, mu_0: float | None = MU_0,
                   n_grains: float | None = N_GRAINS) -> HeightLawFit:
    """Fit ``mu = mu_inf + (mu_0 - mu_inf) exp(-H/(N d))`` (Eq. (9)) to local friction points.

    By default only ``mu_inf`` is free and ``mu_0 = 0.37``, ``N = 7.8`` are the paper's values for
    every run, as in the paper; pass ``mu_0=None`` and/or ``n_grains=None`` to fit them too (that
    needs heights spanning several N d).

    Parameters
    ----------
    height_m, mu : array_like
        Local maximum heights (m) and friction coefficients (dimensionless); NaNs are dropped.
    grain_diameter_m : float
        ``d`` (m).
    mu_0, n_grains : float or None
        Fixed values, or None to fit them.

    Returns
    -------
    HeightLawFit
        ``ok`` False (and NaNs) with fewer points than free parameters + 2, or when the fit fails.
    """
    h = np.asarray(height_m, dtype=float)
    m = np.asarray(mu, dtype=float)
    keep = np.isfinite(h) & np.isfinite(m)
    h, m = h[keep], m[keep]
    free = ("mu_inf",) + (("mu_0",) if mu_0 is None else ()) + (("n_grains",) if n_grains is None else ())
    nan = math.nan
    if h.size < len(free) + 2:
        return HeightLawFit(nan, nan, nan, nan, nan, nan, free, int(h.size), False)
    guess = {"mu_inf": float(m.max()), "mu_0": max(0.05, float(m.min()) - 0.1),
             "n_grains": max(1.0, float(np.median(h)) / grain_diameter_m)}
    bounds = {"mu_inf": (0.0, 3.0), "mu_0": (0.0, 3.0), "n_grains": (0.1, 200.0)}

    def model(heights: np.ndarray, *values: float) -> np.ndarray:
        p = dict(zip(free, values))
        return height_friction(heights, p["mu_inf"], p.get("mu_0", mu_0), p.get("n_grains", n_grains),
                               grain_diameter_m)

    try:
        params, covariance = curve_fit(model, h, m, p0=[guess[k] for k in free],
                                       bounds=([bounds[k][0] for k in free], [bounds[k][1] for k in free]),
                                       maxfev=20000)
    except (RuntimeError, ValueError):
        return HeightLawFit(nan, nan, nan, nan, nan, nan, free, int(h.size), False)
    errors = np.sqrt(np.diag(covariance)) if np.all(np.isfinite(covariance)) else np.full(len(free), nan)
    value = dict(zip(free, map(float, params)))
    error = dict(zip(free, map(float, errors)))
    return HeightLawFit(value["mu_inf"], value.get("mu_0", mu_0), value.get("n_grains", n_grains),
                        error["mu_inf"], error.get("mu_0", 0.0), error.get("n_grains", 0.0), free, int(h.size), True)
