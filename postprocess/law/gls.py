"""Generalised least squares for local friction points of many runs, with a covariance that is honest.

The local ``mu`` of a run is measured in windows of its frames (:mod:`postprocess.law.height`). Their
errors are not independent: the width of a DEM layer wobbles slowly, so neighbouring windows are
correlated even when they share no frame (:mod:`postprocess.law.noise` gives each run's covariance
``C_r`` from its frames' noise), and two runs of one driving point differ by more than their windows'
scatter (the seed). The covariance of the points is modelled as

    V = sigma^2 [ C_r + lambda cbar 1 1^T ]    within each run r, 0 between runs

* ``C_r``: the run's window covariance from its frame noise (known once the noise is measured);
* ``lambda cbar``: a run-to-run offset, ``cbar`` the mean window variance: the scatter between seed
  replicates beyond each run's own window noise. It is set once for the campaign by :func:`run_offset`,
  never by the law being fitted: by restricted maximum likelihood (REML) on the seed replicates alone
  (runs of one point, differing only by their seed, each point with its own smooth mean in H), so that the
  difference between sections or amplitudes, which is the signal the laws measure, cannot be taken for
  an offset; without replicates, from the seeds' scatter measured elsewhere (a documented default);
* ``sigma^2``: an overall scale (1 if the frame-noise model is right), in closed form.

The mean may hold one nonlinear parameter (``N`` of Eq. (9)), found by a bounded one-dimensional
search of the generalised residual sum; all others enter linearly and are solved in closed form.
The standard errors are ``sigma^2 (J^T V^-1 J)^-1`` with ``J`` the Jacobian of the mean in every
parameter, averaged over the uncertainty of lambda (when the replicates measured it) and widened when the
runs' mean residuals scatter more than the covariance allows (see :func:`fit`). Pure numpy and scipy.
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
    """Local friction points of several runs: windows of one run contiguous and in time order.

    ``group`` is each window's replicate group: runs of one group differ only by their seed (one driving point,
    one section). ``None`` puts every run in a group of its own (no replicates).
    """

    mu: FloatArray
    height_d: FloatArray
    condition: IntArray
    run: IntArray
    run_blocks: tuple[FloatArray, ...]  # C_r of each run, in run order (dimensionless^2)
    n_conditions: int
    group: IntArray | None = None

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
    def groups(self) -> IntArray:
        """The replicate group of every window (each run its own when ``group`` is None)."""
        return self.run if self.group is None else self.group

    def replicate_counts(self) -> dict[int, int]:
        """Runs per replicate group."""
        runs_per_group: dict[int, set[int]] = {}
        for r, g in zip(self.run, self.groups):
            runs_per_group.setdefault(int(g), set()).add(int(r))
        return {g: len(runs) for g, runs in runs_per_group.items()}

    @property
    def has_replicates(self) -> bool:
        """Some point holds two runs or more that differ only by their seed, so a run-to-run offset can be
        measured without any law."""
        return any(n > 1 for n in self.replicate_counts().values())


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


def _lambda_search(points: Points, model: Model, nonlinear: float | None) -> tuple[float, FloatArray]:
    """lambda minimising the REML criterion (0 when it falls to the lower end of its range), and the weights of
    :data:`LOG_LAMBDA_GRID` for averaging over it (the restricted likelihood, with a prior flat in the offset's
    standard deviation: ``p(log lambda) ~ lambda^1/2``)."""
    scores = np.array([_reml(points, model, math.exp(g), nonlinear) for g in LOG_LAMBDA_GRID])
    best = int(np.argmin(scores))
    lo = LOG_LAMBDA_GRID[max(best - 1, 0)]
    hi = LOG_LAMBDA_GRID[min(best + 1, LOG_LAMBDA_GRID.size - 1)]
    found = minimize_scalar(lambda g: _reml(points, model, math.exp(g), nonlinear), bounds=(lo, hi),
                            method="bounded", options={"xatol": 1e-3})
    log_lam = float(found.x) if found.fun <= scores[best] else float(LOG_LAMBDA_GRID[best])
    log_weights = np.where(np.isfinite(scores), -0.5 * scores + 0.5 * LOG_LAMBDA_GRID, -np.inf)
    weights = np.exp(log_weights - np.max(log_weights)) if np.isfinite(log_weights).any() else np.zeros_like(scores)
    weights = weights / weights.sum() if weights.sum() > 0 else weights
    return (0.0 if log_lam < LOG_LAMBDA_BOUNDS[0] + 0.05 else math.exp(log_lam)), weights


#: Degree of the smooth mean in H that each replicate group gets while the run-to-run offset is measured.
GROUP_MEAN_DEGREE = 2
#: Where the run-to-run offset came from (:class:`RunOffset`).
SEED_REPLICATES, SEED_SCATTER_GIVEN = "seed_replicates", "seed_scatter_given"


def _group_design(points: Points, groups: IntArray) -> FloatArray:
    """Per group, a polynomial in H of degree :data:`GROUP_MEAN_DEGREE` (fewer terms where its windows have
    fewer distinct heights): a mean that holds whatever a height law and the sections or amplitudes do."""
    columns = []
    for g in np.unique(groups):
        inside = groups == g
        h = points.height_d[inside]
        spread = float(np.ptp(h))
        scaled = (h - h.mean()) / spread if spread > 0 else np.zeros_like(h)
        terms = min(GROUP_MEAN_DEGREE + 1, np.unique(np.round(scaled, 9)).size)
        for power in range(terms):
            column = np.zeros(points.n)
            column[inside] = scaled**power
            columns.append(column)
    return np.column_stack(columns)


@dataclass(frozen=True)
class RunOffset:
    """The run-to-run offset every fit of a campaign holds (never a parameter of the law being fitted).

    ``lam`` is lambda of the module docstring; ``weights`` its REML weights over :data:`LOG_LAMBDA_GRID` when
    the seed replicates measured it (the fits average their covariance over it), else None (held).
    ``seed_scatter`` is the standard deviation of a run's mean mu between seeds that it stands for: measured
    (from the replicates: the offset and the window noise of a run together) or given; ``offset_sd`` the part
    beyond a run's own window noise (at the REML lambda), ``offset_variance`` its square averaged over lambda's
    uncertainty (for errors); ``within_scale`` sigma^2 measured within the runs.
    """

    lam: float
    source: str  # SEED_REPLICATES or SEED_SCATTER_GIVEN
    seed_scatter: float
    offset_sd: float
    within_scale: float
    replicate_points: int
    replicate_runs: int
    basis: str
    weights: FloatArray | None = None
    offset_variance: float = 0.0

    @property
    def measured(self) -> bool:
        return self.source == SEED_REPLICATES


def _window_noise_of_run_means(points: Points, scale: float) -> float:
    """The median over runs of the variance of a run's GLS mean from its window noise alone (mu^2)."""
    _, infos = _Metric(points, 0.0).run_level(np.zeros(points.n))
    return float(np.median(scale / infos))


def _scale_within(points: Points, groups: IntArray, lam: float) -> float:
    """sigma^2 from the residuals about each group's own smooth mean (at lambda; with one run per group it does
    not depend on lambda: the offset is in the group's intercept)."""
    design = _group_design(points, groups)
    _, rss, _ = _solve(_Metric(points, lam), design, points.mu)
    dof = points.n - np.linalg.matrix_rank(design)
    return rss / dof if dof > 0 else math.nan


def run_offset(points: Points, seed_scatter: float, seed_scatter_basis: str) -> RunOffset:
    """The run-to-run offset of a campaign (module docstring).

    With seed replicates (``points.group``: some point holds two runs or more): lambda by REML, each replicate
    group with its own smooth mean in H (:func:`_group_design`), so that only runs differing by their seed
    measure it; the points without replicates then get the same offset. Without any: the offset that the given
    ``seed_scatter`` (the standard deviation of mu_eff between seeds measured elsewhere, ``seed_scatter_basis``
    says where) leaves beyond a run's window noise, ``offset_sd^2 = seed_scatter^2 - v``, at least 0, with
    ``v`` the median variance of a run's mean from its windows.
    """
    cbar = points.mean_variance
    counts = points.replicate_counts()
    replicated = {g: n for g, n in counts.items() if n > 1}
    if replicated:
        groups = points.groups
        model = Model(tuple(f"group_term[{k}]" for k in range(_group_design(points, groups).shape[1])),
                      lambda p, _: _group_design(p, groups))
        lam, weights = _lambda_search(points, model, None)
        scale = _scale_within(points, groups, lam)
        offset_sd = math.sqrt(scale * lam * cbar) if lam > 0 else 0.0
        measured = math.sqrt(offset_sd**2 + _window_noise_of_run_means(points, scale))
        n_runs = sum(replicated.values())
        variance = float(np.sum(weights * np.sqrt(scale * np.exp(LOG_LAMBDA_GRID) * cbar)))**2 \
            if weights.sum() > 0 else offset_sd**2
        return RunOffset(lam, SEED_REPLICATES, measured, offset_sd, scale, len(replicated), n_runs,
                         f"measured (REML) on {n_runs} seed replicates of {len(replicated)} point(s): runs of one "
                         f"driving point and section differing only by their seed", weights,
                         max(variance, offset_sd**2))
    scale = _scale_within(points, points.run, 0.0)
    noise = _window_noise_of_run_means(points, scale) if math.isfinite(scale) else math.nan
    offset_sd = math.sqrt(max(seed_scatter**2 - noise, 0.0)) if math.isfinite(noise) else seed_scatter
    lam = offset_sd**2 / (scale * cbar) if math.isfinite(scale) and scale > 0 and cbar > 0 else 0.0
    return RunOffset(lam, SEED_SCATTER_GIVEN, seed_scatter, offset_sd, scale, 0, 0,
                     f"no seed replicates in these runs: the seeds' scatter of mu_eff {seed_scatter:g} "
                     f"({seed_scatter_basis}), less what a run's own window noise already holds", None, offset_sd**2)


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


#: Grid weights below this are left out of the average over lambda.
MIN_LAMBDA_WEIGHT = 1e-4


def _averaged_over_lambda(points: Points, model: Model, values: FloatArray, covariance: FloatArray,
                          nonlinear: float | None, weights: FloatArray) -> FloatArray:
    """The covariance with the uncertainty of the run-to-run offset in it.

    REML estimates of a variance from a few replicates often fall to 0, and errors computed at such a
    value are too small whenever the runs really scatter. So the covariance is averaged over lambda
    with the replicates' restricted likelihood as weight (:func:`run_offset`):
    ``sum_j w_j [C_j + (theta_j - theta)(theta_j - theta)^T]``, the law of total variance.
    """
    total, used = np.zeros_like(covariance), 0.0
    for log_lam, w in zip(LOG_LAMBDA_GRID, weights):
        if w < MIN_LAMBDA_WEIGHT:
            continue
        try:
            theta, cov, _, _, _ = _estimate(points, model, math.exp(log_lam), nonlinear)
        except np.linalg.LinAlgError:
            continue
        if np.all(np.isfinite(cov)):
            shift = theta - values
            total += w * (cov + np.outer(shift, shift))
            used += w
    return total / used if used > 0 else covariance


#: Fewest degrees of freedom at the run level (runs minus parameters) for the run-level ratio.
MIN_RUN_DOF = 3


def _run_level_ratio(points: Points, metric: _Metric, residual: FloatArray, sigma2: float, n_params: int) -> float:
    """How much more the runs' mean residuals scatter than the covariance says (1 if they do not, or too few runs).

    ``q = sum_r m_r^2 I_r / sigma^2 / (R - p)``, ``m_r`` the GLS mean of run r's residuals and ``I_r``
    its information. The covariance is multiplied by ``q`` when ``q > 1`` (as the Hartung-Knapp
    correction of meta-analysis does): an offset that came out too small, or a law that does not hold
    between the runs, then still gives honest errors (the estimates are not moved).
    """
    dof = len(points.run_slices) - n_params
    if dof < MIN_RUN_DOF or not sigma2 > 0:
        return 1.0
    means, infos = metric.run_level(residual)
    return float(np.sum(means**2 * infos) / sigma2 / dof)


def fit(points: Points, model: Model, offset: RunOffset) -> GlsFit:
    """Fit ``model`` to ``points`` with the covariance of the module docstring, the run-to-run offset held at
    ``offset`` (:func:`run_offset`: measured on the seed replicates, or given).

    The nonlinear parameter is found by generalised least squares at that offset. Where the replicates measured
    the offset, the covariance is averaged over its uncertainty (:func:`_averaged_over_lambda`); it is then
    multiplied by the run-level ratio when the runs scatter more than it allows (:func:`_run_level_ratio`).
    """
    lam = offset.lam
    values, covariance, sigma2, nonlinear, at_bound = _estimate(points, model, lam)
    if offset.weights is not None:
        covariance = _averaged_over_lambda(points, model, values, covariance, nonlinear, offset.weights)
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
                  point_variance=sigma2 * (diagonal + lam * cbar), lambda_estimated=offset.measured,
                  run_ratio=run_ratio, mean_variance=cbar)


def linear_estimate(points: Points, model: Model, lam: float, target: FloatArray) -> FloatArray:
    """The linear parameters of ``model`` (no nonlinear one) that generalised least squares at ``lam`` gives for
    ``target`` in place of the measured mu: what the same fit would report of another law (the paper's) at the
    same windows."""
    beta, _, _ = _solve(_Metric(points, lam), model.design(points, None), np.asarray(target, dtype=float))
    return beta
