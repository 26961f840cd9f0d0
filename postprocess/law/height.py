"""The friction law across runs: Eq. (9) with mu_0 and N shared and mu_inf per driving condition.

Steps, for the fitted frames of every run:

1. **Independent windows.** The frames past the transient are cut into consecutive windows that do
   not overlap (:func:`independent_windows`, as many frames per window as the local slopes of
   :func:`postprocess.spreading.local_friction`, which overlap by half and so are not independent);
   in each, the slope of ``W^3`` gives a local ``mu`` (the inverse of Eq. (8)) at the window's mean
   height ``H``.
2. **The law with an honest covariance** (:mod:`postprocess.law.gls`): neighbouring windows of a run
   are correlated (AR(1), estimated), and runs differ by an offset beyond the law. The offset is set once,
   before any law is fitted, from the seed replicates (runs of one driving point and section that differ
   only by their seed), or, without any, from the seeds' scatter measured in this project
   (:data:`DEFAULT_SEED_SCATTER`): never a free parameter of a law, which could take the difference between
   sections (the height signal) for an offset.
3. **Only what the data pin.** Models are tried from the richest down (:data:`LEVELS`), and the first
   whose every parameter is pinned is the law: ``free`` (mu_0, N and every mu_inf fitted), then
   ``paper_n`` (N held at the paper's 7.8, said so), then ``height_independent`` (one mu per condition,
   no height law). A parameter is pinned when its standard error is below :data:`MAX_MU_REL_STDERR` of
   its value (a friction coefficient) or :data:`MAX_REL_STDERR` of it (N), it lies inside its physical
   range, and the search did not end on a bound. Each rejected level is kept with its reason and its
   values, so a reader sees, e.g., "N = 114 +/- 2400: not pinned".
4. **The trend** ``d mu / d(H/d)`` (one slope shared, an intercept per condition; and a slope per
   condition), which answers whether thin layers have less friction (the paper) or more, whatever level is
   pinned; and the **direction** of the fitted Eq. (9): ``mu_inf - mu_0`` per condition, positive in the
   paper, negative for a law the other way round.

The parabola ``mu_P(I)``, ``zeta`` and Eq. (10) built on this are in :mod:`postprocess.law.inertial`.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from physics.frictionlaws import MU_0, MU_P_CURVATURE, MU_P_PEAK, MU_P_PEAK_INERTIAL_NUMBER, N_GRAINS
from physics.linefit import fit_line
from physics.theory import dmu_dslope, mu_from_slope
from postprocess.law import gls
from postprocess.law.noise import FrameNoise, FrameWindows, estimate_frame_noise, window_covariance
from postprocess.spreading import LOCAL_MIN_FRAMES, LOCAL_WINDOW_SHARE

FloatArray = NDArray[np.float64]

#: A friction coefficient is pinned when its standard error is at most this fraction of its value (it is then
#: known to within a quarter: 4 standard errors from 0).
MAX_MU_REL_STDERR = 0.25
#: N is pinned when its standard error is at most this fraction of its value.
MAX_REL_STDERR = 0.5
#: A friction coefficient outside this range is not a result.
MU_RANGE = (0.0, 3.0)
#: Heights must span at least this many grain diameters for any height dependence to be fitted.
MIN_HEIGHT_SPAN_D = 1.0
#: A condition needs at least this many windows.
MIN_WINDOWS_PER_CONDITION = 2
#: The seeds' scatter of mu_eff a campaign without seed replicates is given (docs/results.md): the sd between 24
#: seeds at the demo point (a = 0.39 mm, f = 28 Hz, S = 24 mm^2; 0.018), the larger of the two measured (8 seeds
#: of the smoke point of tests/test_replicates.py scatter by 0.008).
DEFAULT_SEED_SCATTER = 0.018
DEFAULT_SEED_SCATTER_BASIS = ("measured between 24 seeds at the demo point a = 0.39 mm, f = 28 Hz, S = 24 mm^2; "
                              "docs/results.md")
#: The levels tried, richest first.
LEVELS = ("free", "paper_n", "height_independent")
LEVEL_MEANING = {
    "free": "Eq. (9) with mu_0 and N shared by every run and mu_inf per driving condition, all fitted",
    "paper_n": f"Eq. (9) with N held at the paper's {N_GRAINS:g} (not measured here), mu_0 shared and mu_inf "
               "per driving condition fitted",
    "height_independent": "no height law: one mu per driving condition (the mean over the heights measured)",
}


@dataclass(frozen=True)
class Windows:
    """Non-overlapping windows of one run: centre time (s), mean H (m), slope (m^3/s) and mu per window,
    and the frames they were cut from (for their covariance, :mod:`postprocess.law.noise`)."""

    t_s: FloatArray
    height_m: FloatArray
    slope_m3_s: FloatArray
    mu: FloatArray
    frames_per_window: int
    frames: FrameWindows


def window_frames_for(n_frames: int) -> int:
    """Frames per window: ``max(LOCAL_MIN_FRAMES, LOCAL_WINDOW_SHARE * n)``, as for the local slopes."""
    return max(LOCAL_MIN_FRAMES, int(round(LOCAL_WINDOW_SHARE * n_frames)))


def independent_windows(t_s: ArrayLike, width_m: ArrayLike, height_m: ArrayLike, section_m2: float,
                        amplitude_m: float, frequency_hz: float, window_frames: int | None = None) -> Windows:
    """Local ``mu`` in consecutive windows that share no frame.

    Parameters
    ----------
    t_s, width_m, height_m : array_like
        Time (s), width ``W`` (m) and maximum height ``H`` (m) of the frames past the transient.
    section_m2, amplitude_m, frequency_hz : float
        ``S`` (m^2), ``a`` (m), ``f`` (Hz).
    window_frames : int, optional
        Frames per window (:func:`window_frames_for` by default); the frames are split into
        ``n // window_frames`` windows whose sizes differ by at most one, so none is wasted.
    """
    t = np.asarray(t_s, dtype=float)
    w3 = np.asarray(width_m, dtype=float) ** 3
    h = np.asarray(height_m, dtype=float)
    keep = np.isfinite(t) & np.isfinite(w3) & np.isfinite(h)
    t, w3, h = t[keep], w3[keep], h[keep]
    size = window_frames or window_frames_for(t.size)
    count = t.size // size if size >= 3 else 0
    groups = tuple(np.array_split(np.arange(t.size), count)) if count else ()
    slopes = np.array([fit_line(t[g], w3[g], resamples=0).slope for g in groups], dtype=float)
    mu = np.atleast_1d(np.asarray(mu_from_slope(slopes, section_m2, frequency_hz, amplitude_m), dtype=float))
    gain = np.atleast_1d(np.asarray(dmu_dslope(slopes, section_m2, frequency_hz, amplitude_m), dtype=float))
    frames = FrameWindows(t, w3, groups, gain if groups else np.empty(0))
    return Windows(np.array([t[g].mean() for g in groups], dtype=float),
                   np.array([h[g].mean() for g in groups], dtype=float), slopes,
                   mu if groups else np.empty(0), size, frames)


@dataclass(frozen=True)
class RunWindows:
    """One run's windows and what the law needs of the run. ``point`` names its seed replicates: runs that share
    it differ only by their seed (empty: a point of its own)."""

    run_id: str
    condition: str
    grain_diameter_m: float
    windows: Windows
    point: str = ""

    @property
    def replicate_key(self) -> str:
        return self.point or f"run:{self.run_id}"


@dataclass(frozen=True)
class Estimate:
    """A parameter: its value and standard error, or why it is left out."""

    value: float
    stderr: float
    status: str  # "fitted", "assumed" (a value of the paper, not measured) or "left_out"
    reason: str = ""

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"status": self.status}
        if self.status != "left_out":
            out.update(value=self.value, stderr=self.stderr)
        if self.reason:
            out["reason"] = self.reason
        return out

    @property
    def known(self) -> bool:
        return self.status != "left_out"


LEFT_OUT = "left_out"


def left_out(reason: str) -> Estimate:
    return Estimate(math.nan, math.nan, LEFT_OUT, reason)


@dataclass(frozen=True)
class Attempt:
    """One level tried: accepted or not, why, and the values it gave (pinned or not)."""

    level: str
    accepted: bool
    reason: str
    values: dict[str, tuple[float, float]]


@dataclass
class HeightLaw:
    """The law across runs (see the module docstring); conditions in order of first appearance."""

    level: str
    mu_0: Estimate
    n_grains: Estimate
    mu_inf: dict[str, Estimate]
    trend: Estimate
    trend_verdict: str
    attempts: list[Attempt]
    noise: dict[str, Any]
    points: gls.Points | None
    fit: gls.GlsFit | None
    conditions: list[str]
    run_ids: list[str]
    height_span_d: tuple[float, float]
    excluded: dict[str, str] = field(default_factory=dict)
    offset: gls.RunOffset | None = None
    trend_by_condition: dict[str, Estimate] = field(default_factory=dict)
    contrast: dict[str, Estimate] = field(default_factory=dict)
    direction: str = "unresolved"
    point_of_run: dict[str, str] = field(default_factory=dict)

    def covariance_of(self, names: list[str]) -> FloatArray:
        """The covariance of the named fitted parameters of the accepted level (NaN where not fitted)."""
        out = np.full((len(names), len(names)), math.nan)
        if self.fit is None:
            return out
        index = [self.fit.names.index(n) if n in self.fit.names else -1 for n in names]
        for i, a in enumerate(index):
            for j, b in enumerate(index):
                if a >= 0 and b >= 0:
                    out[i, j] = self.fit.covariance[a, b]
        return out


def _points(runs: list[RunWindows], conditions: list[str]) -> tuple[gls.Points, FrameNoise]:
    noise = estimate_frame_noise([r.windows.frames for r in runs])
    blocks = []
    for item, sigma in zip(runs, noise.sigma):
        block = window_covariance(item.windows.frames, noise.rho, sigma)
        floor = 1e-9 * float(np.max(np.diag(block), initial=0.0)) + 1e-16
        blocks.append(block + floor * np.eye(block.shape[0]))
    mu = np.concatenate([r.windows.mu for r in runs])
    height_d = np.concatenate([r.windows.height_m / r.grain_diameter_m for r in runs])
    cond = np.concatenate([np.full(r.windows.mu.size, conditions.index(r.condition)) for r in runs])
    run = np.concatenate([np.full(r.windows.mu.size, k) for k, r in enumerate(runs)])
    keys = list(dict.fromkeys(r.replicate_key for r in runs))
    group = np.concatenate([np.full(r.windows.mu.size, keys.index(r.replicate_key)) for r in runs])
    return gls.Points(mu=mu, height_d=height_d, condition=cond.astype(np.int64), run=run.astype(np.int64),
                      run_blocks=tuple(blocks), n_conditions=len(conditions), group=group.astype(np.int64)), noise


def _onehot(points: gls.Points) -> FloatArray:
    return np.eye(points.n_conditions)[points.condition]


def _eq9_design(points: gls.Points, n_grains: float | None) -> FloatArray:
    decay = np.exp(-points.height_d / float(n_grains if n_grains is not None else N_GRAINS))
    return np.column_stack([decay, (1.0 - decay)[:, None] * _onehot(points)])


def _eq9_derivative(points: gls.Points, n_grains: float, beta: FloatArray) -> FloatArray:
    mu_0, mu_inf = beta[0], beta[1:][points.condition]
    return (mu_0 - mu_inf) * np.exp(-points.height_d / n_grains) * points.height_d / n_grains**2


def _models(conditions: list[str], n_bounds: tuple[float, float]) -> dict[str, gls.Model]:
    mu_inf = tuple(f"mu_inf[{c}]" for c in conditions)
    return {
        "free": gls.Model(("mu_0",) + mu_inf, _eq9_design, "n_grains", _eq9_derivative, n_bounds),
        "paper_n": gls.Model(("mu_0",) + mu_inf, lambda p, _: _eq9_design(p, N_GRAINS)),
        "height_independent": gls.Model(mu_inf, lambda p, _: _onehot(p)),
        "trend": trend_model(conditions),
        "trend_by_condition": gls.Model(mu_inf + tuple(f"trend[{c}]" for c in conditions),
                                        lambda p, _: np.column_stack([_onehot(p), (p.height_d - p.height_d.mean())
                                                                      [:, None] * _onehot(p)])),
    }


def trend_model(conditions: list[str]) -> gls.Model:
    """``mu = c_condition + trend (H/d - mean H/d)``: an intercept per condition, one slope (per grain diameter)."""
    return gls.Model(tuple(f"mu_inf[{c}]" for c in conditions) + ("trend",), lambda p, _: np.column_stack(
        [_onehot(p), p.height_d - p.height_d.mean()]))


def mu_pinned(value: float, stderr: float) -> bool:
    """A friction coefficient inside its range whose error is at most :data:`MAX_MU_REL_STDERR` of it."""
    return bool(MU_RANGE[0] <= value <= MU_RANGE[1] and stderr <= MAX_MU_REL_STDERR * abs(value))


def _why_not_pinned(fit: gls.GlsFit) -> list[str]:
    reasons = []
    for name, value in zip(fit.names, fit.values):
        err = fit.stderr(name)
        shown = f"{name} = {value:.3g} +/- {err:.2g}"
        if name == "n_grains":
            if fit.at_bound:
                reasons.append(f"{shown}: the search ended on its bound")
            elif not (err <= MAX_REL_STDERR * value):
                reasons.append(f"{shown}: not pinned (error above {MAX_REL_STDERR:.0%} of the value)")
        elif not mu_pinned(value, err):
            reasons.append(f"{shown}: not pinned (error above {MAX_MU_REL_STDERR:.0%} of the value)"
                           if MU_RANGE[0] <= value <= MU_RANGE[1] else
                           f"{shown}: outside {MU_RANGE[0]:g}..{MU_RANGE[1]:g}, not a friction coefficient")
    return reasons


def _values(fit: gls.GlsFit) -> dict[str, tuple[float, float]]:
    return {n: (float(v), fit.stderr(n)) for n, v in zip(fit.names, fit.values)}


def _trend_verdict(trend: Estimate) -> str:
    """The windows' trend in words, resolved beyond :data:`DIRECTION_SIGMAS` standard errors."""
    if not trend.known:
        return trend.reason
    if trend.value > DIRECTION_SIGMAS * trend.stderr:
        return "mu rises with H: thin layers have less friction, as the paper found"
    if trend.value < -DIRECTION_SIGMAS * trend.stderr:
        return "mu falls as H grows: thin layers have more friction, the opposite of the paper"
    return f"no height dependence resolved: the trend is within {DIRECTION_SIGMAS:g} standard errors of 0"


#: The direction of a fitted Eq. (9): mu_inf - mu_0 beyond this many standard errors (resolved, as the
#: comparison with the paper calls a difference: postprocess.comparison.APART_SIGMAS).
DIRECTION_SIGMAS = 3.0
DIRECTIONS = {
    "paper": "mu_0 below mu_inf: thin layers have less friction, as in the paper",
    "inverted": "mu_0 above mu_inf: the law the other way round from the paper's (thin layers have more friction)",
    "mixed": "mu_0 below mu_inf at some conditions and above it at others",
    "unresolved": "mu_inf - mu_0 is within 3 standard errors of 0 at every condition (or no Eq. (9) pinned)",
}


def _contrast(level: str, fit: gls.GlsFit | None, law_conditions: list[str], mu_inf: dict[str, Estimate],
              mu_0: Estimate, covariance_of: Callable[[list[str]], FloatArray]
              ) -> tuple[dict[str, Estimate], str]:
    """``mu_inf - mu_0`` per condition with its error, and the direction of the law (:data:`DIRECTIONS`)."""
    if fit is None or level not in ("free", "paper_n"):
        return {}, "unresolved"
    out = {}
    for c in law_conditions:
        cov = covariance_of(["mu_0", f"mu_inf[{c}]"])
        err = math.sqrt(max(cov[0, 0] + cov[1, 1] - 2 * cov[0, 1], 0.0))
        out[c] = Estimate(mu_inf[c].value - mu_0.value, err, "fitted")
    above = any(e.value > DIRECTION_SIGMAS * e.stderr for e in out.values())
    below = any(e.value < -DIRECTION_SIGMAS * e.stderr for e in out.values())
    return out, ("mixed" if above and below else "paper" if above else "inverted" if below else "unresolved")


def _conditions(runs: list[RunWindows]) -> tuple[list[RunWindows], list[str], dict[str, str]]:
    excluded: dict[str, str] = {}
    usable = [r for r in runs if r.windows.mu.size and np.all(np.isfinite(r.windows.mu))]
    for r in runs:
        if r not in usable:
            excluded[r.run_id] = ("no independent window of its fitted frames" if not r.windows.mu.size
                                  else "a window's slope gives no mu (no spreading in it)")
    counts: dict[str, int] = {}
    for r in usable:
        counts[r.condition] = counts.get(r.condition, 0) + r.windows.mu.size
    thin = {c for c, n in counts.items() if n < MIN_WINDOWS_PER_CONDITION}
    for r in usable:
        if r.condition in thin:
            excluded[r.run_id] = (f"its driving condition {r.condition} has {counts[r.condition]} window(s), fewer "
                                  f"than {MIN_WINDOWS_PER_CONDITION}")
    usable = [r for r in usable if r.condition not in thin]
    conditions = list(dict.fromkeys(r.condition for r in usable))
    return usable, conditions, excluded


def fit_height_law_across(runs: list[RunWindows], n_bounds: tuple[float, float] = (0.3, 1000.0),
                          seed_scatter: float = DEFAULT_SEED_SCATTER,
                          seed_scatter_basis: str = DEFAULT_SEED_SCATTER_BASIS) -> HeightLaw:
    """Eq. (9) across runs, pinned parameters only (see the module docstring).

    Parameters
    ----------
    runs : list of RunWindows
        Every run's independent windows; runs of one driving condition share ``condition``, seed replicates
        ``point``.
    n_bounds : (float, float)
        Search range of ``N`` (grain diameters).
    seed_scatter, seed_scatter_basis : float, str
        The seeds' scatter of mu_eff (dimensionless) for a campaign without seed replicates, and where it was
        measured (:data:`DEFAULT_SEED_SCATTER`).

    Returns
    -------
    HeightLaw
        ``level`` is the accepted level, or ``"none"`` when no condition has enough windows.
    """
    usable, conditions, excluded = _conditions(runs)
    nothing = left_out("no run has enough independent windows")
    if not usable:
        return HeightLaw("none", nothing, nothing, {}, nothing, nothing.reason, [], {}, None, None, [], [],
                         (math.nan, math.nan), excluded)
    points, frame_noise = _points(usable, conditions)
    offset = gls.run_offset(points, seed_scatter, seed_scatter_basis)
    span = (float(points.height_d.min()), float(points.height_d.max()))
    models = _models(conditions, n_bounds)
    attempts: list[Attempt] = []
    narrow = span[1] - span[0] < MIN_HEIGHT_SPAN_D
    accepted: tuple[str, gls.GlsFit] | None = None
    for level in LEVELS:
        model = models[level]
        if level != "height_independent" and narrow:
            attempts.append(Attempt(level, False, f"H spans only {span[0]:.2f}-{span[1]:.2f} d, less than "
                                                  f"{MIN_HEIGHT_SPAN_D:g} d: too narrow for a height law", {}))
            continue
        n_params = len(model.linear) + (1 if model.nonlinear else 0)
        if points.n < n_params + 2:
            attempts.append(Attempt(level, False, f"{points.n} windows for {n_params} parameters: too few runs "
                                                  f"or windows", {}))
            continue
        fit = gls.fit(points, model, offset)
        reasons = _why_not_pinned(fit)
        attempts.append(Attempt(level, not reasons, "; ".join(reasons) or "every parameter pinned", _values(fit)))
        if not reasons:
            accepted = (level, fit)
            break
    trend = left_out(f"H spans only {span[0]:.2f}-{span[1]:.2f} d: too narrow for a trend") if narrow else None
    by_condition: dict[str, Estimate] = {}
    if trend is None and points.n >= len(conditions) + 3:
        tfit = gls.fit(points, models["trend"], offset)
        trend = Estimate(tfit.value("trend"), tfit.stderr("trend"), "fitted")
        if len(conditions) > 1 and points.n >= 2 * len(conditions) + 2:
            cfit = gls.fit(points, models["trend_by_condition"], offset)
            by_condition = {c: Estimate(cfit.value(f"trend[{c}]"), cfit.stderr(f"trend[{c}]"), "fitted")
                            for c in conditions}
    elif trend is None:
        trend = left_out(f"{points.n} windows: too few for a trend")
    if accepted is None:
        level, fit = "none", None
        mu_0 = n_grains = left_out("no level of the law is pinned by these runs")
        mu_inf = {c: left_out("no level of the law is pinned by these runs") for c in conditions}
    else:
        level, fit = accepted
        mu_inf = {c: Estimate(fit.value(f"mu_inf[{c}]"), fit.stderr(f"mu_inf[{c}]"), "fitted") for c in conditions}
        mu_0, n_grains = _shared(level, fit, attempts)
    noise = {"frame_correlation": frame_noise.rho, "frame_correlation_at_bound": frame_noise.rho_at_bound,
             "width_noise": dict(zip([r.run_id for r in usable], frame_noise.sigma)),
             "n_windows": points.n, "n_runs": len(usable), "run_scatter": offset.offset_sd,
             "run_scatter_estimated": offset.measured, "run_scatter_source": offset.source,
             "run_scatter_basis": offset.basis, "seed_scatter": offset.seed_scatter,
             "replicate_points": offset.replicate_points, "replicate_runs": offset.replicate_runs,
             "within_scale": math.sqrt(offset.within_scale) if offset.within_scale >= 0 else math.nan}
    if fit is not None:
        noise.update(scale=math.sqrt(fit.sigma2), run_ratio=fit.run_ratio, dof=fit.dof)
    law = HeightLaw(level, mu_0, n_grains, mu_inf, trend, _trend_verdict(trend), attempts, noise, points, fit,
                    conditions, [r.run_id for r in usable], span, excluded, offset, by_condition,
                    point_of_run={r.run_id: r.replicate_key for r in usable})
    law.contrast, law.direction = _contrast(level, fit, conditions, mu_inf, mu_0, law.covariance_of)
    return law


def _shared(level: str, fit: gls.GlsFit, attempts: list[Attempt]) -> tuple[Estimate, Estimate]:
    """mu_0 and N of the accepted level, with the reasons of the levels above it for what is left out."""
    rejected = "; ".join(f"{a.level}: {a.reason}" for a in attempts if not a.accepted)
    if level == "free":
        return (Estimate(fit.value("mu_0"), fit.stderr("mu_0"), "fitted"),
                Estimate(fit.value("n_grains"), fit.stderr("n_grains"), "fitted"))
    if level == "paper_n":
        return (Estimate(fit.value("mu_0"), fit.stderr("mu_0"), "fitted",
                         f"given N = {N_GRAINS:g} (the paper's), which these runs do not pin"),
                Estimate(N_GRAINS, 0.0, "assumed", f"not pinned by these runs ({rejected}); the paper's value held"))
    return (left_out(f"no height law pinned ({rejected})"), left_out(f"no height law pinned ({rejected})"))


#: The paper's values, for reference lines and the comparison.
PAPER = {"mu_0": MU_0, "n_grains": N_GRAINS, "mu_p_peak": MU_P_PEAK, "mu_p_curvature": MU_P_CURVATURE,
         "mu_p_peak_inertial_number": MU_P_PEAK_INERTIAL_NUMBER}
