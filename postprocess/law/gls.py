"""Generalised least squares for local friction points of many runs, with a covariance that is honest.

The local ``mu`` of a run is measured in windows of its frames (:mod:`postprocess.law.height`). Their
errors are not independent: the width of a DEM layer wobbles slowly, so neighbouring windows are
correlated even when they share no frame (:mod:`postprocess.law.noise` gives each run's covariance
``C_r`` from its frames' noise), and two runs of one driving point differ by more than their windows'
scatter (the seed). The covariance of the points is modelled as

    V = sigma^2 [ C_r + lambda cbar 1 1^T ]    within each run r, 0 between runs

* ``C_r``: the run's window covariance from its frame noise (known once the noise is measured);
* ``lambda cbar``: a run-to-run offset, ``cbar`` the mean window variance (the scatter between
  replicates and sections beyond the law), estimated by restricted maximum likelihood (REML) where
  some driving condition has two runs or more (else 0, and the fit says so);
* ``sigma^2``: an overall scale (1 if the frame-noise model is right), in closed form.

The mean may hold one nonlinear parameter (``N`` of Eq. (9)), found by a bounded one-dimensional
search of the generalised residual sum; all others enter linearly and are solved in closed form.
The standard errors are ``sigma^2 (J^T V^-1 J)^-1`` with ``J`` the Jacobian of the mean in every
parameter, averaged over the uncertainty of lambda and widened when the runs' mean residuals scatter
more than the covariance allows (see :func:`fit`). Pure numpy and scipy.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Bounds of log(lambda).
LOG_LAMBDA_BOUNDS = (-9.0, 4.0)


@dataclass(frozen=True)
class Points:
    """Local friction points of several runs: windows of one run contiguous and in time order."""

    mu: FloatArray
    height_d: FloatArray
    condition: IntArray
    run: IntArray
    run_blocks: tuple[FloatArray, ...]  # C_r of each run, in run order (dimensionless^2)
    n_conditions: int

    @property
    def mean_variance(self) -> float:
        """``cbar``: the mean of every window's variance."""
        return float(np.mean(np.concatenate([np.diag(b) for b in self.run_blocks])))

    @property
    def n(self) -> int:
        return int(self.mu.size)

    @property
    def run_slices(self) -> list[slice]:
        edges = np.flatnonzero(np.diff(self.run)) + 1
        bounds = [0, *edges.tolist(), self.n]
        return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:])]

    @property
    def has_replicates(self) -> bool:
        """Some condition holds two runs or more, so a run-to-run offset can be told from the law."""
        runs_per_condition = {}
        for r, c in zip(self.run, self.condition):
            runs_per_condition.setdefault(int(c), set()).add(int(r))
        return any(len(v) > 1 for v in runs_per_condition.values())


#: A mean model: (points, nonlinear parameter or None) -> design matrix of its linear parameters.
Design = Callable[[Points, float | None], FloatArray]
#: Derivative of the mean in the nonlinear parameter, given the linear ones.
Derivative = Callable[[Points, float, FloatArray], FloatArray]


@dataclass(frozen=True)
class Model:
    """A mean model: linear parameters (names) through ``design``, optionally one nonlinear one."""

    linear: tuple[str, ...]
    design: Design
    nonlinear: str | None = None
    derivative: Derivative | None = None
    bounds: tuple[float, float] = (0.3, 1000.0)


@dataclass(frozen=True)
class GlsFit:
    """The estimate: parameter values and covariance (order: linear names, then the nonlinear one)."""

    names: tuple[str, ...]
    values: FloatArray
    covariance: FloatArray
    sigma2: float
    lam: float
    dof: int
    at_bound: bool
    residual: FloatArray
    point_variance: FloatArray  # the diagonal of V (mu^2)
    lambda_estimated: bool
    run_ratio: float
    mean_variance: float

    def value(self, name: str) -> float:
        return float(self.values[self.names.index(name)])

    def stderr(self, name: str) -> float:
        i = self.names.index(name)
        return float(math.sqrt(self.covariance[i, i])) if self.covariance[i, i] >= 0 else math.nan

    @property
    def run_scatter(self) -> float:
        """The run-to-run offset's standard deviation (same unit as mu)."""
        return math.sqrt(self.sigma2 * self.lam * self.mean_variance) if self.lam > 0 else 0.0


class _Metric:
    """``V^-1`` (up to sigma^2) of the module docstring, by blocks: runs with as many windows share one
    batched inverse, so a campaign of thousands of runs costs a few numpy calls."""

    def __init__(self, points: Points, lam: float) -> None:
        cbar = points.mean_variance
        by_size: dict[int, list[int]] = {}
        slices = points.run_slices
        for r, sl in enumerate(slices):
            by_size.setdefault(sl.stop - sl.start, []).append(r)
        self.groups: list[tuple[IntArray, FloatArray]] = []
        self.logdet = 0.0
        for runs in by_size.values():
            blocks = np.array([points.run_blocks[r] for r in runs]) + lam * cbar
            sign, logdet = np.linalg.slogdet(blocks)
            if np.any(sign <= 0):
                raise np.linalg.LinAlgError("the covariance is not positive definite")
            self.logdet += float(logdet.sum())
            index = np.array([np.arange(slices[r].start, slices[r].stop) for r in runs])
            self.groups.append((index, np.linalg.inv(blocks)))

    def run_level(self, residual: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Per run: the GLS mean of its residuals and that mean's information ``1^T M^-1 1``."""
        means, infos = [], []
        for index, inverse in self.groups:
            info = inverse.sum(axis=(1, 2))
            means.append((inverse @ residual[index][:, :, None]).sum(axis=(1, 2)) / info)
            infos.append(info)
        return np.concatenate(means), np.concatenate(infos)

    def inner(self, left: FloatArray, right: FloatArray) -> FloatArray:
        """``left^T V^-1 right`` for column blocks (n x p) and (n x q), or vectors."""
        a = left.reshape(left.shape[0], -1)
        b = right.reshape(right.shape[0], -1)
        out = np.zeros((a.shape[1], b.shape[1]))
        for index, inverse in self.groups:
            out += np.einsum("gmi,gmn,gnj->ij", a[index], inverse, b[index])
        return out


def _solve(metric: _Metric, design: FloatArray, target: FloatArray) -> tuple[FloatArray, float, FloatArray]:
    """GLS: the linear parameters, the generalised residual sum, and ``X^T V^-1 X``."""
    xtx = metric.inner(design, design)
    xty = metric.inner(design, target)[:, 0]
    beta = np.linalg.lstsq(xtx, xty, rcond=None)[0]
    rss = float(metric.inner(target, target)[0, 0] - beta @ xty)
    return beta, max(rss, 0.0), xtx


def _mean_fit(points: Points, model: Model, metric: _Metric, around: float | None = None
              ) -> tuple[FloatArray, float | None, float, bool]:
    """Linear parameters, the nonlinear one (or None), the generalised RSS and whether it sits at a bound.

    The nonlinear parameter is searched over its whole range (on a grid in its logarithm, then refined),
    or within a factor e^1.5 of ``around`` when given.
    """
    y = points.mu
    if model.nonlinear is None:
        beta, rss, _ = _solve(metric, model.design(points, None), y)
        return beta, None, rss, False
    low, high = np.log(model.bounds[0]), np.log(model.bounds[1])

    def rss_at(log_value: float) -> float:
        return _solve(metric, model.design(points, float(np.exp(log_value))), y)[1]

    if around is None:
        grid = np.linspace(low, high, 48)
    else:
        grid = np.linspace(max(low, math.log(around) - 1.5), min(high, math.log(around) + 1.5), 13)
    values = np.array([rss_at(g) for g in grid])
    best = int(np.argmin(values))
    lo, hi = grid[max(best - 1, 0)], grid[min(best + 1, grid.size - 1)]
    found = minimize_scalar(rss_at, bounds=(lo, hi), method="bounded", options={"xatol": 1e-6})
    log_value = float(found.x) if found.fun <= values[best] else float(grid[best])
    at_bound = log_value - low < 0.02 * (high - low) or high - log_value < 0.02 * (high - low)
    nonlinear = float(np.exp(log_value))
    beta, rss, _ = _solve(metric, model.design(points, nonlinear), y)
    return beta, nonlinear, rss, at_bound


def _jacobian(points: Points, model: Model, beta: FloatArray, nonlinear: float | None) -> FloatArray:
    design = model.design(points, nonlinear)
    if model.nonlinear is None or model.derivative is None or nonlinear is None:
        return design
    return np.column_stack([design, model.derivative(points, nonlinear, beta)])


def _reml(points: Points, model: Model, lam: float, nonlinear: float | None) -> float:
    """-2 x the restricted log-likelihood (up to a constant) at lambda, the nonlinear parameter held."""
    try:
        metric = _Metric(points, lam)
    except np.linalg.LinAlgError:
        return math.inf
    beta, rss, _ = _solve(metric, model.design(points, nonlinear), points.mu)
    jac = _jacobian(points, model, beta, nonlinear)
    dof = points.n - jac.shape[1]
    if dof < 1 or rss <= 0:
        return math.inf
    sign, logdet_info = np.linalg.slogdet(metric.inner(jac, jac))
    if sign <= 0:
        return math.inf
    return dof * math.log(rss / dof) + metric.logdet + logdet_info


#: Grid of log(lambda): searched first, and the covariance is averaged over it (see :func:`fit`).
LOG_LAMBDA_GRID = np.linspace(LOG_LAMBDA_BOUNDS[0], LOG_LAMBDA_BOUNDS[1], 14)


def _lambda_search(points: Points, model: Model, nonlinear: float | None) -> float:
    """lambda minimising the REML criterion (0 when it falls to the lower end of its range)."""
    scores = [_reml(points, model, math.exp(g), nonlinear) for g in LOG_LAMBDA_GRID]
    best = int(np.argmin(scores))
    lo = LOG_LAMBDA_GRID[max(best - 1, 0)]
    hi = LOG_LAMBDA_GRID[min(best + 1, LOG_LAMBDA_GRID.size - 1)]
    found = minimize_scalar(lambda g: _reml(points, model, math.exp(g), nonlinear), bounds=(lo, hi),
                            method="bounded", options={"xatol": 1e-3})
    log_lam = float(found.x) if found.fun <= scores[best] else float(LOG_LAMBDA_GRID[best])
    return 0.0 if log_lam < LOG_LAMBDA_BOUNDS[0] + 0.05 else math.exp(log_lam)


def _estimate(points: Points, model: Model, lam: float, around: float | None = None
              ) -> tuple[FloatArray, FloatArray, float, float | None, bool]:
    """Values, covariance, sigma^2, the nonlinear parameter and whether it is at a bound, at lambda."""
    metric = _Metric(points, lam)
    beta, nonlinear, rss, at_bound = _mean_fit(points, model, metric, around)
    jac = _jacobian(points, model, beta, nonlinear)
    dof = points.n - jac.shape[1]
    sigma2 = rss / dof if dof > 0 else math.nan
    try:
        covariance = sigma2 * np.linalg.inv(metric.inner(jac, jac))
    except np.linalg.LinAlgError:
        covariance = np.full((jac.shape[1],) * 2, math.nan)
    values = np.concatenate([beta, [nonlinear]]) if nonlinear is not None else beta
    return values, covariance, sigma2, nonlinear, at_bound


def _averaged_over_lambda(points: Points, model: Model, values: FloatArray, covariance: FloatArray,
                          nonlinear: float | None) -> FloatArray:
    """The covariance with the uncertainty of the run-to-run offset in it.

    REML estimates of a variance from a dozen runs often fall to 0, and errors computed at such a
    value are too small whenever the runs really scatter. So the covariance is averaged over lambda
    with the restricted likelihood as weight (and a prior flat in the offset's standard deviation):
    ``sum_j w_j [C_j + (theta_j - theta)(theta_j - theta)^T]``, the law of total variance.
    """
    scores, covs, thetas = [], [], []
    for log_lam in LOG_LAMBDA_GRID:
        lam = math.exp(log_lam)
        try:
            theta, cov, _, nl, _ = _estimate(points, model, lam, nonlinear)
        except np.linalg.LinAlgError:
            continue
        score = _reml(points, model, lam, nl)
        if math.isfinite(score) and np.all(np.isfinite(cov)):
            scores.append(-0.5 * score + 0.5 * log_lam)  # prior flat in the offset's sd: p(log lam) ~ lam^1/2
            covs.append(cov)
            thetas.append(theta)
    if not scores:
        return covariance
    weights = np.exp(np.array(scores) - max(scores))
    weights /= weights.sum()
    total = np.zeros_like(covariance)
    for w, cov, theta in zip(weights, covs, thetas):
        shift = theta - values
        total += w * (cov + np.outer(shift, shift))
    return total


#: Fewest degrees of freedom at the run level (runs minus parameters) for the run-level ratio.
MIN_RUN_DOF = 3


def _run_level_ratio(points: Points, metric: _Metric, residual: FloatArray, sigma2: float, n_params: int) -> float:
    """How much more the runs' mean residuals scatter than the covariance says (1 if they do not, or too few runs).

    ``q = sum_r m_r^2 I_r / sigma^2 / (R - p)``, ``m_r`` the GLS mean of run r's residuals and ``I_r``
    its information. The covariance is multiplied by ``q`` when ``q > 1`` (as the Hartung-Knapp
    correction of meta-analysis does): an estimate of the run-to-run offset that came out too small
    then still gives honest errors.
    """
    dof = len(points.run_slices) - n_params
    if dof < MIN_RUN_DOF or not sigma2 > 0:
        return 1.0
    means, infos = metric.run_level(residual)
    return float(np.sum(means**2 * infos) / sigma2 / dof)


def fit(points: Points, model: Model) -> GlsFit:
    """Fit ``model`` to ``points`` with the covariance of the module docstring (see there).

    The nonlinear parameter and lambda are found in turn (twice): the nonlinear one by generalised
    least squares at the current lambda, then lambda by REML with it held. The values are those at the
    REML lambda; where lambda is estimated, the covariance is averaged over it
    (:func:`_averaged_over_lambda`); it is then multiplied by the run-level ratio when the runs scatter
    more than it allows (:func:`_run_level_ratio`).
    """
    estimate_lambda = points.has_replicates
    lam = 0.0
    nonlinear: float | None = None
    if estimate_lambda:
        for _ in range(2):
            _, nonlinear, _, _ = _mean_fit(points, model, _Metric(points, lam), nonlinear)
            lam = _lambda_search(points, model, nonlinear)
    values, covariance, sigma2, nonlinear, at_bound = _estimate(points, model, lam)
    if estimate_lambda:
        covariance = _averaged_over_lambda(points, model, values, covariance, nonlinear)
    names = model.linear + ((model.nonlinear,) if model.nonlinear else ())
    beta = values[:len(model.linear)]
    residual = points.mu - model.design(points, nonlinear) @ beta
    metric = _Metric(points, lam)
    run_ratio = _run_level_ratio(points, metric, residual, sigma2, values.size)
    if run_ratio > 1.0:
        covariance = covariance * run_ratio
    cbar = points.mean_variance
    diagonal = np.concatenate([np.diag(b) for b in points.run_blocks])
    return GlsFit(names=names, values=values, covariance=covariance, sigma2=float(sigma2), lam=float(lam),
                  dof=int(points.n - values.size), at_bound=bool(at_bound), residual=residual,
                  point_variance=sigma2 * (diagonal + lam * cbar), lambda_estimated=estimate_lambda,
                  run_ratio=run_ratio, mean_variance=cbar)
