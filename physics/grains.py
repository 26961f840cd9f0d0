"""From grains to the height profile h(x) of a DEM layer: packed-equivalent heights. Pure functions.

The layer of a thin periodic slice (width ``L_y`` along y) is turned into the depth-integrated
height of the paper's Saint-Venant description:

    h(x) = (grain volume in the bin around x) / (bin width * L_y * phi)

with ``phi`` the packing fraction measured in the core of the layer (:func:`core_packing_fraction`).
Each grain's volume is shared between the bins its sphere overlaps (exact spherical slab
volumes), so the grain volume is conserved to rounding and the cross-section

    S = V_grains / (L_y * phi) = sum(h) * bin width

stays constant as long as no grain is lost (:func:`section_from_grains`).

The default bin width is :data:`BIN_WIDTH_DIAMETERS` = 2 grain diameters: one bin must hold a whole
sphere (bins narrower than a diameter are refused), and at 2 d a 4 d wide slice holds about 50
grains per bin in a 6 d deep layer, which keeps the binning noise near 10%.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from physics.errors import DomainError
from physics.measures import width_from_variance

FloatArray = NDArray[np.float64]

#: Default bin width of h(x), in (mean) grain diameters.
BIN_WIDTH_DIAMETERS = 2.0
#: The core where the packing fraction is measured: |x - x_cm| below this fraction of W/2 ...
CORE_HALF_WIDTH_FRACTION = 0.5
#: ... and from this many diameters above the floor (the first layer is ordered by the wall) ...
CORE_FLOOR_GAP_DIAMETERS = 1.0
#: ... to this many diameters below the local surface (the rough top is not packed).
CORE_SURFACE_GAP_DIAMETERS = 1.5


def grain_volumes_m3(radius_m: ArrayLike) -> FloatArray:
    """Sphere volumes ``4/3 pi r^3`` (m^3) of grains of radius ``radius_m`` (m)."""
    r = np.asarray(radius_m, dtype=float)
    return 4.0 / 3.0 * math.pi * r**3


def fraction_below(plane_m: ArrayLike, centre_m: ArrayLike, radius_m: ArrayLike) -> FloatArray:
    """Fraction of each sphere's volume on the low side of a plane (a spherical cap), dimensionless.

    Parameters
    ----------
    plane_m : array_like
        Position of the plane along the axis (m).
    centre_m, radius_m : array_like
        Sphere centres along the same axis and radii (m).
    """
    r = np.asarray(radius_m, dtype=float)
    u = np.clip((np.asarray(plane_m, dtype=float) - np.asarray(centre_m, dtype=float)) / r, -1.0, 1.0)
    cap = 1.0 + u  # cap height over r
    return cap * cap * (3.0 - cap) / 4.0


def section_from_grains(radius_m: ArrayLike, slice_width_m: float, packing_fraction: float) -> float:
    """Cross-section ``S = V / (L_y phi)`` (m^2) of a layer of grains with radii ``radius_m`` (m).

    Parameters
    ----------
    radius_m : array_like
        Grain radii (m).
    slice_width_m : float
        Width of the periodic slice along y, ``L_y`` (m).
    packing_fraction : float
        Solid fraction of the packed layer, ``phi`` (dimensionless, 0 < phi < 0.75).
    """
    _check_packing(packing_fraction)
    return float(grain_volumes_m3(radius_m).sum() / (slice_width_m * packing_fraction))


def _check_packing(packing_fraction: float) -> None:
    if not (0.0 < packing_fraction < 0.75):
        raise DomainError(f"packing_fraction = {float(packing_fraction):g} is not allowed; it must be in (0, 0.75) "
                        f"(random close packing of spheres is about 0.64): check the dump's radius column")


@dataclass(frozen=True)
class HeightProfile:
    """A packed-equivalent height profile: bin centres ``x_m`` (m) and heights ``h_m`` (m)."""

    x_m: FloatArray
    h_m: FloatArray
    bin_width_m: float
    packing_fraction: float

    @property
    def section_m2(self) -> float:
        """Cross-section ``S = sum(h) * bin width`` (m^2)."""
        return float(self.h_m.sum() * self.bin_width_m)


def height_profile(x_m: ArrayLike, radius_m: ArrayLike, slice_width_m: float, packing_fraction: float,
                   bin_width_m: float, x_origin_m: float = 0.0) -> HeightProfile:
    """h(x) as packed-equivalent height: grain volume per bin / (bin width * L_y * phi).

    Parameters
    ----------
    x_m, radius_m : array_like
        Grain centres along x (m) and radii (m).
    slice_width_m : float
        Width of the periodic slice along y, ``L_y`` (m).
    packing_fraction : float
        ``phi`` (dimensionless), e.g. from :func:`core_packing_fraction`.
    bin_width_m : float
        Bin width (m), at least the largest grain diameter; bins have edges at
        ``x_origin_m + k * bin_width_m``.
    x_origin_m : float
        Where a bin edge sits (m); the box centre x = 0 by default.

    Returns
    -------
    HeightProfile
        Bins covering every grain, with ``sum(h) * bin width == V / (L_y phi)`` to rounding.
    """
    _check_packing(packing_fraction)
    x = np.asarray(x_m, dtype=float)
    r = np.broadcast_to(np.asarray(radius_m, dtype=float), x.shape)
    if x.size == 0:
        return HeightProfile(np.empty(0), np.empty(0), bin_width_m, packing_fraction)
    if not bin_width_m >= 2.0 * float(r.max()):
        raise DomainError(f"bin_width_m = {float(bin_width_m):g} is not allowed; it must be at least the largest grain "
                        f"diameter, {2.0 * float(r.max()):.3g} m: use a bin width of {BIN_WIDTH_DIAMETERS:g} d or more")
    first = math.floor((float((x - r).min()) - x_origin_m) / bin_width_m)
    last = math.ceil((float((x + r).max()) - x_origin_m) / bin_width_m)
    n_bins = max(1, last - first)
    k = np.floor((x - x_origin_m) / bin_width_m).astype(np.int64) - first  # bin of each centre
    k = np.clip(k, 0, n_bins - 1)
    left_edge = x_origin_m + (k + first) * bin_width_m
    volume = grain_volumes_m3(r)
    to_left = volume * fraction_below(left_edge, x, r)  # the part below the bin's left edge
    to_right = volume * (1.0 - fraction_below(left_edge + bin_width_m, x, r))
    per_bin = np.bincount(k, weights=volume - to_left - to_right, minlength=n_bins)
    per_bin += np.bincount(np.maximum(k - 1, 0), weights=to_left, minlength=n_bins)
    per_bin += np.bincount(np.minimum(k + 1, n_bins - 1), weights=to_right, minlength=n_bins)
    centres = x_origin_m + (np.arange(n_bins) + first + 0.5) * bin_width_m
    heights = per_bin / (bin_width_m * slice_width_m * packing_fraction)
    return HeightProfile(centres, heights, bin_width_m, packing_fraction)


def volume_moments(x_m: ArrayLike, radius_m: ArrayLike) -> tuple[float, float, float]:
    """Centre of mass, variance and fourth central moment along x of the grains' volume.

    Each sphere counts as its volume spread over its extent (a uniform ball has variance ``r^2/5``
    and fourth moment ``3 r^4/35`` about its centre along one axis), so these are the moments of the
    packed-equivalent profile without any binning.

    Returns
    -------
    tuple of float
        ``x_cm`` (m), ``<(x - x_cm)^2>`` (m^2), ``<(x - x_cm)^4>`` (m^4).
    """
    x = np.asarray(x_m, dtype=float)
    r = np.broadcast_to(np.asarray(radius_m, dtype=float), x.shape)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    weight = r**3
    total = weight.sum()
    centre = float((weight * x).sum() / total)
    dx = x - centre
    var_ball = r * r / 5.0
    variance = float((weight * (dx * dx + var_ball)).sum() / total)
    fourth = float((weight * (dx**4 + 6.0 * dx * dx * var_ball + 3.0 * r**4 / 35.0)).sum() / total)
    return centre, variance, fourth


def core_packing_fraction(x_m: ArrayLike, z_m: ArrayLike, radius_m: ArrayLike, slice_width_m: float,
                          grain_diameter_m: float | None = None) -> float:
    """Solid fraction in the core of the layer (dimensionless), or NaN for a layer too thin to have one.

    The core is the box ``|x - x_cm| < CORE_HALF_WIDTH_FRACTION * W/2`` (W the second-moment width
    of the grains' volume, :func:`physics.measures.width_from_variance`), across the whole slice in
    y, from ``CORE_FLOOR_GAP_DIAMETERS`` d above the floor z = 0 to ``CORE_SURFACE_GAP_DIAMETERS`` d
    below the surface (the 90th percentile of the grain tops in that x range). The grain volume inside the box is counted with exact spherical
    slab fractions along z and along x (their product: spheres cut by two planes at once are rare).

    Parameters
    ----------
    x_m, z_m, radius_m : array_like
        Grain centres (m) and radii (m).
    slice_width_m : float
        ``L_y`` (m).
    grain_diameter_m : float, optional
        ``d`` (m); the mean grain diameter by default.
    """
    x = np.asarray(x_m, dtype=float)
    z = np.asarray(z_m, dtype=float)
    r = np.broadcast_to(np.asarray(radius_m, dtype=float), x.shape)
    if x.size < 10:
        return math.nan
    d = float(2.0 * r.mean()) if grain_diameter_m is None else grain_diameter_m
    centre, variance, _ = volume_moments(x, r)
    half = CORE_HALF_WIDTH_FRACTION * 0.5 * width_from_variance(variance)
    in_x = np.abs(x - centre) < half
    if in_x.sum() < 10:
        return math.nan
    surface = float(np.quantile(z[in_x] + r[in_x], 0.9))
    z_low, z_high = CORE_FLOOR_GAP_DIAMETERS * d, surface - CORE_SURFACE_GAP_DIAMETERS * d
    if z_high - z_low < d:
        return math.nan
    x_low, x_high = centre - half, centre + half
    fz = fraction_below(z_high, z, r) - fraction_below(z_low, z, r)
    fx = fraction_below(x_high, x, r) - fraction_below(x_low, x, r)
    solid = float((grain_volumes_m3(r) * fz * fx).sum())
    return solid / ((x_high - x_low) * slice_width_m * (z_high - z_low))
