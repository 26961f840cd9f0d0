"""Analysing a ladder's campaign folder: postprocess, the continuum rung, ``ladder.csv`` and the chart.

Which run belongs to which rung is read from the runs themselves: a run whose parameters (run.json)
equal the spec's on every ``[ladder]`` key is of the base rung; any other differs in exactly one
ladder key, its rung's. Analysis rungs re-analyse the base rung's runs with one postprocess option
changed (``results/variants/<options>/``); the continuum rung is computed here, at the point, with
the friction the request gives it.
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import pandas as pd

from campaign import atomic
from campaign.errors import CampaignError, SpecError
from campaign.layout import CampaignLayout
from campaign.planning.parameters import BY_KEY, PRESETS
from campaign.planning.predict import predict_run
from campaign.planning.spec import Spec, load_spec
from campaign.running.state import DONE, FAILED
from campaign.running.verdict import NOT_AT_REST
from physics.grains import BIN_WIDTH_DIAMETERS
from physics.theory import mu_from_slope
from studies.ladder_chart import plot_ladder
from postprocess.pipeline import process_campaign
from postprocess.run_reads import RunReads
from postprocess.spreading import TRANSIENT_TOLERANCE
from studies.knobs import ANALYSIS, CONTINUUM, DEM, DEM_MODEL, KNOBS, MODEL, MODEL_KNOB
from studies.ladder import LadderRequest, read_request
from studies.rungs import RungResult, knob_rows, ladder_table, point_statistics

Progress = Callable[[str], None]
#: the value of each analysis knob that the default results are made with
ANALYSIS_DEFAULTS: dict[str, float] = {"bin_width_d": BIN_WIDTH_DIAMETERS, "transient_tolerance": TRANSIENT_TOLERANCE,
                                       "fit_window": 1.0}


@dataclass
class LadderResult:
    """What :func:`analyse_ladder` made: the table, where it went, and the chart."""

    table: pd.DataFrame
    table_path: Any
    chart_paths: list[Any]


def rung_run_ids(reads: RunReads, spec: Spec) -> dict[tuple[str, Any] | None, list[str]]:
    """Run ids by rung: ``None`` for the base rung, ``(key, value)`` for a DEM rung (manifest order)."""
    rungs: dict[tuple[str, Any] | None, list[str]] = {None: []}
    for run_id in reads.layout.run_ids():
        params = reads.record(run_id).spec_parameters
        changed = [k for k in spec.ladder if params.get(k) != spec.fixed[k]]
        if len(changed) > 1:
            raise SpecError(f"run {run_id} differs from the ladder's base in {', '.join(changed)}; a rung changes one "
                            f"key: plan the ladder again")
        rungs.setdefault((changed[0], params[changed[0]]) if changed else None, []).append(run_id)
    return rungs


def _cost(reads: RunReads, run_ids: list[str]) -> tuple[float, str]:
    """Mean CPU seconds per run of the finished runs (cpu_s, else core_s), else the planner's estimate."""
    measured, estimated = [], []
    for run_id in run_ids:
        state = reads.state(run_id)
        if state.state in (DONE, FAILED) and (state.cpu_s or state.core_s):
            measured.append(float(state.cpu_s or state.core_s))
        else:
            estimated.append(float(reads.record(run_id).derived.get("est_core_seconds", math.nan)))
    if measured:
        return sum(measured) / len(measured), ""
    return (sum(estimated) / len(estimated), "cost estimated (not run)") if estimated else (math.nan, "")




def _failures(reads: RunReads, run_ids: list[str]) -> tuple[str, int]:
    """How the rung's runs that are not a clean done run ended (``grains_lost:2 not_at_rest:1``), and how many."""
    causes: dict[str, int] = {}
    for run_id in run_ids:
        state = reads.state(run_id)
        if state.state != DONE:
            word = state.cause or state.state
        elif any(NOT_AT_REST in w for w in state.warnings or []):
            word = "not_at_rest"
        else:
            continue
        causes[word] = causes.get(word, 0) + 1
    return " ".join(f"{cause}:{count}" for cause, count in causes.items()), sum(causes.values())


def _measured(knob: str, value: Any, kind: str, run_ids: list[str], points: pd.DataFrame, runs: pd.DataFrame,
              cost_s: float, note: str, failures: tuple[str, int]) -> RungResult:
    stats = point_statistics(points, run_ids) or {}
    mine = runs[runs["run_id"].isin(run_ids)] if "run_id" in runs else runs.iloc[0:0]
    mu_by_run = {str(r): float(m) for r, m in zip(mine["run_id"], mine["mu_eff"])} if len(mine) else {}
    flags = " ".join(x for x in (str(stats.get("flags", "") or ""), failures[0]) if x)
    return RungResult(knob=knob, value=value, kind=kind, replicates=int(stats.get("n", 0) or 0), runs=len(run_ids),
                      core_s=cost_s, w3_slope_m3_s=float(stats.get("w3_slope_mean", math.nan)),
                      mu_eff=float(stats.get("mu_eff_mean", math.nan)), mu_eff_sd=float(stats.get("mu_eff_sd", math.nan)),
                      mu_by_run=mu_by_run, flags=flags, note=note, troubled=failures[1])


def _read_csv(path: Any) -> pd.DataFrame:
    try:
        return pd.read_csv(path)
    except (FileNotFoundError, pd.errors.EmptyDataError):
        return pd.DataFrame()


def _continuum(reads: RunReads, base_ids: list[str], request: LadderRequest) -> RungResult:
    """The continuum model at the point, with the request's friction, through the same inversion as the DEM."""
    si = reads.record(base_ids[0]).parameters
    started = time.process_time()
    prediction = predict_run(base_ids[0], si, mu=request.mu_continuum)
    cost = time.process_time() - started
    slope = prediction.w3_slope_m3_s
    mu = float(mu_from_slope(slope, si.section_m2, si.frequency_hz, si.amplitude_m))
    return RungResult(knob=MODEL_KNOB, value=CONTINUUM, kind=MODEL, replicates=1, runs=0, core_s=cost,
                      w3_slope_m3_s=slope, mu_eff=mu, mu_eff_sd=0.0,
                      note=f"assumes mu = {request.mu_continuum:g}: it cannot measure the friction it is given")


def _ordered(values: list[Any]) -> list[Any]:
    return sorted(values, key=lambda v: (isinstance(v, str), v))


def analyse_ladder(layout: CampaignLayout, progress: Progress | None = None, tolerance: float | None = None,
                   ) -> LadderResult:
    """Postprocess the ladder's runs, measure every rung, write ``ladder.csv`` and the chart (see the module).

    Each run's run.json and state are read once (:class:`postprocess.run_reads.RunReads`), however many rungs
    and postprocess options ask for them.
    """
    layout = layout.require()
    request = read_request(layout)
    tolerance = request.tolerance if tolerance is None else tolerance
    spec = load_spec(layout.spec)
    reads = RunReads(layout)
    by_rung = rung_run_ids(reads, spec)
    base_ids = by_rung[None]
    if not base_ids:
        raise SpecError(f"{layout.root}: no run of the ladder's base rung is planned; plan the ladder again")
    process_campaign(layout.root, progress=progress, reads=reads)
    points, runs = _read_csv(layout.points_table_for(None)), _read_csv(layout.results_table)
    base_cost, base_note = _cost(reads, base_ids)
    base = _measured(MODEL_KNOB, DEM_MODEL, DEM, base_ids, points, runs, base_cost, base_note,
                     _failures(reads, base_ids))
    rows: list[dict[str, Any]] = []
    for knob, values in spec.ladder.items():
        rungs = []
        for value in _ordered([spec.fixed[knob], *values]):
            ids = base_ids if value == spec.fixed[knob] else by_rung.get((knob, value), [])
            cost, note = _cost(reads, ids)
            rungs.append(_measured(knob, value, DEM, ids, points, runs, cost, note, _failures(reads, ids)))
        rows += knob_rows(rungs, KNOBS[knob].fidelity_order([r.value for r in rungs]), tolerance)
    for knob, values in request.analysis_knobs.items():
        rungs = []
        for value in _ordered(list({ANALYSIS_DEFAULTS[knob], *values})):
            options = {} if value == ANALYSIS_DEFAULTS[knob] else {knob: value}
            result = process_campaign(layout.root, progress=progress, run_ids=base_ids, reads=reads, **options) \
                if options else None
            variant = result.variant if result is not None else None
            # the cost is the base rung's DEM runs: analysing one again costs about 1% of a run (bench/ratios.py,
            # ratio 3), and a cached analysis nothing, so that running the ladder again gives the same table
            rungs.append(_measured(knob, value, ANALYSIS, base_ids, _read_csv(layout.points_table_for(variant)),
                                   _read_csv(layout.results_table_for(variant)), base_cost, base_note,
                                   _failures(reads, base_ids)))
        rows += knob_rows(rungs, KNOBS[knob].fidelity_order([r.value for r in rungs]), tolerance)
    if spec.fixed.get("scene", "droplet") != "tribometer":  # the continuum model has no drift: no tribometer rung
        continuum = _continuum(reads, base_ids, request)
        rows += knob_rows([continuum, base], KNOBS[MODEL_KNOB].fidelity_order([CONTINUUM, DEM_MODEL]), tolerance)
    table = ladder_table(rows)
    atomic.write_text(layout.ladder_table, table.to_csv(index=False, float_format="%.6g"))
    charts = plot_ladder(table, layout.ladder_chart(""), tolerance=tolerance, title=_title(request, spec),
                         defaults=preset_defaults(spec.preset, [*spec.ladder, *request.analysis_knobs]))
    return LadderResult(table, layout.ladder_table, charts)


def preset_defaults(preset: str, knobs: list[str]) -> dict[str, object]:
    """Knob -> the value ``preset`` gives it now (spec keys), or postprocess's default (analysis knobs); the model
    knob's is the DEM."""
    values: dict[str, object] = {MODEL_KNOB: DEM_MODEL}
    for knob in knobs:
        values[knob] = ANALYSIS_DEFAULTS[knob] if knob in ANALYSIS_DEFAULTS else \
            PRESETS[preset].get(knob, BY_KEY[knob].default)
    return values


def _title(request: LadderRequest, spec: Spec) -> str:
    a, f, s = request.point
    layer = f"tribometer, H = {s:g} d" if request.scene == "tribometer" else f"S = {s:g} mm$^2$"
    return (f"a = {a:g} mm, f = {f:g} Hz, {layer} ({spec.preset} scene), {request.replicates} seed "
            f"replicates per rung")


def format_ladder(table: pd.DataFrame) -> str:
    """The table as aligned text (what ``campaign ladder`` prints)."""
    lines = [f"{'knob':<28} {'value':>10} {'n':>3} {'core_s':>9} {'mu_eff':>7} {'sd':>6} {'error':>7} "
             f"{'rel':>6}  sig chosen flags"]
    for _, row in table.iterrows():
        value = row["value"] if isinstance(row["value"], str) else f"{row['value']:g}"
        lines.append(f"{row['knob']:<28} {value:>10} {int(row['replicates']):>3} {row['core_s']:>9.3g} "
                     f"{row['mu_eff']:>7.3f} {row['mu_eff_sd']:>6.3f} {row['mu_error']:>+7.3f} "
                     f"{row['relative_error']:>+6.1%}  {'yes' if row['significant'] else 'no ':<3} "
                     f"{'*' if row['chosen'] else ' ':<6} {row['flags'] or ''}"
                     + (" (reference)" if row["faithful"] else ""))
    return "\n".join(lines)


__all__ = ["ANALYSIS_DEFAULTS", "CampaignError", "LadderResult", "analyse_ladder", "format_ladder", "rung_run_ids"]
