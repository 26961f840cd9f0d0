"""Uniform cell-centred grids on x, and exact cell averages of piecewise-linear profiles. Pure functions.

The continuum model (:mod:`physics.continuum`) works on cell averages ``h_i`` over cells of width
``dx`` centred on ``x_i``; its initial profiles and the parabola of :mod:`physics.measures` are
given as exact cell averages on such a grid.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from physics.errors import DomainError

__all__ = ["cell_centres", "cell_edges", "piecewise_linear_cell_averages", "uniform_spacing"]

FloatArray = NDArray[np.float64]


def cell_centres(half_length_m: float, cells: int) -> FloatArray:
    """Centres of ``cells`` equal cells covering ``[-half_length_m, half_length_m]`` (m)."""
    dx = 2.0 * half_length_m / cells
    return np.asarray(-half_length_m + dx * (np.arange(cells) + 0.5), dtype=np.float64)


def uniform_spacing(x_m: ArrayLike) -> float:
    """The cell width ``dx`` (m) of uniform cell centres ``x_m`` (m).

    Raises :class:`~physics.errors.DomainError` unless ``x_m`` is 1-D, holds at least 3 centres and is
    uniformly spaced (to 1e-9 relative).
    """
    x = np.asarray(x_m, dtype=float)
    if x.ndim != 1 or x.size < 3:
        raise DomainError("x_m must be a 1-D array of at least 3 cell centres")
    steps = np.diff(x)
    dx = float(steps.mean())
    if not np.allclose(steps, dx, rtol=1e-9, atol=0):
        raise DomainError("x_m must be uniformly spaced (use cell_centres)")
    return dx


def cell_edges(x_m: ArrayLike) -> FloatArray:
    """The ``len(x_m) + 1`` edges (m) of the uniform cells centred on ``x_m`` (m)."""
    x = np.asarray(x_m, dtype=float)
    dx = uniform_spacing(x)
    return np.concatenate([x - 0.5 * dx, [x[-1] + 0.5 * dx]])


def piecewise_linear_cell_averages(x_m: ArrayLike, knots_x: ArrayLike, knots_h: ArrayLike) -> FloatArray:
    """Exact cell averages (m) of the piecewise-linear profile through the knots (zero outside them).

    Parameters
    ----------
    x_m : array_like
        Uniform cell centres (m).
    knots_x, knots_h : array_like
        Knot positions (m, non-decreasing) and heights (m); a repeated position makes a jump (the
        walls of a rectangle).
    """
    kx = np.asarray(knots_x, dtype=float)
    kh = np.asarray(knots_h, dtype=float)
    area = np.concatenate([[0.0], np.cumsum(0.5 * (kh[1:] + kh[:-1]) * np.diff(kx))])
    edges = cell_edges(x_m)
    inside = np.clip(edges, kx[0], kx[-1])
    k = np.clip(np.searchsorted(kx, inside, side="right") - 1, 0, kx.size - 2)
    span = kx[k + 1] - kx[k]
    frac = np.divide(inside - kx[k], span, out=np.zeros_like(inside), where=span > 0)
    h_at = kh[k] + frac * (kh[k + 1] - kh[k])
    cumulative = area[k] + 0.5 * (kh[k] + h_at) * (inside - kx[k])
    return np.maximum(np.diff(cumulative) / np.diff(edges), 0.0)  # no -1e-20 from rounding
