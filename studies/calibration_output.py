"""What a calibration leaves in ``DIR/calibration/``: the posterior with its correlations and checks, the verdict
in words (reproduced, or out of the scene's reach with the best compromise and its residual), a spec fragment to
paste, the core-hours per batch (``batches.csv``), and ``summary.json``, which the campaign's report shows as its
calibration section (:mod:`postprocess.calibration_section`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from campaign import atomic
from studies.calibrate import CalibrationResult
from studies.calibration_evaluators import CONTINUUM
from studies.calibration_posterior import GOODNESS_P_FLAG, Posterior
from studies.calibration_target import FRICTION, Target

#: the seeds' scatter about the response surface above this many times the noise of a mean says lack of fit
LACK_OF_FIT_RATIO = 1.5


@dataclass(frozen=True)
class Verdict:
    """The calibration's outcome in words, and the numbers behind them."""

    reproduced: bool
    headline: str
    lines: tuple[str, ...]
    residual_rms: float
    trend: str


def _trend(target: Target, prediction: np.ndarray) -> str:
    """For a friction target over several heights: whether the best compromise follows the target's fall or rise
    from the thinnest to the thickest layer (within 2 of the target's sds)."""
    if target.quantity != FRICTION:
        return ""
    words = []
    for a, f in target.driving_points():
        index = [i for i, c in enumerate(target.conditions) if (c.amplitude_mm, c.frequency_hz) == (a, f)]
        if len(index) < 2:
            continue
        thin = min(index, key=lambda i: target.conditions[i].layer)
        thick = max(index, key=lambda i: target.conditions[i].layer)
        wanted = target.values[thick] - target.values[thin]
        got = float(prediction[thick] - prediction[thin])
        sd = math.hypot(target.sds[thick], target.sds[thin])
        h0, h1 = target.conditions[thin].layer, target.conditions[thick].layer
        follows = abs(got - wanted) <= 2 * sd
        words.append(f"a = {a:g} mm, f = {f:g} Hz: the target's mu changes by {wanted:+.3f} from H = {h0:g} d to "
                     f"{h1:g} d, the best compromise's by {got:+.3f}: the trend is "
                     f"{'reproduced' if follows else 'NOT reproduced'} (within 2 sd = {2 * sd:.3f})")
    return "; ".join(words)


def verdict(result: CalibrationResult) -> Verdict:
    """Reproduced or not, and why (see :mod:`studies.calibration_posterior` for the checks)."""
    posterior, request = result.posterior, result.request
    target = request.target_object()
    if posterior is None:
        return Verdict(False, f"no posterior yet: fewer usable evaluations than the response surface needs "
                              f"({result.stop_reason})", (), math.nan, "")
    residual = posterior.best_prediction - target.value_array
    rms = float(np.sqrt(np.mean(residual**2)))
    best = ", ".join(f"{n} = {v:.4g}" for n, v in zip(posterior.names, posterior.best))
    lines = []
    if posterior.out_of_reach:
        headline = (f"OUT OF THE SCENE'S REACH: no parameters in the box reproduce the target (chi2_min = "
                    f"{posterior.chi2_min:.3g} for {posterior.dof} dof, p = {posterior.p_value:.2g} < "
                    f"{GOODNESS_P_FLAG:g}). Best compromise: {best}, rms residual {rms:.3f}")
    else:
        p_text = f"p = {posterior.p_value:.2g}" if math.isfinite(posterior.p_value) else "no dof left to test it"
        headline = (f"target reproduced within its errors (chi2_min = {posterior.chi2_min:.3g} for {posterior.dof} "
                    f"dof, {p_text}) at {best}, rms residual {rms:.3f}")
    for name, mean, sd, q, ok, low, high in zip(posterior.names, posterior.mean, posterior.sd, posterior.quantiles,
                                                posterior.identified, request.low, request.high):
        if ok:
            lines.append(f"{name} = {mean:.4g} +- {sd:.2g} (2 sigma: {q[0]:.4g} to {q[2]:.4g})")
        else:
            lines.append(f"{name} is not identified by this target (posterior sd {sd:.2g}, at least half the "
                         f"prior's): anything in {low:g} to {high:g} fits about as well")
    names = posterior.names
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            lines.append(f"correlation {names[i]} / {names[j]}: {posterior.correlation[i, j]:+.2f}")
    obs_noise = result_noise(result)
    ratio = float(np.nanmax(posterior.s_fit / obs_noise)) if np.all(obs_noise > 0) else math.nan
    if math.isfinite(ratio):
        lines.append(f"scatter about the response surface {np.max(posterior.s_fit):.3g}, {ratio:.2g} times the "
                     f"seeds' noise of a mean{': lack of fit, the quadratic misses the map' if ratio > LACK_OF_FIT_RATIO else ''}")
    if posterior.region_too_small:
        lines.append(f"posterior mass {posterior.edge_mass:.3g} on an edge of the fitted region inside the box: "
                     f"the region is too small, run more batches there")
    trend = _trend(target, posterior.best_prediction)
    if request.model == CONTINUUM:
        lines.append("the continuum rung tests the loop; it is not a calibration of the DEM")
    return Verdict(not posterior.out_of_reach, headline, tuple(lines), rms, trend)


def result_noise(result: CalibrationResult) -> np.ndarray:
    """The seeds' noise of a point's mean per condition, from the ledger (0 where unmeasured)."""
    from studies.calibration_ledger import Ledger
    request = result.request
    keys = [c.key for c in request.target_object().conditions]
    ledger = Ledger.read(result.paths, request.names)
    return ledger.observations(keys, request.seeds).mean_sd(request.seeds)


def fragment(result: CalibrationResult, words: Verdict) -> str:
    """The calibrated keys as TOML lines to paste into a spec, each with its error; unidentified keys commented."""
    posterior, request = result.posterior, result.request
    lines = [f"# campaign calibrate, target: {request.target_object().source}",
             f"# {words.headline}"]
    if posterior is None:
        return "\n".join(lines + ["# no posterior: nothing to paste"]) + "\n"
    comment = "# " if request.model == CONTINUUM else ""
    if request.model == CONTINUUM:
        lines.append("# the continuum rung's parameters are the law's, not spec keys: nothing to paste")
    use = posterior.best if posterior.out_of_reach else posterior.mean
    what = "best compromise (not a fit: the target is out of reach)" if posterior.out_of_reach else \
        "posterior mean +- sd, 2 sigma interval"
    lines.append(f"# {what}")
    for r, value, sd, q, ok in zip(request.ranges, use, posterior.sd, posterior.quantiles, posterior.identified):
        shown = r.rounded(value)
        if ok:
            lines.append(f"{comment}{r.name} = {shown!r}   # +- {sd:.2g}, 2 sigma [{q[0]:.4g}, {q[2]:.4g}]")
        else:
            lines.append(f"# {r.name}: not identified by this target (anything in {r.low:g} to {r.high:g}); keep "
                         f"your value")
    for i, a in enumerate(posterior.names):
        for j in range(i + 1, len(posterior.names)):
            lines.append(f"# correlation {a} / {posterior.names[j]}: {posterior.correlation[i, j]:+.2f}")
    return "\n".join(lines) + "\n"


def summary_document(result: CalibrationResult, words: Verdict, figure: str) -> dict[str, Any]:
    """``summary.json``: what the report's calibration section shows."""
    request, posterior = result.request, result.posterior
    target = request.target_object()
    rows = []
    for c, y, s, i in zip(target.conditions, target.values, target.sds, range(len(target.values))):
        row = {"condition": c.key, "target": y, "target_sd": s}
        if posterior is not None:
            row.update({"calibrated": float(posterior.prediction[i]), "calibrated_sd": float(posterior.prediction_sd[i]),
                        "best": float(posterior.best_prediction[i]), "residual": float(posterior.best_prediction[i] - y)})
        rows.append(row)
    batches = result.batches.to_dict("records")
    return {"target": target.source, "quantity": target.quantity, "scene": target.scene, "model": request.model,
            "parameters": [{"name": r.name, "low": r.low, "high": r.high} for r in request.ranges],
            "seeds": request.seeds, "batch_size": request.batch_size, "budget_core_hours": request.budget_core_hours,
            "spent_core_hours": result.spent_core_hours, "stop_reason": result.stop_reason,
            "reproduced": words.reproduced, "headline": words.headline, "lines": list(words.lines),
            "trend": words.trend, "residual_rms": words.residual_rms, "conditions": rows,
            "posterior": posterior.as_dict() if posterior is not None else None, "batches": batches,
            "figure": figure}


def _plain(value: Any) -> Any:
    """JSON-ready: NaN and infinities as null, numpy scalars as Python's."""
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def write_outputs(result: CalibrationResult, figure_paths: list[Any], words: Verdict | None = None) -> Verdict:
    """posterior.json, fragment.toml and summary.json (the figure is drawn by :mod:`studies.calibration_figure`)."""
    words = words or verdict(result)
    paths = result.paths
    atomic.write_json(paths.posterior, _plain(result.posterior.as_dict()) if result.posterior is not None else {})
    atomic.write_text(paths.fragment, fragment(result, words))
    figure = f"{paths.root.name}/{figure_paths[0].name}" if figure_paths else ""
    atomic.write_json(paths.summary, _plain(summary_document(result, words, figure)))
    return words


def format_result(result: CalibrationResult, words: Verdict) -> str:
    """The calibration in a few lines, for the terminal."""
    out = [words.headline, *(f"  {line}" for line in words.lines)]
    if words.trend:
        out.append(f"  trend: {words.trend}")
    out.append(f"  stopped: {result.stop_reason}")
    out.append(f"  {len(result.batches)} batches, {result.spent_core_hours:.3g} core-hours of "
               f"{result.request.budget_core_hours:g}; per batch: "
               + ", ".join(f"{h:.3g}" for h in result.batches["core_hours"]))
    return "\n".join(out)


__all__ = ["Verdict", "format_result", "fragment", "summary_document", "verdict", "write_outputs"]
