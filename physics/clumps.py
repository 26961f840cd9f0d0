"""Clumps of overlapping spheres that stand in for an angular grain: their geometry and volume. Pure functions.

A clump of ``n`` equal spheres of radius ``r`` (``n`` = 2, 3, 4) has its sphere centres a distance ``r`` apart
(a centre distance of one radius: each sphere reaches the other's centre), centred on their centroid:

* 2 spheres: a dumbbell along x, aspect ratio (length over width) 3r / 2r = 1.5;
* 3 spheres: an equilateral triangle in the x-y plane;
* 4 spheres: a regular tetrahedron.

A clump stands in for a grain of volume-equivalent diameter ``D`` when its volume, the volume of the union of its
spheres (not their sum: they overlap), is ``pi D^3 / 6``. :func:`sphere_radius_over_diameter` gives ``r / D`` for
that. The union's volume is exact for 2 spheres (two balls less their lens) and, for 3 and 4, integrated along z
over the exact union of intervals above each point of a fine grid in x-y (:func:`union_volume`: relative error
below 1e-4, checked against the exact 2-sphere value and the inclusion-exclusion bound).
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from physics.errors import DomainError

FloatArray = NDArray[np.float64]

__all__ = ["CLUMP_SPHERES", "clump_centres", "sphere_radius_over_diameter", "union_volume", "volume_equivalent_radius"]

#: The clump sizes this module knows: spheres per clump.
CLUMP_SPHERES = (1, 2, 3, 4)
#: Centre distance between neighbouring spheres of a clump, in sphere radii.
CENTRE_DISTANCE_RADII = 1.0
#: Grid points per radius of the x-y grid :func:`union_volume` integrates on.
_GRID_PER_RADIUS = 400


def _check(n_spheres: int) -> None:
    if n_spheres not in CLUMP_SPHERES:
        raise DomainError(f"n_spheres = {n_spheres!r} is not a clump this model knows; allowed: "
                          f"{', '.join(map(str, CLUMP_SPHERES))}")


def clump_centres(n_spheres: int) -> FloatArray:
    """The sphere centres of an ``n_spheres`` clump of unit-radius spheres, centroid at the origin.

    Returns
    -------
    ndarray, shape (n_spheres, 3)
        Centres in units of the sphere radius; neighbouring centres are :data:`CENTRE_DISTANCE_RADII` apart.
    """
    _check(n_spheres)
    s = CENTRE_DISTANCE_RADII
    if n_spheres == 1:
        centres = np.zeros((1, 3))
    elif n_spheres == 2:
        centres = np.array([[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0]]) * s
    elif n_spheres == 3:
        radius = s / math.sqrt(3.0)
        centres = np.array([[radius * math.cos(a), radius * math.sin(a), 0.0]
                            for a in (0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0)])
    else:
        centres = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=float) * s / (2.0 * math.sqrt(2.0))
    return centres - centres.mean(axis=0)


def _lens_volume(distance: float) -> float:
    """Volume of the lens two unit balls a ``distance`` apart share."""
    if distance >= 2.0:
        return 0.0
    return math.pi * (4.0 + distance) * (2.0 - distance) ** 2 / 12.0


@lru_cache(maxsize=8)
def union_volume(n_spheres: int) -> float:
    """Volume of the union of the unit spheres of :func:`clump_centres` (in units of the radius cubed).

    Exact for 1 and 2 spheres; for 3 and 4, the length of the union of the spheres' chords along z is summed over a
    midpoint grid in x-y of :data:`_GRID_PER_RADIUS` points per radius (the chords are exact, only the sum over x-y
    is numerical).
    """
    _check(n_spheres)
    centres = clump_centres(n_spheres)
    if n_spheres == 1:
        return 4.0 * math.pi / 3.0
    if n_spheres == 2:
        return 8.0 * math.pi / 3.0 - _lens_volume(float(np.linalg.norm(centres[0] - centres[1])))
    return _grid_union_volume(centres)


def _grid_union_volume(centres: FloatArray) -> float:
    """The union's volume of unit spheres at ``centres`` by chords along z over a midpoint grid in x-y."""
    n_spheres = len(centres)
    low, high = centres[:, :2].min(axis=0) - 1.0, centres[:, :2].max(axis=0) + 1.0
    nx, ny = (int(math.ceil((h - lo) * _GRID_PER_RADIUS)) for lo, h in zip(low, high))
    hx, hy = (high[0] - low[0]) / nx, (high[1] - low[1]) / ny
    x = low[0] + (np.arange(nx) + 0.5) * hx
    total = 0.0
    for row in range(ny):  # row by row: a few MB at a time
        y = low[1] + (row + 0.5) * hy
        reach2 = 1.0 - (x[:, None] - centres[None, :, 0]) ** 2 - (y - centres[None, :, 1]) ** 2
        half = np.sqrt(np.clip(reach2, 0.0, None))
        bottom = np.where(reach2 > 0, centres[None, :, 2] - half, np.inf)
        top = np.where(reach2 > 0, centres[None, :, 2] + half, -np.inf)
        order = np.argsort(bottom, axis=1)
        bottom, top = np.take_along_axis(bottom, order, 1), np.take_along_axis(top, order, 1)
        length = np.zeros(nx)
        reached = np.full(nx, -np.inf)
        for k in range(n_spheres):  # merge the sorted intervals: add what each reaches beyond the last top
            start = np.maximum(bottom[:, k], reached)
            length += np.where(np.isfinite(bottom[:, k]), np.clip(top[:, k] - start, 0.0, None), 0.0)
            reached = np.maximum(reached, top[:, k])
        total += float(length.sum())
    return total * hx * hy


def sphere_radius_over_diameter(n_spheres: int) -> float:
    """The sphere radius ``r`` of a clump over the volume-equivalent diameter ``D`` it stands for:
    ``union_volume(n) r^3 = pi D^3 / 6``."""
    return (math.pi / 6.0 / union_volume(n_spheres)) ** (1.0 / 3.0)


def volume_equivalent_radius(volume_m3: FloatArray | float) -> FloatArray | float:
    """The radius (m) of the sphere of volume ``volume_m3`` (m^3): how a clump's atom, counted with its share of the
    clump's volume, enters the measures of spheres (:mod:`physics.grains`)."""
    return np.cbrt(3.0 * np.asarray(volume_m3, dtype=float) / (4.0 * math.pi))
