"""The posterior of a calibration from its runs: a response surface fitted to the evaluations, whichever sampler
placed them (docs/calibration.md).

Each observable ``mu_j(theta)`` (one per target condition: a height, a driving point) is fitted as a quadratic in
the parameters to the evaluations nearest the target (those with ``chi2 <= chi2_min + 12``, at least three times
the quadratic's coefficients). The evaluations' scatter about it, ``s_fit``, holds the seeds' noise and any lack of
fit. On a grid over the region those evaluations span (10% beyond, inside the box), the likelihood of the target
``y`` is Gaussian with variance ``s_obs^2 + v(theta)``, ``v`` the fit's own prediction variance; the prior is flat
in the box. Measured on surrogates with a known truth (/work/notes/calibration.md, docs/calibration.md): sd within
0.95-1.00 of the exact posterior's, coverage equal to its, slightly conservative on a noisy simulator.

The checks every report carries come from here: the goodness of fit (``chi2_min`` against ``n_observables -
n_identified`` degrees of freedom, flagged below ``p = 1e-3``), ``s_fit`` against the seeds' noise, the
parameters the target does not identify (posterior sd at least half the prior's, ``range/sqrt(12)``), and the
posterior mass on an edge of the grid that is not the box's (above 0.005: the region is too small).

Pure numpy and scipy; parameters in the spec's units, observables dimensionless (friction coefficients).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

FloatArray = NDArray[np.float64]

#: evaluations within this chi-square of the best one enter the fit
SELECTION_DELTA_CHI2 = 12.0
#: a goodness of fit below this p-value says the target is out of the scene's reach
GOODNESS_P_FLAG = 1e-3
#: posterior mass on a grid edge inside the box above which the fitted region is too small
EDGE_MASS_FLAG = 0.005
#: a parameter whose posterior sd is at least this fraction of the prior's is not identified
UNIDENTIFIED_SD_FRACTION = 0.5
#: grid points per parameter, by the number of parameters
GRID_POINTS = {1: 401, 2: 121, 3: 41, 4: 21}
#: the two-sided probability of +-2 sigma, and its quantiles
TWO_SIGMA_QUANTILES = (0.02275, 0.97725)


def quadratic_features(unit: FloatArray) -> FloatArray:
    """The columns ``1, u_i, u_i u_j (i <= j)`` of points ``unit`` (n, p) in unit-box coordinates."""
    n, p = unit.shape
    columns = [np.ones(n)] + [unit[:, i] for i in range(p)]
    columns += [unit[:, i] * unit[:, j] for i in range(p) for j in range(i, p)]
    return np.stack(columns, axis=1)


def coefficients(p: int) -> int:
    """Coefficients of a full quadratic in ``p`` parameters."""
    return 1 + p + p * (p + 1) // 2


def minimum_evaluations(p: int) -> int:
    """Evaluations the response surface needs before it reports a posterior (three per coefficient, 12 at least)."""
    return max(3 * coefficients(p), 12)


@dataclass(frozen=True)
class Posterior:
    """The response-surface posterior and its checks (parameters in the spec's units).

    Attributes
    ----------
    names : parameter names, in order.
    mean, cov : posterior mean (p,) and covariance (p, p).
    best : the grid point of highest likelihood (p,), and ``best_prediction`` the surface's observables there.
    quantiles : per parameter, the 2.3%, 50% and 97.7% points of its marginal (the +-2 sigma interval).
    prediction, prediction_sd : the observables' posterior mean and sd (m,), the target's noise excluded.
    chi2_min, dof, p_value : goodness of fit at the best point (variance ``s_obs^2 + v``).
    s_fit : the evaluations' scatter about the surface per observable (m,).
    identified : per parameter, whether the target pins it (sd below half the prior's).
    edge_mass : posterior mass on grid edges inside the box.
    n_used : evaluations the surface was fitted to.
    """

    names: tuple[str, ...]
    mean: FloatArray
    cov: FloatArray
    best: FloatArray
    best_prediction: FloatArray
    quantiles: FloatArray
    prediction: FloatArray
    prediction_sd: FloatArray
    chi2_min: float
    dof: int
    p_value: float
    s_fit: FloatArray
    identified: tuple[bool, ...]
    edge_mass: float
    n_used: int
    prior_sd: FloatArray = field(default_factory=lambda: np.empty(0))

    @property
    def sd(self) -> FloatArray:
        return np.sqrt(np.clip(np.diag(self.cov), 0.0, None))

    @property
    def correlation(self) -> FloatArray:
        sd = self.sd
        with np.errstate(invalid="ignore", divide="ignore"):
            corr = self.cov / np.outer(sd, sd)
        return np.where(np.isfinite(corr), corr, 0.0)

    @property
    def out_of_reach(self) -> bool:
        """The goodness of fit says no parameters in the box reproduce the target."""
        return bool(self.p_value < GOODNESS_P_FLAG)

    @property
    def region_too_small(self) -> bool:
        return bool(self.edge_mass > EDGE_MASS_FLAG)

    def as_dict(self) -> dict[str, object]:
        """A JSON-ready summary (what ``DIR/calibration/posterior.json`` holds)."""
        def plain(values: FloatArray) -> list[float]:
            return [float(v) for v in np.ravel(values)]
        return {"names": list(self.names), "mean": plain(self.mean), "sd": plain(self.sd),
                "covariance": [plain(row) for row in self.cov], "correlation": [plain(r) for r in self.correlation],
                "best": plain(self.best), "best_prediction": plain(self.best_prediction),
                "quantiles_2sigma": {name: plain(q) for name, q in zip(self.names, self.quantiles)},
                "prediction": plain(self.prediction), "prediction_sd": plain(self.prediction_sd),
                "chi2_min": self.chi2_min, "dof": self.dof, "p_value": self.p_value, "s_fit": plain(self.s_fit),
                "identified": list(self.identified), "prior_sd": plain(self.prior_sd),
                "edge_mass": self.edge_mass, "n_used": self.n_used, "out_of_reach": self.out_of_reach,
                "region_too_small": self.region_too_small}


def chi_square(observed: ArrayLike, target: ArrayLike, sd: ArrayLike) -> FloatArray:
    """``sum_j ((observed_j - target_j) / sd_j)^2`` per row of ``observed`` (n, m)."""
    residual = (np.atleast_2d(np.asarray(observed, float)) - np.asarray(target, float)) / np.asarray(sd, float)
    return np.sum(residual**2, axis=1)


def _weighted_moments(points: FloatArray, weights: FloatArray) -> tuple[FloatArray, FloatArray]:
    mean = weights @ points
    centred = points - mean
    return mean, (weights[:, None] * centred).T @ centred


def _marginal_quantiles(axis_values: FloatArray, marginal: FloatArray) -> FloatArray:
    cumulative = np.cumsum(marginal)
    cumulative /= cumulative[-1]
    return np.interp([TWO_SIGMA_QUANTILES[0], 0.5, TWO_SIGMA_QUANTILES[1]], cumulative, axis_values)


def response_surface_posterior(names: tuple[str, ...], theta: ArrayLike, observed: ArrayLike, target: ArrayLike,
                               target_sd: ArrayLike, selection_sd: ArrayLike, low: ArrayLike,
                               high: ArrayLike) -> Posterior | None:
    """The posterior of the parameters from evaluations ``theta`` (n, p) with observables ``observed`` (n, m).

    Parameters
    ----------
    names : the parameters' names (p).
    theta : the evaluated parameters, in the spec's units (n, p).
    observed : each evaluation's observables (its seeds' mean per target condition), dimensionless (n, m).
    target, target_sd : the target's values and their standard deviations (m), dimensionless.
    selection_sd : the sd that ranks evaluations for the fit (m): the target's and the seeds' mean's combined.
    low, high : the box of the prior (p), in the spec's units.

    Returns
    -------
    Posterior or None
        None while there are fewer evaluations than :func:`minimum_evaluations`.
    """
    x = np.asarray(theta, float)
    mu = np.asarray(observed, float)
    y, s_obs = np.asarray(target, float), np.asarray(target_sd, float)
    lo, hi = np.asarray(low, float), np.asarray(high, float)
    n, p = x.shape
    if n < minimum_evaluations(p):
        return None
    chi2 = chi_square(mu, y, selection_sd)
    order = np.argsort(chi2, kind="stable")
    keep = max(minimum_evaluations(p), int(np.sum(chi2 <= chi2.min() + SELECTION_DELTA_CHI2)))
    chosen = order[:keep]
    unit = (x[chosen] - lo) / (hi - lo)
    design = quadratic_features(unit)
    fitted, *_ = np.linalg.lstsq(design, mu[chosen], rcond=None)
    residual = mu[chosen] - design @ fitted
    dof_fit = max(keep - coefficients(p), 1)
    s2_fit = np.sum(residual**2, axis=0) / dof_fit                       # per observable
    inverse = np.linalg.pinv(design.T @ design)
    span = unit.max(axis=0) - unit.min(axis=0)
    grid_lo = np.clip(unit.min(axis=0) - 0.1 * span, 0.0, 1.0)
    grid_hi = np.clip(unit.max(axis=0) + 0.1 * span, 0.0, 1.0)
    points = GRID_POINTS.get(p, 13)
    axes = [np.linspace(grid_lo[i], grid_hi[i], points) for i in range(p)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, p)
    features = quadratic_features(grid)
    prediction = features @ fitted                                        # (G, m)
    leverage = np.einsum("ij,jk,ik->i", features, inverse, features)
    variance = s_obs**2 + leverage[:, None] * s2_fit[None, :]
    log_like = -0.5 * np.sum((prediction - y) ** 2 / variance + np.log(variance), axis=1)
    weights = np.exp(log_like - log_like.max())
    weights /= weights.sum()
    physical = lo + grid * (hi - lo)
    mean, cov = _weighted_moments(physical, weights)
    shaped = weights.reshape((points,) * p)
    edge = 0.0
    quantiles = []
    for i in range(p):
        if grid_lo[i] > 0:
            edge += float(np.take(shaped, 0, axis=i).sum())
        if grid_hi[i] < 1:
            edge += float(np.take(shaped, -1, axis=i).sum())
        marginal = shaped.sum(axis=tuple(j for j in range(p) if j != i))
        quantiles.append(_marginal_quantiles(lo[i] + axes[i] * (hi[i] - lo[i]), marginal))
    chi2_grid = np.sum((prediction - y) ** 2 / variance, axis=1)
    best = int(np.argmax(log_like))
    prior_sd = (hi - lo) / math.sqrt(12.0)
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    identified = tuple(bool(s < UNIDENTIFIED_SD_FRACTION * ps) for s, ps in zip(sd, prior_sd))
    dof = max(mu.shape[1] - sum(identified), 0)
    chi2_min = float(chi2_grid[best])
    p_value = float(stats.chi2.sf(chi2_min, dof)) if dof > 0 else math.nan
    predicted_mean = weights @ prediction
    predicted_sd = np.sqrt(np.clip(weights @ (prediction - predicted_mean) ** 2, 0.0, None))
    return Posterior(names=tuple(names), mean=mean, cov=cov, best=physical[best], best_prediction=prediction[best],
                     quantiles=np.array(quantiles), prediction=predicted_mean, prediction_sd=predicted_sd,
                     chi2_min=chi2_min, dof=dof, p_value=p_value, s_fit=np.sqrt(s2_fit), identified=identified,
                     edge_mass=edge, n_used=keep, prior_sd=prior_sd)


def is_stable(previous: Posterior | None, current: Posterior, move_sd: float = 0.2) -> bool:
    """Whether the posterior has settled: in every identified parameter its centre moved by less than ``move_sd``
    of its sd, and its sd changed by less than half of ``move_sd`` (10% at the default), since the last batch."""
    if previous is None:
        return False
    sd, before = current.sd, previous.sd
    identified = np.array(current.identified, bool)
    if not identified.any():
        return True  # nothing is pinned: more runs of the same kind will not pin it either
    with np.errstate(divide="ignore", invalid="ignore"):
        moved = np.abs(current.mean - previous.mean) / sd
        changed = np.abs(sd / before - 1.0)
    return bool(np.all(moved[identified] < move_sd) and np.all(changed[identified] < move_sd / 2))


def refinement_points(posterior: Posterior, count: int, low: ArrayLike, high: ArrayLike,
                      rng: np.random.Generator, widen: float = 2.0) -> FloatArray:
    """``count`` points drawn from the posterior's Gaussian summary, its covariance times ``widen``, inside the box
    (the refinement batch: it puts the last runs where the posterior is, measured to give honest sds)."""
    lo, hi = np.asarray(low, float), np.asarray(high, float)
    cov = posterior.cov * widen + np.diag(((hi - lo) * 1e-6) ** 2)
    drawn: list[FloatArray] = []
    for _ in range(1000):
        z = rng.multivariate_normal(posterior.mean, cov, size=4 * count)
        drawn.extend(z[np.all((z > lo) & (z < hi), axis=1)])
        if len(drawn) >= count:
            return np.array(drawn[:count])
    # the posterior lies outside the box (only when it sits on a bound): uniform in the box instead
    return lo + rng.random((count, lo.size)) * (hi - lo)


__all__ = ["EDGE_MASS_FLAG", "GOODNESS_P_FLAG", "Posterior", "chi_square", "coefficients", "is_stable",
           "minimum_evaluations", "quadratic_features", "refinement_points", "response_surface_posterior"]
