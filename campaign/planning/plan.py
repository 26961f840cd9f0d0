"""``campaign plan``: expand a spec into runs, render their decks, write the manifest. Idempotent.

Two passes over the grid, one run at a time, so that a grid of a million runs plans in the memory of
its run ids (about 600 bytes a run), not of its decks: the first builds every run's scene, which
validates it and adds up its cost, files and bytes (:mod:`campaign.planning.estimate`; above the limits
there, nothing is written without ``--yes``); only then does the second render and write each run,
each file atomically, the manifest streamed into place last. A grid too large for memory is refused
before either pass. Planning the same spec again changes no file. A changed spec keeps unchanged runs
(and their results), adds new ones, and reports runs no longer in the grid without deleting them. A
run that is running, done or damaged keeps its deck and run.json as they were when it ran.
"""
from __future__ import annotations

import csv
import io
import json
import sys
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from campaign import __version__
from campaign.atomic import Replacement, write_if_changed, write_json
from campaign.planning.throughput import ThroughputCurve, planning_curve
from campaign.running.claims import claim_lock
from campaign.planning.estimate import PlanTotals, check_grid_size, check_limits, check_memory, frames_of, size_words
from campaign.layout import BASAL, DRIFT, DUMP_PATTERN, INNER, INNER_DEPTH, TRAY_MESHES, CampaignLayout, deck_sha256
from campaign.errors import LayoutError, SpecError
from campaign.planning.assumed_friction import expected_friction, measured_runs
from campaign.planning.parameters import BY_KEY, PARAMETERS, is_active
from campaign.planning.render import render, templates_sha256
from campaign.planning.scene import Scene, build_scene, study_overrides
from campaign.record import RunParameters
from campaign.shell import liggghts_version
from campaign.planning.spec import Spec, load_spec, parse_spec, run_parameter_hash
from campaign.running.recovery import read_state
from physics.theory import gamma

CORE_COLUMNS = ("run_id", "amplitude_m", "frequency_hz", "section_m2", "gamma", "inertial_number", "n_particles",
                "timestep_s", "n_steps", "est_core_seconds")
FRAME_TEMPLATES = {"tray": "tray.liggghts.j2", "lab": "lab.liggghts.j2"}
#: the deck of a scene other than the droplet's (whose deck is its frame's)
SCENE_TEMPLATES = {"tribometer": "tribometer.liggghts.j2"}
MESH_TEMPLATE = "tray_mesh.stl.j2"
#: runs whose deck and run.json stay as they ran (a damaged one too: its outputs are kept until it is named)
FINISHED_STATES = ("running", "done", "damaged")


@dataclass
class PlannedRun:
    """One run, rendered in memory."""

    run_id: str
    params: dict[str, Any]
    si: RunParameters
    scene: Scene
    deck: str
    #: the lab frame's tray meshes: name (campaign.layout.TRAY_MESHES) -> STL text; empty in the tray frame
    meshes: dict[str, str]
    record: dict[str, Any]


@dataclass
class PlanSummary:
    """What `campaign plan` did: totals of every run, the first runs for the table, and which runs changed."""

    out_dir: Path
    runs: list[PlannedRun]
    totals: PlanTotals = field(default_factory=PlanTotals)
    #: the throughput the estimates assume (particle-steps per CPU second against the grain count)
    throughput: ThroughputCurve | None = None
    new: list[str] = field(default_factory=list)
    updated: list[str] = field(default_factory=list)
    unchanged: list[str] = field(default_factory=list)
    kept_finished: list[str] = field(default_factory=list)
    no_longer_planned: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    #: warnings of runs not kept in :attr:`warnings` (at most :data:`MAX_WARNINGS` are)
    more_warnings: int = 0

    @property
    def total_particles(self) -> int:
        return self.totals.particles

    @property
    def total_core_hours(self) -> float:
        return self.totals.core_hours


#: runs kept whole in the summary (for its table); the others are only counted
SHOWN_RUNS = 30
#: run warnings kept in the summary; the others are only counted
MAX_WARNINGS = 200


def make_run_id(params: dict[str, Any], grid_keys: list[str]) -> str:
    """A readable, stable id: the paper's a, f, S (the tribometer's layer height H instead of S), the replicate, any
    other grid axis that changes the run, and a parameter hash."""
    layer = (f"H{params['layer_height_d']:g}d" if params.get("scene") == "tribometer"
             else f"S{params['section_mm2']:g}mm2")
    parts = [f"a{params['amplitude_mm']:g}mm", f"f{params['frequency_hz']:g}Hz", layer, f"r{params['seed']}"]
    for key in grid_keys:
        if key not in NAMED_KEYS and is_active(BY_KEY[key], params):
            value = params[key]
            parts.append(f"{key}{value:g}" if isinstance(value, (int, float)) else f"{key}-{value}")
    return "_".join(parts) + "_" + run_parameter_hash(params)[:8]


#: the keys every run id names first (a, f, the layer, the replicate)
NAMED_KEYS = ("amplitude_mm", "frequency_hz", "section_mm2", "layer_height_d", "seed")


def _scenes(spec: Spec, throughput: ThroughputCurve | float | None,
            measured: list[Any]) -> Iterator[tuple[str, dict[str, Any], RunParameters, Scene]]:
    """Each run's id, parameters, SI parameters and scene, in grid order (a run id once); the spreading
    warnings assume the friction :func:`campaign.planning.assumed_friction.expected_friction` gives (the spec's
    ``expected_mu``, else the measured mu_eff)."""
    seen: set[str] = set()
    for params in spec.runs():
        run_id = make_run_id(params, spec.id_keys(params))
        if run_id in seen:
            continue  # the same run again: a grid axis of a stage that this run has off
        seen.add(run_id)
        si = RunParameters.from_spec(params)
        friction = expected_friction(si, float(gamma(si.amplitude_m, si.frequency_hz)), measured)
        yield run_id, params, si, build_scene(params, throughput=throughput, friction=friction)


def iter_runs(spec: Spec, *, spec_sha: str, ligg_version: str, throughput: ThroughputCurve | float | None = None,
              layout: CampaignLayout | None = None, measured: list[Any] | None = None) -> Iterator[PlannedRun]:
    """Validate and render the runs one at a time (raises :class:`SpecError` at the first bad one).

    The spreading warnings assume the friction :func:`campaign.planning.assumed_friction.expected_friction` gives:
    the spec's ``expected_mu``, else the campaign's measured ``mu_eff`` (``layout``'s results), else
    the default (``measured``: those runs, when the caller has read them already).
    """
    template_sha = templates_sha256([*FRAME_TEMPLATES.values(), *SCENE_TEMPLATES.values(), MESH_TEMPLATE])
    measured = measured_runs(layout) if measured is None else measured
    for run_id, params, si, scene in _scenes(spec, throughput, measured):
        derived = scene.derived_record()
        context = {"run_id": run_id, "frame": si.frame, "version": __version__, "si": si,
                   "derived": derived, "tray_mesh_files": TRAY_MESHES, "dump_pattern": DUMP_PATTERN,
                   "basal_file": BASAL, "inner_file": INNER, "inner_depth_file": INNER_DEPTH, "drift_file": DRIFT}
        deck = render(SCENE_TEMPLATES.get(si.scene, FRAME_TEMPLATES[si.frame]), context)
        meshes = {name: render(MESH_TEMPLATE, {"name": name, "mesh": scene.tray_meshes_m[name]})
                  for name in TRAY_MESHES} if si.frame == "lab" else {}
        record = {"run_id": run_id, "parameters": params, "si": si.as_si(), "derived": derived,
                  "choices": scene.choices, "warnings": scene.warnings,
                  "provenance": {"spec_sha256": spec_sha, "package_version": __version__,
                                 "template_sha256": template_sha, "liggghts_version": ligg_version,
                                 "deck_sha256": deck_sha256(deck)}}
        overrides = study_overrides(params)
        if overrides:
            record["study_overrides"] = overrides
        yield PlannedRun(run_id, params, si, scene, deck, meshes, record)


def build_runs(spec: Spec, *, spec_sha: str, ligg_version: str, throughput: ThroughputCurve | float | None = None,
               layout: CampaignLayout | None = None) -> list[PlannedRun]:
    """Every run rendered, in memory (for tests and small grids; :func:`plan_campaign` streams)."""
    return list(iter_runs(spec, spec_sha=spec_sha, ligg_version=ligg_version, throughput=throughput, layout=layout))


def survey(spec: Spec, summary: PlanSummary, throughput: ThroughputCurve | float | None = None,
           layout: CampaignLayout | None = None, measured: list[Any] | None = None) -> list[str]:
    """The first pass: every run's scene (which validates it), added up into ``summary.totals``, its warnings
    kept in ``summary``; returns the run ids in grid order. Nothing is rendered or written."""
    run_ids: list[str] = []
    measured = measured_runs(layout) if measured is None else measured
    for run_id, params, _si, scene in _scenes(spec, throughput, measured):
        run_ids.append(run_id)
        summary.totals.add(scene.n_particles, scene.n_steps, scene.est_core_seconds,
                           frames_of(scene.shake_steps, scene.dump_every_steps),
                           len(TRAY_MESHES) if params["frame"] == "lab" else 0)
        for warning in scene.warnings:
            if len(summary.warnings) < MAX_WARNINGS:
                summary.warnings.append(f"{run_id}: {warning}")
            else:
                summary.more_warnings += 1
    return run_ids


def manifest_header() -> list[str]:
    """The manifest's columns: the core columns, then every SI parameter."""
    return list(CORE_COLUMNS) + [p.si_name for p in PARAMETERS if p.si_name not in CORE_COLUMNS]


def manifest_row(run: PlannedRun) -> list[str]:
    """One run's manifest cells (stable text for stable input)."""
    si_block, derived = run.si.as_si(), run.record["derived"]
    row = [run.run_id] + [si_block.get(c, derived.get(c)) for c in CORE_COLUMNS[1:]]
    return [_cell(v) for v in row] + [_cell(si_block[c]) for c in manifest_header()[len(CORE_COLUMNS):]]


def manifest_text(runs: list[PlannedRun]) -> str:
    """The manifest CSV: core columns, then every SI parameter (stable bytes for stable input)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(manifest_header())
    for run in runs:
        writer.writerow(manifest_row(run))
    return buffer.getvalue()


def _cell(value: Any) -> str:
    if value is None:  # an unset key (expected_mu)
        return ""
    return repr(value) if isinstance(value, float) else str(value)


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.samefile(b)
    except OSError:  # one of them does not exist
        return False


def plan_campaign(spec_path: Path, out_dir: Path, *, yes: bool = False) -> PlanSummary:
    """Plan the spec file ``spec_path`` into ``out_dir`` (:func:`plan_spec`)."""
    return plan_spec(load_spec(spec_path), out_dir, yes=yes, spec_path=Path(spec_path))


def plan_spec(spec: Spec | Mapping[str, Any], out_dir: Path, *, yes: bool = False, spec_path: Path | None = None,
              source: str = "the spec") -> PlanSummary:
    """Plan ``spec`` into ``out_dir`` (see the module docstring for what is kept and written).

    ``spec`` is a parsed :class:`~campaign.planning.spec.Spec` or a spec document held in memory (the dict a
    spec file's TOML reads as: top-level keys, ``[grid]``, optionally ``[ladder]``; checked as a file would be,
    its errors naming ``source``). ``spec_path`` is the file it was read from, if any: a plan never writes over
    it. Raises :class:`SpecError` before anything is written for a bad spec, a grid too large for memory, or,
    unless ``yes``, a plan above the limits of :mod:`campaign.planning.estimate` (files, bytes, core-hours; a
    grid whose number of runs alone passes one is refused before any run is built).
    """
    if not isinstance(spec, Spec):
        spec = parse_spec(dict(spec), source=source)
    where = str(spec_path) if spec_path is not None else source
    if Path(out_dir).exists() and not Path(out_dir).is_dir():
        raise SpecError(f"--out {out_dir} is a file, not a campaign folder; choose a folder (it is created if missing)")
    check_memory(spec.n_runs(), where)
    check_grid_size(spec.n_runs(), Path(out_dir), yes, where)
    layout = CampaignLayout(out_dir)
    throughput = planning_curve(layout, spec.fixed.get("throughput_particle_steps_per_core_s"))
    summary = PlanSummary(out_dir=Path(out_dir), runs=[], throughput=throughput)
    measured = measured_runs(layout)  # read once for both passes
    run_ids = survey(spec, summary, throughput, layout, measured)
    check_limits(summary.totals, layout.root, yes)
    try:
        old_ids = set(layout.run_ids()) if layout.manifest.is_file() else set()
    except LayoutError as exc:  # a damaged manifest: the plan about to be written replaces it
        old_ids = set()
        summary.warnings.append(f"the old manifest could not be read ({exc}); it is replaced by this plan")
    # Everything is valid: write; never over the spec being read (`plan X/spec.toml --out X`)
    if spec_path is not None and _same_file(spec_path, layout.spec):
        if layout.spec.read_text(encoding="utf-8") != spec.to_toml():
            summary.warnings.append(f"{layout.spec} is the spec you gave, so it is left as you wrote it (not "
                                    f"replaced by the resolved spec, every default filled in, that a plan writes "
                                    f"there); plan.json records the resolved spec's hash")
    else:
        write_if_changed(layout.spec, spec.to_toml())
    # a runner claims a run only if the manifest holds it, under the claim lock: replaced under it too
    with Replacement(layout.manifest, guard=lambda: claim_lock(layout, what="campaign plan")) as manifest:
        writer = csv.writer(manifest, lineterminator="\n")
        writer.writerow(manifest_header())
        for run in iter_runs(spec, spec_sha=spec.sha256(), ligg_version=liggghts_version(), throughput=throughput,
                             layout=layout, measured=measured):
            _write_run(layout, run, summary)
            writer.writerow(manifest_row(run))
            if len(summary.runs) < SHOWN_RUNS:
                summary.runs.append(run)
    plan_record = {"spec_sha256": spec.sha256(), "package_version": __version__, "run_ids": run_ids,
                   "n_runs": len(run_ids)}
    if not layout.plan.is_file() or json.loads(layout.plan.read_text(encoding="utf-8")) != plan_record:
        write_json(layout.plan, plan_record)
    planned = set(run_ids)
    summary.no_longer_planned = sorted(i for i in old_ids | set(layout.stale_run_ids()) if i not in planned)
    return summary


def _write_run(layout: CampaignLayout, run: PlannedRun, summary: PlanSummary) -> None:
    """Write one run's deck, plate and run.json (unless it is running, done or damaged) and note what changed."""
    paths = layout.run(run.run_id)
    existed = paths.run_json.is_file()
    if existed and read_state(paths).state in FINISHED_STATES:
        if paths.deck.read_text(encoding="utf-8") != run.deck:
            summary.kept_finished.append(run.run_id)
        else:
            summary.unchanged.append(run.run_id)
        return
    record_text = json.dumps(run.record, indent=2, sort_keys=True, allow_nan=False) + "\n"
    changed = write_if_changed(paths.deck, run.deck)
    for name, text in run.meshes.items():
        changed |= write_if_changed(paths.tray_mesh(name), text)
    changed |= write_if_changed(paths.run_json, record_text)
    paths.dumps.mkdir(parents=True, exist_ok=True)
    (summary.new if not existed else summary.updated if changed else summary.unchanged).append(run.run_id)


def print_plan_summary(summary: PlanSummary, out: TextIO | None = None, err: TextIO | None = None,
                       max_rows: int = SHOWN_RUNS) -> None:
    """The plan table: runs, Gamma, I, grains, steps, estimated core-hours; then totals and warnings."""
    out = out or sys.stdout
    err = err or sys.stderr
    header = f"{'run_id':<52} {'Gamma':>6} {'I':>6} {'grains':>8} {'steps':>10} {'core-h':>8}"
    print(header, file=out)
    for run in summary.runs[:max_rows]:
        s = run.scene
        grains = s.n_grains or s.n_particles  # a clump counts once
        print(f"{run.run_id:<52} {s.gamma:6.3f} {s.inertial_number:6.2f} {grains:8d} {s.n_steps:10d} "
              f"{s.est_core_seconds / 3600:8.3f}", file=out)
    totals = summary.totals
    if totals.runs > min(max_rows, len(summary.runs)):
        print(f"... and {totals.runs - min(max_rows, len(summary.runs)):,} more runs (see manifest.csv)", file=out)
    rate = (f" (at {summary.throughput.describe([r.scene.n_particles for r in summary.runs])})"
            if summary.throughput is not None else "")
    print(f"{totals.runs:,} runs, {totals.particles:,} grains, {totals.steps:,} steps, ~{totals.core_hours:.2f} "
          f"core-hours{rate}", file=out)
    print(f"disk: ~{size_words(totals.bytes)} in {totals.files:,} files ({totals.dump_files:,} dump frames, "
          f"{size_words(totals.dump_bytes)})", file=out)
    print(f"new {len(summary.new)}, updated {len(summary.updated)}, unchanged {len(summary.unchanged)}"
          f" -> {summary.out_dir}", file=out)
    if summary.kept_finished:
        print(f"kept {len(summary.kept_finished)} running or finished runs whose deck differs from the current "
              f"templates (their results stay valid for the deck they ran)", file=err)
    if summary.no_longer_planned:
        print(f"{len(summary.no_longer_planned)} run folders are no longer in the grid and were kept: "
              + ", ".join(summary.no_longer_planned[:10]), file=err)
    for warning in summary.warnings:
        print(f"warning: {warning}", file=err)
    if summary.more_warnings:
        print(f"warning: ... and {summary.more_warnings:,} more warnings of runs (each is in its run.json)", file=err)


__all__ = ["BY_KEY", "PlanSummary", "build_runs", "iter_runs", "make_run_id", "manifest_text", "plan_campaign",
           "plan_spec", "print_plan_summary", "survey"]
