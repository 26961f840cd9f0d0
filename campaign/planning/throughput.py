"""LIGGGHTS' throughput, for the cost model: particle-steps per CPU second, against the grain count.

Two sources, the campaign's own first:

* a campaign's done runs: ``throughput.json``, written by :func:`write_throughput` after runs finish, keyed by
  size (the runs' grain counts), in particle-steps per CPU second (``cpu_s`` of the state files: LIGGGHTS' own
  CPU time from ``wait4``, start-up included), beside the state files' wall-clock figure;
* the curve measured on this project's 2-core machine, two runs at once (:data:`MEASURED_CURVE`, the
  table of docs/fidelity/tables/throughput-curve.csv made by :mod:`studies.throughput`): the cost per
  particle-step grows with the grain count (neighbour lists and caches), so one number measured at one size
  misjudges another.

:func:`planning_curve` is what the planner uses: the spec's ``throughput_particle_steps_per_core_s`` when it
sets one (a constant), else the measured curve, scaled at each size to the campaign's own runs of the nearest
measured size (this machine's level, the curve's shape). ``throughput.json``::

    schema                      2
    particle_steps_per_cpu_s    median over the done runs (a run with no cpu_s, recorded before it was, counts
                                with its wall-clock figure)
    by_size                     [{"n_particles": N, "median": ..., "count": ..., "runs": [...]}, ...] (by grains)
    particle_steps_per_core_s   median of the state files' figure (wall time x ranks: slower under load)
    mean, std, rel_spread, min, max, count   of the per-CPU figures
    by_ranks                    {"1": {"median": ..., "count": ...}, ...} (MPI efficiency differs)
    runs, host, updated_at
"""
from __future__ import annotations

import json
import math
import statistics
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from campaign import atomic
from campaign.errors import CampaignError
from campaign.layout import CampaignLayout
from campaign.running.hosts import hostname, utc_now
from campaign.running.recovery import read_state
from campaign.running.state import DONE

__all__ = ["MEASURED_CURVE", "RunThroughput", "ThroughputCurve", "measured_throughput", "planning_curve",
           "summarize", "throughput_record", "throughputs", "write_throughput"]

SCHEMA = 2


@dataclass(frozen=True)
class ThroughputCurve:
    """Particle-steps per CPU second at grain counts: ``points`` (grains, rate), by increasing grains.

    Between points the rate is interpolated linearly in log(grains) and log(rate); beyond the ends it is the
    end's (flat): the cost of a size never measured is not extrapolated from a slope.
    """

    points: tuple[tuple[float, float], ...]
    source: str

    def __post_init__(self) -> None:
        if not self.points or any(n <= 0 or r <= 0 or not math.isfinite(r) for n, r in self.points):
            raise ValueError(f"a throughput curve needs positive grains and rates, not {self.points!r}")
        object.__setattr__(self, "points", tuple(sorted((float(n), float(r)) for n, r in self.points)))

    @classmethod
    def constant(cls, rate: float, source: str) -> "ThroughputCurve":
        return cls(((1.0, float(rate)),), source)

    def at(self, n_particles: float) -> float:
        """The rate at ``n_particles`` grains (particle-steps per CPU second)."""
        points = self.points
        if n_particles <= points[0][0]:
            return points[0][1]
        if n_particles >= points[-1][0]:
            return points[-1][1]
        for (n0, r0), (n1, r1) in zip(points, points[1:]):
            if n0 <= n_particles <= n1:
                w = math.log(n_particles / n0) / math.log(n1 / n0)
                return math.exp((1 - w) * math.log(r0) + w * math.log(r1))
        raise AssertionError("unreachable")

    def scaled_to(self, measured: Mapping[int, float], source: str) -> "ThroughputCurve":
        """This curve's shape at this machine's level: each point multiplied by ``measured / self`` at the measured
        size nearest to it in log(grains)."""
        if not measured:
            return self
        ratios = {n: rate / self.at(n) for n, rate in measured.items()}

        def nearest(n: float) -> float:
            return ratios[min(ratios, key=lambda m: abs(math.log(m / n)))]

        grains = sorted({n for n, _ in self.points} | {float(n) for n in measured})
        return ThroughputCurve(tuple((n, self.at(n) * nearest(n)) for n in grains), source)

    def describe(self, sizes: Sequence[int] = ()) -> str:
        """``4.1e6 particle-steps per CPU second at 891 grains (source)``, for the sizes given."""
        shown = sorted(set(sizes)) or [int(n) for n, _ in self.points]
        if len(shown) > 3:
            shown = [shown[0], shown[-1]]
        words = ", ".join(f"{self.at(n):.3g} at {n:,} grains" for n in shown)
        return f"{words} particle-steps per CPU second ({self.source})"


#: particle-steps per CPU second of the presets' scenes on this project's 2-core machine, two runs at once
#: (``campaign run --jobs 2``: how campaigns run here), by grain count: the table of
#: docs/fidelity/tables/throughput-curve.csv, measured by ``python -m studies.throughput`` on 2026-12-19 while other
#: jobs shared the machine (tests/test_throughput.py checks that the two agree). Its level is a loaded machine's (the
#: production scene ran at 4.0e6 on a quiet one, issue 24); its shape is what the planner takes from it, the level
#: comes from each campaign's own runs (:meth:`ThroughputCurve.scaled_to`)
MEASURED_CURVE = ThroughputCurve(((372, 3.16e6), (891, 2.95e6), (3345, 1.84e6), (10035, 1.44e6)),
                                 "the curve measured on this project's machine, docs/fidelity.md")


@dataclass(frozen=True)
class RunThroughput:
    """One done run's throughput: its grains, MPI ranks, and particle-steps per CPU second and per core second."""

    run_id: str
    n_particles: int
    ranks: int
    per_cpu_s: float | None
    per_core_s: float


def throughputs(layout: CampaignLayout) -> dict[str, RunThroughput]:
    """Every done run of the plan that measured its throughput, by run id."""
    grains = {row["run_id"]: row.get("n_particles") for row in layout.read_manifest()}
    measured: dict[str, RunThroughput] = {}
    for run_id in layout.run_ids():
        try:
            state = read_state(layout.run(run_id))
        except CampaignError:
            continue
        if state.state != DONE or not state.particle_steps_per_core_s:
            continue
        particle_steps = state.particle_steps_per_core_s * (state.core_s or 0.0)
        per_cpu = particle_steps / state.cpu_s if state.cpu_s and particle_steps else None
        try:
            n = int(float(grains.get(run_id) or state.grains_end or 0))
        except ValueError:
            n = int(state.grains_end or 0)
        measured[run_id] = RunThroughput(run_id, n, int(state.ranks or 1), per_cpu,
                                         float(state.particle_steps_per_core_s))
    return measured


def summarize(values: list[float]) -> dict[str, float | int]:
    """Median, mean, standard deviation (0 for one value), relative spread, extremes and count."""
    mean = statistics.fmean(values)
    std = statistics.stdev(values) if len(values) > 1 else 0.0
    return {"median": statistics.median(values), "mean": mean, "std": std,
            "rel_spread": std / mean if mean else 0.0, "min": min(values), "max": max(values),
            "count": len(values)}


def throughput_record(layout: CampaignLayout) -> dict[str, Any] | None:
    """The ``throughput.json`` record of the done runs now, or ``None`` when no run is done."""
    measured = throughputs(layout)
    if not measured:
        return None
    # a run recorded before its CPU time was (no cpu_s) counts with its wall-clock figure, the best it has
    rate = {r: t.per_cpu_s or t.per_core_s for r, t in measured.items()}
    overall = summarize(list(rate.values()))
    by_size = []
    for n in sorted({t.n_particles for t in measured.values()}):
        runs = sorted(r for r, t in measured.items() if t.n_particles == n)
        part = summarize([rate[r] for r in runs])
        by_size.append({"n_particles": n, "median": part["median"], "count": part["count"], "runs": runs})
    by_ranks: dict[str, dict[str, float | int]] = {}
    for ranks in sorted({t.ranks for t in measured.values()}):
        part = summarize([rate[r] for r, t in measured.items() if t.ranks == ranks])
        by_ranks[str(ranks)] = {"median": part["median"], "count": part["count"]}
    return {"schema": SCHEMA, "particle_steps_per_cpu_s": overall.pop("median"), **overall, "by_size": by_size,
            "particle_steps_per_core_s": statistics.median(t.per_core_s for t in measured.values()),
            "by_ranks": by_ranks, "runs": sorted(measured), "host": hostname(), "updated_at": utc_now()}


def write_throughput(layout: CampaignLayout) -> dict[str, Any] | None:
    """Write ``throughput.json`` from the done runs (atomically); nothing when no run is done."""
    record = throughput_record(layout)
    if record is not None:
        atomic.write_json(layout.throughput, record)
    return record


def _record(layout: CampaignLayout) -> dict[str, Any] | None:
    """``throughput.json`` if it holds this schema, else the record of the done runs now (None without any)."""
    try:
        record = json.loads(layout.throughput.read_text(encoding="utf-8"))
        if isinstance(record, dict) and record.get("schema") == SCHEMA:
            return record
    except (FileNotFoundError, json.JSONDecodeError, UnicodeDecodeError):
        pass
    try:
        return throughput_record(layout)
    except CampaignError:
        return None


def measured_throughput(layout: CampaignLayout) -> dict[int, float]:
    """The campaign's measured particle-steps per CPU second by grain count (empty when nothing is measured)."""
    record = _record(layout)
    if not record:
        return {}
    try:
        return {int(s["n_particles"]): float(s["median"]) for s in record.get("by_size", []) if s.get("median")}
    except (TypeError, ValueError, KeyError):
        return {}


def planning_curve(layout: CampaignLayout | None, spec_rate: float | None) -> ThroughputCurve:
    """The curve the planner estimates with: the spec's rate when it sets one, else :data:`MEASURED_CURVE` scaled
    to this campaign's done runs at the nearest measured size."""
    if spec_rate:
        return ThroughputCurve.constant(spec_rate, "throughput_particle_steps_per_core_s in the spec")
    measured = measured_throughput(layout) if layout is not None else {}
    if not measured:
        return MEASURED_CURVE
    sizes = ", ".join(f"{n:,}" for n in sorted(measured))
    return MEASURED_CURVE.scaled_to(measured, f"the measured curve scaled to this campaign's runs of {sizes} "
                                              f"grains, throughput.json")
