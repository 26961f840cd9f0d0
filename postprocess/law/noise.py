"""The noise of a run's widths, frame by frame, and the covariance it gives the windows' local mu.

A DEM layer's width wobbles slowly about its spreading law: in the demo runs, the residuals of ``W(t)``
about a smooth curve have a lag-1 autocorrelation of 0.86-0.92 (4 frames per period). The model here
is the simplest that has this: the measured width is ``W_j (1 + sigma eps_j)`` with ``eps`` a
stationary AR(1) series of unit variance and lag-1 correlation ``rho`` between frames. Then, exactly
at first order in ``sigma``:

* the least-squares slope of ``W^3`` over window ``k`` errs by ``e_k = sum_j c_kj 3 W_j^3 sigma eps_j``
  (``c_kj`` the slope's weights on the window's frames), so the windows' ``mu`` have the covariance
  ``g_k g_l sigma^2 sum_{j, j'} c_kj c_lj' 9 W_j^3 W_j'^3 rho^|j - j'|`` (``g = d mu / d slope``):
  neighbouring windows are correlated although they share no frame (:func:`window_covariance`);
* the residuals of ``W^3`` about a cubic in ``t`` through all the run's fitted frames (the law
  itself is smooth: ``mu`` drifts slowly with ``H``) have an expected sum of squares and of lag-1
  products fixed by ``rho`` and ``sigma`` (:func:`residual_moments`), which gives both from the data
  (:func:`estimate_frame_noise`): ``rho`` from the lag-1 ratio pooled over every run, ``sigma`` per
  run.

Pure numpy and scipy; the windows come from :mod:`postprocess.law.height`.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

FloatArray = NDArray[np.float64]

#: The range searched for the frames' lag-1 correlation.
RHO_RANGE = (-0.9, 0.995)


@dataclass(frozen=True)
class FrameWindows:
    """One run's frames and how they are cut into windows (what the noise model needs)."""

    t_s: FloatArray
    w3_m3: FloatArray
    groups: tuple[NDArray[np.int64], ...]
    dmu_dslope: FloatArray  # per window (s/m^3)


def _ar1(index: NDArray[np.int64], rho: float) -> FloatArray:
    return rho ** np.abs(index[:, None] - index[None, :]).astype(float)


def _slope_weights(t: FloatArray) -> FloatArray:
    centred = t - t.mean()
    return centred / float(centred @ centred)


def window_covariance(frames: FrameWindows, rho: float, sigma: float = 1.0) -> FloatArray:
    """Covariance of the windows' ``mu`` (dimensionless^2) for frame noise (``rho``, ``sigma``)."""
    n_frames = frames.t_s.size
    weights = np.zeros((len(frames.groups), n_frames))
    for k, group in enumerate(frames.groups):
        weights[k, group] = _slope_weights(frames.t_s[group]) * 3.0 * frames.w3_m3[group]
    frame_cov = _ar1(np.arange(n_frames), rho)
    slope_cov = weights @ frame_cov @ weights.T
    g = frames.dmu_dslope
    return sigma**2 * slope_cov * np.outer(g, g)


#: Degree of the smooth curve through W^3(t) whose residuals measure the frame noise.
SMOOTH_DEGREE = 3


def _design(t: FloatArray) -> FloatArray:
    scaled = (t - t.mean()) / (np.ptp(t) or 1.0)
    return np.vander(scaled, SMOOTH_DEGREE + 1)


def _residuals(frames: FrameWindows) -> FloatArray:
    """The run's W^3 about a cubic in t, divided by 3 W^3 (so they are relative width noise)."""
    design = _design(frames.t_s)
    coefficients, *_ = np.linalg.lstsq(design, frames.w3_m3, rcond=None)
    smooth = design @ coefficients
    return (frames.w3_m3 - smooth) / (3.0 * smooth)


def residual_moments(frames: FrameWindows, rho: float) -> tuple[float, float]:
    """Expected sum of squared and of lag-1 products of :func:`_residuals`, per unit ``sigma^2``."""
    design = _design(frames.t_s)
    residual_maker = np.eye(frames.t_s.size) - design @ np.linalg.pinv(design)
    cov = residual_maker @ _ar1(np.arange(frames.t_s.size), rho) @ residual_maker
    return float(np.trace(cov)), float(np.trace(cov, offset=1))


@dataclass(frozen=True)
class FrameNoise:
    """The frames' lag-1 correlation (shared by every run) and each run's relative width noise."""

    rho: float
    sigma: tuple[float, ...]
    rho_at_bound: bool


def estimate_frame_noise(runs: Sequence[FrameWindows]) -> FrameNoise:
    """``rho`` and each run's ``sigma`` from the residuals about a cubic (see the module docstring).

    ``rho`` solves ``sum_r b_r / a_r = sum_r B_r(rho) / A_r(rho)`` with ``a, b`` the observed sums of
    squared and lag-1 products of run r's residuals and ``A, B`` their expectations
    (:func:`residual_moments`); then ``sigma_r^2 = a_r / A_r(rho)``.
    """
    observed = []
    for frames in runs:
        if frames.t_s.size < SMOOTH_DEGREE + 3:
            observed.append((0.0, 0.0))
            continue
        residual = _residuals(frames)
        observed.append((float(residual @ residual), float(residual[:-1] @ residual[1:])))
    usable = [k for k, (a, _) in enumerate(observed) if a > 0]
    if not usable:
        return FrameNoise(0.0, tuple(0.0 for _ in runs), False)
    target = sum(observed[k][1] / observed[k][0] for k in usable)

    def mismatch(rho: float) -> float:
        total = 0.0
        for k in usable:
            squares, products = residual_moments(runs[k], rho)
            total += products / squares
        return total - target

    low, high = mismatch(RHO_RANGE[0]), mismatch(RHO_RANGE[1])
    if low >= 0 or high <= 0:
        rho, at_bound = (RHO_RANGE[0] if low >= 0 else RHO_RANGE[1]), True
    else:
        rho, at_bound = float(brentq(mismatch, *RHO_RANGE, xtol=1e-4)), False
    sigma = []
    for frames, (squares, _) in zip(runs, observed):
        expected = residual_moments(frames, rho)[0] if squares > 0 else 0.0
        sigma.append(math.sqrt(squares / expected) if expected > 0 else math.nan)
    known = [s for s in sigma if math.isfinite(s)]
    typical = float(np.median(known)) if known else 0.0  # a run too short for the cubic gets the typical noise
    return FrameNoise(rho, tuple(s if math.isfinite(s) else typical for s in sigma), at_bound)
