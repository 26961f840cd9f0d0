"""How far the soft grains of a DEM frame overlap: the test of a soft Young's modulus. Pure functions.

A Hertz contact between spheres of radii ``r_i`` and ``r_j`` at centre distance ``D`` carries a force
only while they overlap, ``delta = r_i + r_j - D > 0``; a grain on the floor overlaps it by
``r - z``. A soft modulus (cheap: the Rayleigh time, and so the timestep, grows as ``E^-1/2``) is
acceptable only while these overlaps stay a small fraction of the grain diameter ``d``; beyond a few
percent the packing, the layer's height and its friction are those of squashed grains.

The slice is periodic along y (width ``L_y``): contacts across that boundary count. Neighbours are
found with :class:`scipy.spatial.cKDTree` (a torus in all three axes, made aperiodic in x and z by
periods far longer than the layer).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from physics.errors import DomainError

FloatArray = NDArray[np.float64]

__all__ = ["OverlapStatistics", "contact_overlaps", "overlap_statistics"]


def contact_overlaps(x_m: ArrayLike, y_m: ArrayLike, z_m: ArrayLike, radius_m: ArrayLike,
                     slice_width_m: float, floor_z_m: float = 0.0,
                     body_id: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
    """The overlap of every grain-grain contact and of every grain on the floor (m).

    Parameters
    ----------
    x_m, y_m, z_m : array_like
        Grain centres (m); y is periodic over ``[0, slice_width_m)``.
    radius_m : array_like
        Grain radii (m).
    slice_width_m : float
        Period ``L_y`` of the slice along y (m).
    floor_z_m : float
        Height of the floor (m).
    body_id : array_like, optional
        The rigid body (clump) each sphere belongs to: spheres of one body overlap by construction, not by contact,
        and their pairs are left out.

    Returns
    -------
    (ndarray, ndarray)
        Overlaps ``r_i + r_j - D > 0`` of the grain pairs in contact, and ``r - (z - floor) > 0`` of the
        grains touching the floor (m).
    """
    x, y, z, r = (np.asarray(v, dtype=float) for v in (x_m, y_m, z_m, radius_m))
    if not (x.shape == y.shape == z.shape == r.shape and x.ndim == 1):
        raise DomainError("x_m, y_m, z_m and radius_m must be 1-d arrays of one length (one value per grain)")
    if not slice_width_m > 0:
        raise DomainError(f"slice_width_m = {slice_width_m!r} must be positive (m)")
    floor = r - (z - floor_z_m)
    floor_overlaps = floor[floor > 0]
    if x.size < 2:
        return np.empty(0), floor_overlaps
    r_max = float(r.max())
    span = float(max(np.ptp(x), np.ptp(z))) + 4 * r_max
    # periods far longer than the layer in x and z: only y wraps
    wrapped = np.mod(y, slice_width_m)
    wrapped[wrapped >= slice_width_m] = 0.0  # np.mod(-1e-20, L) is L itself, which cKDTree's box refuses
    points = np.column_stack([x - x.min() + r_max, wrapped, z - z.min() + r_max])
    tree = cKDTree(points, boxsize=[4 * span, slice_width_m, 4 * span])
    pairs = tree.query_pairs(2 * r_max, output_type="ndarray")
    if pairs.size == 0:
        return np.empty(0), floor_overlaps
    i, j = pairs[:, 0], pairs[:, 1]
    if body_id is not None:
        body = np.asarray(body_id)
        other = body[i] != body[j]
        i, j = i[other], j[other]
    gap = points[i] - points[j]
    gap[:, 1] -= slice_width_m * np.round(gap[:, 1] / slice_width_m)
    overlap = r[i] + r[j] - np.sqrt(np.einsum("ij,ij->i", gap, gap))
    return overlap[overlap > 0], floor_overlaps


@dataclass(frozen=True)
class OverlapStatistics:
    """Overlaps of one frame in grain diameters: the mean and the 99th percentile over contacts, the largest,
    and how many contacts (grain pairs and floor) were counted."""

    mean_d: float
    p99_d: float
    max_d: float
    contacts: int


def overlap_statistics(x_m: ArrayLike, y_m: ArrayLike, z_m: ArrayLike, radius_m: ArrayLike,
                       slice_width_m: float, diameter_m: float, body_id: ArrayLike | None = None) -> OverlapStatistics:
    """:func:`contact_overlaps` of a frame, grain pairs and floor together, in units of ``diameter_m``.

    Parameters
    ----------
    x_m, y_m, z_m, radius_m, slice_width_m :
        As in :func:`contact_overlaps` (m).
    diameter_m : float
        The grain diameter the overlaps are measured in (m), e.g. the mean ``d``.
    body_id : array_like, optional
        As in :func:`contact_overlaps`: the clump of each sphere.
    """
    pairs, floor = contact_overlaps(x_m, y_m, z_m, radius_m, slice_width_m, body_id=body_id)
    every = np.concatenate([pairs, floor]) / diameter_m
    if every.size == 0:
        return OverlapStatistics(0.0, 0.0, 0.0, 0)
    return OverlapStatistics(float(every.mean()), float(np.percentile(every, 99)), float(every.max()),
                             int(every.size))
