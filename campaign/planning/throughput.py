"""Measured throughput, for the cost model: particle-steps per core-second over the done runs.

``throughput.json`` (written by :func:`write_throughput` after runs finish)::

    particle_steps_per_core_s   median over the done runs (start-up included: the same meaning as the
                                planner's est_core_seconds = n_particles * n_steps / throughput)
    mean, std, rel_spread, min, max, count
    by_ranks                    {"1": {"median": ..., "count": ...}, "2": ...} (MPI efficiency differs)
    runs                        run ids measured
    host, updated_at

The planner reads :func:`measured_throughput` to re-estimate ``est_core_seconds``; without a
measurement it keeps the spec's ``throughput_particle_steps_per_core_s``.
"""
from __future__ import annotations

import json
import statistics
from typing import Any

from campaign import atomic
from campaign.errors import CampaignError
from campaign.layout import CampaignLayout
from campaign.running.state import DONE
from campaign.running.hosts import hostname, utc_now
from campaign.running.recovery import read_state


def throughputs(layout: CampaignLayout) -> dict[str, tuple[float, int]]:
    """run id -> (particle-steps per core-second, ranks) of every done run of the plan that measured it."""
    measured: dict[str, tuple[float, int]] = {}
    for run_id in layout.run_ids():
        try:
            state = read_state(layout.run(run_id))
        except CampaignError:
            continue
        if state.state == DONE and state.particle_steps_per_core_s:
            measured[run_id] = (float(state.particle_steps_per_core_s), int(state.ranks or 1))
    return measured


def summarize(values: list[float]) -> dict[str, float | int]:
    """Median, mean, standard deviation (0 for one value), relative spread, extremes and count."""
    mean = statistics.fmean(values)
    std = statistics.stdev(values) if len(values) > 1 else 0.0
    return {"median": statistics.median(values), "mean": mean, "std": std,
            "rel_spread": std / mean if mean else 0.0, "min": min(values), "max": max(values),
            "count": len(values)}


def throughput_record(layout: CampaignLayout) -> dict[str, Any] | None:
    """The throughput record of the done runs now, or ``None`` when no run is done."""
    measured = throughputs(layout)
    if not measured:
        return None
    overall = summarize([value for value, _ranks in measured.values()])
    by_ranks: dict[str, dict[str, float | int]] = {}
    for ranks in sorted({r for _v, r in measured.values()}):
        part = summarize([v for v, r in measured.values() if r == ranks])
        by_ranks[str(ranks)] = {"median": part["median"], "count": part["count"]}
    record: dict[str, Any] = {"particle_steps_per_core_s": overall.pop("median"), **overall,
                              "by_ranks": by_ranks, "runs": sorted(measured), "host": hostname(),
                              "updated_at": utc_now()}
    return record


def write_throughput(layout: CampaignLayout) -> dict[str, Any] | None:
    """Write ``throughput.json`` from the done runs (atomically); nothing when no run is done."""
    record = throughput_record(layout)
    if record is not None:
        atomic.write_json(layout.throughput, record)
    return record


def measured_throughput(layout: CampaignLayout) -> float | None:
    """Particle-steps per core-second measured in this campaign (throughput.json, else the done runs), or None."""
    try:
        record = json.loads(layout.throughput.read_text(encoding="utf-8"))
        value = record.get("particle_steps_per_core_s")
        if value:
            return float(value)
    except (FileNotFoundError, json.JSONDecodeError, TypeError, ValueError, AttributeError):
        pass
    try:
        record = throughput_record(layout)
    except CampaignError:
        return None
    return None if record is None else float(record["particle_steps_per_core_s"])
