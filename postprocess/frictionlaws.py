"""Friction laws of the vibrated layer: Eqs. (10)-(11) of the paper, as pure functions and small classes.

The effective basal friction of the paper depends on the layer height (and, through the deep-layer
value, on the driving):

* Eq. (10): ``mu(H) = mu_inf + (mu_0 - mu_inf) exp(-H/(N d))`` with ``mu_0 ~ 0.37`` and
  ``N ~ 7.8`` for every run (``H`` the maximum height, ``d`` the grain diameter).
* Fig. 3c: ``mu_inf(I) ~ mu_P(I) = 0.67 - 0.22 (I - 1.5)^2`` with ``I = a omega/sqrt(g d)``.
* Eq. (11): ``mu = mu_0 + (mu_P(I) - mu_0) zeta(h/d)``, ``zeta(x) = 1 - exp(-x/N)``.

Eq. (11) is Eq. (10) with ``mu_inf = mu_P(I)``. Note that the caption of Fig. 3d defines
``zeta = (mu_P - mu)/(mu_P - mu_0)``, which with ``zeta = 1 - exp(-x/N)`` would send ``mu`` to ``mu_0``
in deep layers, against Eqs. (10)-(11); the code follows Eq. (11), i.e.
``zeta = (mu - mu_0)/(mu_P - mu_0)``.

Every law is a callable ``law(height_m) -> mu`` vectorized over heights, so that the continuum model
(:mod:`postprocess.continuum`) can evaluate it at the maximum height ``H`` or at the local ``h``,
and campaign-level fits can reuse the pure functions with their parameters.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from postprocess.theory import inertial_number

__all__ = [
    "MU_0",
    "N_GRAINS",
    "FrictionLaw",
    "ConstantFriction",
    "ExponentialHeightFriction",
    "InertialHeightFriction",
    "height_friction",
    "height_factor",
    "deep_layer_friction",
]

FloatArray = NDArray[np.float64]

#: Friction of a vanishingly thin layer, Eq. (10) (same for every run of the paper).
MU_0: float = 0.37
#: Number of grain diameters over which the friction reaches its deep-layer value, Eq. (10).
N_GRAINS: float = 7.8


def height_factor(height_over_diameter: ArrayLike, n_grains: float = N_GRAINS) -> FloatArray:
    """The height dependence ``zeta(x) = 1 - exp(-x/N)`` of Fig. 3d and Eq. (11).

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
    """Eq. (10): ``mu = mu_inf + (mu_0 - mu_inf) exp(-H/(N d))``.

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


def deep_layer_friction(inertial_number_: ArrayLike, peak: float = 0.67, curvature: float = 0.22,
                        peak_inertial_number: float = 1.5) -> FloatArray:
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
    """Eq. (10) with a free deep-layer friction ``mu_inf`` (see :func:`height_friction`)."""

    mu_inf: float
    mu_0: float = MU_0
    n_grains: float = N_GRAINS
    grain_diameter_m: float = 300e-6

    def __call__(self, height_m: ArrayLike) -> FloatArray:
        return height_friction(height_m, self.mu_inf, self.mu_0, self.n_grains, self.grain_diameter_m)


@dataclass(frozen=True)
class InertialHeightFriction:
    """Eq. (11): ``mu = mu_0 + (mu_P(I) - mu_0) zeta(h/d)``, the driving entering through ``I``."""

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
