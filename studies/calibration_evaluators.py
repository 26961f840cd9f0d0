"""What one evaluation of a calibration is: the target's observables at a set of parameters, seed by seed.

Two models:

``dem`` (:class:`DemEvaluator`)
    LIGGGHTS, in the scene of the target's quantity (the tribometer for a ``mu(H, I)`` law, the droplet for
    ``mu_eff``). A batch is planned into the calibration's folder as ``[[points]]`` of its spec (each point
    the parameters with one target condition: ``a``, ``f`` and the layer), crossed with a grid of seeds, so that
    every run is an ordinary run folder: ``campaign status``, ``postprocess`` and the report work on it, a done
    run is never run again, and a run done for an earlier batch with the same id is reused. A run done in
    another campaign (``--reuse DIR``) with the same run id is copied in before anything runs. The batch runs
    here or through a backend (:func:`studies.waiting.run_and_wait`), then ``postprocess`` reads it.
``continuum`` (:class:`ContinuumEvaluator`)
    the zero-cost rung: the paper's laws with the parameters ``mu_inf``, ``mu_0``, ``n_grains``, ``mu_p_peak``,
    ``mu_p_curvature`` (the others at the paper's values). A friction condition is the law at ``(I, H)``; a
    spreading condition is the continuum model of Eq. (5) released from the spec's box with that law, its
    ``W^3`` slope inverted to ``mu_eff`` as the DEM's is. Seeds differ only by the noise ``noise_sd`` draws
    (deterministic in the seed, the condition and the parameters). It tests the loop; it is never the answer.
"""
from __future__ import annotations

import hashlib
import math
import shutil
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pandas as pd

from campaign.errors import RunError, SpecError
from campaign.layout import CampaignLayout
from campaign.planning.parameters import BY_KEY
from campaign.planning.plan import PlanSummary, make_run_id, plan_spec, survey
from campaign.planning.spec import Spec, parse_spec
from campaign.running.recovery import read_state
from campaign.running.state import DONE, FAILED, RETAKEN_CAUSES
from physics.frictionlaws import (MU_0, MU_P_CURVATURE, MU_P_PEAK, MU_P_PEAK_INERTIAL_NUMBER, N_GRAINS,
                                  deep_layer_friction, height_friction)
from physics.theory import inertial_number, mu_from_slope
from studies.calibration_target import FRICTION, OBSERVABLES, Condition, Target, usable

Say = Callable[[str], None]
DEM, CONTINUUM = "dem", "continuum"
MODELS = (DEM, CONTINUUM)


class BatchInterrupted(RunError):
    """A batch's runs were stopped before they ended (a signal, a lost job): nothing of the batch is recorded."""


@dataclass(frozen=True)
class RunResult:
    """One seed of one condition of one evaluated point."""

    point: int
    condition: int
    seed: int
    value: float
    state: str
    run_id: str = ""
    note: str = ""
    #: CPU seconds this calibration spent on it (0 for a run done before: an earlier batch's, or reused)
    core_s: float = 0.0
    #: where a run done before came from: ``"batch"`` (this calibration's folder), a campaign folder, or ""
    reused_from: str = ""


class Evaluator(Protocol):
    model: str

    def estimate_core_hours(self, points: Sequence[Mapping[str, float]]) -> float:
        """What evaluating ``points`` would cost (core-hours), before anything runs."""

    def evaluate(self, points: Sequence[Mapping[str, float]],
                 earlier: Sequence[Mapping[str, float]]) -> list[RunResult]:
        """Every seed of every condition at each of ``points`` (``earlier``: every point of earlier batches)."""


# --- the continuum rung ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class LawParameter:
    name: str
    low: float
    high: float
    default: float
    meaning: str


#: the continuum rung's parameters: the paper's laws (Eqs. (9)-(10), mu_P(I))
LAW_PARAMETERS = {p.name: p for p in (
    LawParameter("mu_inf", 0.05, 2.0, math.nan, "deep-layer friction of Eq. (9), one for every driving point "
                 "(unset: mu_P(I))"),
    LawParameter("mu_0", 0.05, 2.0, MU_0, "friction of a vanishingly thin layer, Eq. (9)"),
    LawParameter("n_grains", 0.5, 100.0, N_GRAINS, "grain diameters over which mu reaches mu_inf, Eq. (9)"),
    LawParameter("mu_p_peak", 0.05, 2.0, MU_P_PEAK, "the peak of mu_P(I)"),
    LawParameter("mu_p_curvature", 0.0, 2.0, MU_P_CURVATURE, "the curvature of mu_P(I)"),
)}


@dataclass
class ContinuumEvaluator:
    """The zero-cost rung (see the module docstring)."""

    target: Target
    spec: Spec
    seeds: tuple[int, ...]
    noise_sd: float = 0.0
    model: str = CONTINUUM
    #: evaluations so far (tests count them)
    calls: int = field(default=0, repr=False)

    def estimate_core_hours(self, points: Sequence[Mapping[str, float]]) -> float:
        return 0.0

    def _value(self, theta: Mapping[str, float], condition: Condition) -> float:
        d = float(self.spec.fixed.get("grain_diameter_um", 300.0)) * 1e-6
        a, f = condition.amplitude_mm * 1e-3, condition.frequency_hz
        mu_0 = theta.get("mu_0", MU_0)
        n = theta.get("n_grains", N_GRAINS)
        if "mu_inf" in theta:
            mu_inf = theta["mu_inf"]
        else:
            mu_inf = float(deep_layer_friction(inertial_number(a, f, d), theta.get("mu_p_peak", MU_P_PEAK),
                                               theta.get("mu_p_curvature", MU_P_CURVATURE),
                                               MU_P_PEAK_INERTIAL_NUMBER))
        if condition.quantity == FRICTION:
            return float(height_friction(condition.layer * d, mu_inf, mu_0, n, d))
        from campaign.planning.predict import predict_box_release
        from physics.continuum import box_release_transient_s
        from physics.frictionlaws import ExponentialHeightFriction
        section, box = condition.layer * 1e-6, float(self.spec.fixed["box_width_mm"]) * 1e-3
        shake = float(self.spec.fixed["shake_s"])
        law = ExponentialHeightFriction(mu_inf, mu_0, n, d)
        model = predict_box_release(a, f, section, box, shake, friction=law, cells_across_box=32, frames=81)
        start = box_release_transient_s(a, f, section, box, mu_inf)
        if not math.isfinite(start) or start >= 0.8 * shake:
            start = 0.5 * shake
        return float(mu_from_slope(model.w3_slope_m3_s(start_s=start), section, f, a))

    def _noise(self, theta: Mapping[str, float], condition: Condition, seed: int) -> float:
        if not self.noise_sd:
            return 0.0
        words = repr((sorted(theta.items()), condition.key, seed)).encode()
        rng = np.random.default_rng(int.from_bytes(hashlib.sha256(words).digest()[:8], "little"))
        return float(rng.normal(0.0, self.noise_sd))

    def evaluate(self, points: Sequence[Mapping[str, float]],
                 earlier: Sequence[Mapping[str, float]]) -> list[RunResult]:
        results = []
        for i, theta in enumerate(points):
            for c, condition in enumerate(self.target.conditions):
                start = time.process_time()
                value = self._value(theta, condition)
                spent = time.process_time() - start
                self.calls += 1
                for seed in self.seeds:
                    results.append(RunResult(i, c, seed, value + self._noise(theta, condition, seed), DONE,
                                             core_s=spent / len(self.seeds)))
        return results


# --- LIGGGHTS --------------------------------------------------------------------------------------------------

#: the runs.csv columns a failed or unusable run's note is taken from
NOTE_COLUMNS = ("flag", "reason")


@dataclass
class DemEvaluator:
    """LIGGGHTS runs in the target's scene, planned into ``out`` (see the module docstring)."""

    target: Target
    base: dict[str, Any]
    seeds: tuple[int, ...]
    out: Path
    reuse: tuple[Path, ...] = ()
    run: Callable[[CampaignLayout, list[str]], Mapping[str, str]] | None = None
    process: Callable[[Path], pd.DataFrame] | None = None
    say: Say = print
    yes: bool = False
    model: str = DEM

    def document(self, points: Sequence[Mapping[str, float]]) -> dict[str, Any]:
        """The spec of ``points`` (each crossed with every target condition, then with the seeds)."""
        unique = list({tuple(sorted(p.items())): dict(p) for p in points}.values())
        return {**self.base, "points": [{**theta, **c.spec_keys()} for theta in unique
                                        for c in self.target.conditions],
                "grid": {"seed": list(self.seeds)}}

    def spec(self, points: Sequence[Mapping[str, float]]) -> Spec:
        return parse_spec(self.document(points), source="the calibration's batch")

    def run_ids(self, points: Sequence[Mapping[str, float]]) -> dict[tuple[int, int, int], str]:
        """(point, condition, seed) -> the run id the planner gives it."""
        ids = {}
        for i, theta in enumerate(points):
            one = self.spec([theta])
            for c, params in zip(range(len(self.target.conditions)), _chunks(list(one.runs()), len(self.seeds))):
                for seed, run in zip(self.seeds, params):
                    ids[(i, c, seed)] = make_run_id(run, one.id_keys(run))
        return ids

    def estimate_core_hours(self, points: Sequence[Mapping[str, float]]) -> float:
        """The planner's estimate for the runs of ``points`` not done yet (the measured throughput curve scaled to
        this folder's runs)."""
        from campaign.planning.throughput import planning_curve
        summary = PlanSummary(out_dir=self.out, runs=[])
        layout = CampaignLayout(self.out)
        run_ids = survey(self.spec(points), summary, planning_curve(layout, None), layout)
        left = [r for r in run_ids if not (layout.run(r).state.is_file() and read_state(layout.run(r)).state == DONE)]
        return summary.totals.core_hours * len(left) / max(len(run_ids), 1)

    def _reuse(self, layout: CampaignLayout, run_ids: Sequence[str]) -> dict[str, str]:
        """Copy in the runs another campaign finished under the same id; run id -> the folder it came from."""
        copied = {}
        for run_id in run_ids:
            if (layout.run(run_id).state.is_file() and read_state(layout.run(run_id)).state == DONE):
                continue
            for source in self.reuse:
                other = CampaignLayout(source).run(run_id)
                if other.root.is_dir() and read_state(other).state == DONE:
                    if layout.run(run_id).root.exists():
                        shutil.rmtree(layout.run(run_id).root)
                    shutil.copytree(other.root, layout.run(run_id).root, symlinks=True)
                    copied[run_id] = str(source)
                    break
        return copied

    def evaluate(self, points: Sequence[Mapping[str, float]],
                 earlier: Sequence[Mapping[str, float]]) -> list[RunResult]:
        layout = CampaignLayout(self.out)
        ids = self.run_ids(points)
        # a run done before this call is an earlier batch's (reused, nothing spent now) only when an earlier batch
        # planned it; otherwise it is this batch's own, done before a kill, and its CPU is this batch's
        earlier_ids = set(self.run_ids(list(earlier)).values()) if earlier else set()
        before = {run_id for run_id in set(ids.values()) & earlier_ids
                  if layout.run(run_id).state.is_file() and read_state(layout.run(run_id)).state == DONE}
        copied = self._reuse(layout, sorted(set(ids.values())))
        if copied:
            self.say(f"reused {len(copied)} run(s) done in another campaign: "
                     + ", ".join(sorted(set(copied.values()))))
        plan_spec(self.spec(list(earlier) + list(points)), self.out, yes=self.yes, source="the calibration's batch")
        wanted = sorted(set(ids.values()))
        states = dict(self.run(layout, wanted)) if self.run is not None else {}
        unfinished = {run_id: read_state(layout.run(run_id)) for run_id in wanted}
        unfinished = {run_id: s for run_id, s in unfinished.items()
                      if s.state not in (DONE, FAILED) or (s.state == FAILED and s.cause in RETAKEN_CAUSES)}
        if unfinished:
            shown = ", ".join(f"{run_id} ({s.state}{': ' + s.cause if s.cause else ''})"
                              for run_id, s in list(unfinished.items())[:3])
            raise BatchInterrupted(f"{len(unfinished)} run(s) of the batch did not finish ({shown}); nothing of the "
                                   f"batch is recorded: run the same command again to resume it (its done runs are "
                                   f"kept)")
        table = self.process(self.out) if self.process is not None else pd.DataFrame()
        rows = {str(r["run_id"]): r for r in table.to_dict("records")} if len(table) else {}
        observable = OBSERVABLES[self.target.quantity]
        results = []
        for (i, c, seed), run_id in ids.items():
            state = read_state(layout.run(run_id))
            row = rows.get(run_id, {})
            value = float(row.get(observable.value_column, math.nan)) if row else math.nan
            good = state.state == DONE and bool(row) and usable(row, observable)
            note = "; ".join(str(row[k]) for k in NOTE_COLUMNS if k in row and isinstance(row[k], str)) if row \
                else (state.reason or states.get(run_id, state.state))
            fresh = run_id not in before and run_id not in copied
            results.append(RunResult(i, c, seed, value if good else math.nan, state.state, run_id, note,
                                     core_s=float(state.cpu_s or state.core_s or 0.0) if fresh else 0.0,
                                     reused_from=copied.get(run_id, "" if fresh else "batch")))
        return results


def _chunks(items: list[Any], size: int) -> list[list[Any]]:
    return [items[k:k + size] for k in range(0, len(items), size)]


#: per scene, the keys that set how mu is measured rather than the grains' contact: a calibration holds them at the
#: spec's values (the tilt of the linear response, the box's length, the settling and shaking periods)
MEASURING_KNOBS = {"tribometer": ("tilt", "tribometer_length_d", "tribometer_settle_periods",
                                  "tribometer_shake_periods")}


def check_parameter(name: str, low: float, high: float, model: str, scene: str) -> None:
    """Refuse a parameter the model cannot vary, or a range outside the key's allowed range."""
    if model == CONTINUUM:
        if name not in LAW_PARAMETERS:
            raise SpecError(f"--param {name}: the continuum rung varies the paper's law, not contact parameters: "
                            f"give one of {', '.join(LAW_PARAMETERS)}, or --model dem")
        p = LAW_PARAMETERS[name]
        if not (p.low <= low < high <= p.high):
            raise SpecError(f"--param {name}={low:g}:{high:g} is outside the allowed range {p.low:g} <= {name} <= "
                            f"{p.high:g} ({p.meaning}); give a range inside it, low below high")
        return
    if name not in BY_KEY:
        from campaign.errors import did_you_mean
        near = did_you_mean(name, list(BY_KEY))
        raise SpecError(f"--param {name}: unknown spec key{f'; did you mean {near!r}?' if near else ''} (every "
                        f"key is in the README's spec table)")
    param = BY_KEY[name]
    if param.kind is str or not param.in_run_id or name == "seed":
        what = ("a choice of words" if param.kind is str else "the replicate number" if name == "seed"
                else "a cost-model figure that changes no run")
        raise SpecError(f"--param {name}: {what}, not a numeric key of the scene; give a numeric spec key with a "
                        f"range LO:HI")
    if name in ("amplitude_mm", "frequency_hz", "section_mm2", "layer_height_d"):
        raise SpecError(f"--param {name}: the target's conditions set {name}; calibrate contact parameters")
    if param.scenes is not None and scene not in param.scenes:
        raise SpecError(f"--param {name}: a key of the {', '.join(param.scenes)} scene, which changes no run of the "
                        f"spec's scene ({scene}); calibrate a key of the {scene} scene, e.g. rolling_friction")
    if name in MEASURING_KNOBS.get(scene, ()):
        raise SpecError(f"--param {name}: a measuring knob of the {scene} scene (how mu is measured, not what the "
                        f"grains are: {', '.join(MEASURING_KNOBS[scene])}), which a calibration holds at the spec's "
                        f"value ({name} = {param.default!r} unless the spec sets it); set it in the spec, and "
                        f"calibrate a contact parameter, e.g. rolling_friction or tray_friction")
    from campaign.planning.spec import check_value
    for value, word in ((low, "LO"), (high, "HI")):
        try:
            check_value(param, value, f"--param {name} {word}")
        except SpecError as exc:
            raise SpecError(f"{exc}; give --param {name}=LO:HI inside {param.range_text()}") from None
    if not low < high:
        raise SpecError(f"--param {name}={low:g}:{high:g}: LO must be below HI (a range to search, in "
                        f"{param.unit or 'its units'})")


__all__ = ["BatchInterrupted", "CONTINUUM", "ContinuumEvaluator", "DEM", "DemEvaluator", "Evaluator", "LAW_PARAMETERS", "MEASURING_KNOBS", "MODELS",
           "RunResult", "check_parameter"]
