"""``campaign plan``: expand a spec into runs, render their decks, write the manifest. Idempotent.

Everything is validated and rendered in memory first; only then is anything written, each file
atomically. Planning the same spec again changes no file. A changed spec keeps unchanged runs (and
their results), adds new ones, and reports runs no longer in the grid without deleting them. A run
that is running or done keeps its deck and run.json as they were when it ran.
"""
from __future__ import annotations

import csv
import io
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from campaign import __version__
from campaign.atomic import write_if_changed, write_json
from campaign.calibrate import measured_throughput
from campaign.layout import DUMP_PATTERN, TRAY_MESHES, CampaignLayout, deck_sha256
from campaign.errors import LayoutError, SpecError
from campaign.friction import expected_friction, measured_runs
from campaign.parameters import BY_KEY, PARAMETERS
from campaign.render import render, templates_sha256
from campaign.scene import Scene, build_scene, study_overrides, to_si
from campaign.shell import liggghts_version
from campaign.spec import Spec, load_spec, run_parameter_hash
from campaign.state import read_state
from physics.theory import gamma

CORE_COLUMNS = ("run_id", "amplitude_m", "frequency_hz", "section_m2", "gamma", "inertial_number", "n_particles",
                "timestep_s", "n_steps", "est_core_seconds")
FRAME_TEMPLATES = {"tray": "tray.liggghts.j2", "lab": "lab.liggghts.j2"}
MESH_TEMPLATE = "tray_mesh.stl.j2"
#: runs whose deck and run.json stay as they ran (a damaged one too: its outputs are kept until it is named)
FINISHED_STATES = ("running", "done", "damaged")


@dataclass
class PlannedRun:
    """One run, rendered in memory."""

    run_id: str
    params: dict[str, Any]
    si: dict[str, Any]
    scene: Scene
    deck: str
    #: the lab frame's tray meshes: name (campaign.layout.TRAY_MESHES) -> STL text; empty in the tray frame
    meshes: dict[str, str]
    record: dict[str, Any]


@dataclass
class PlanSummary:
    """What `campaign plan` did."""

    out_dir: Path
    runs: list[PlannedRun]
    new: list[str] = field(default_factory=list)
    updated: list[str] = field(default_factory=list)
    unchanged: list[str] = field(default_factory=list)
    kept_finished: list[str] = field(default_factory=list)
    no_longer_planned: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def total_particles(self) -> int:
        return sum(r.scene.n_particles for r in self.runs)

    @property
    def total_core_hours(self) -> float:
        return sum(r.scene.est_core_seconds for r in self.runs) / 3600.0


def make_run_id(params: dict[str, Any], grid_keys: list[str]) -> str:
    """A readable, stable id: the paper's a, f, S, the replicate, any other grid axis, and a parameter hash."""
    parts = [f"a{params['amplitude_mm']:g}mm", f"f{params['frequency_hz']:g}Hz", f"S{params['section_mm2']:g}mm2",
             f"r{params['seed']}"]
    for key in grid_keys:
        if key not in ("amplitude_mm", "frequency_hz", "section_mm2", "seed"):
            value = params[key]
            parts.append(f"{key}{value:g}" if isinstance(value, (int, float)) else f"{key}-{value}")
    return "_".join(parts) + "_" + run_parameter_hash(params)[:8]


def build_runs(spec: Spec, *, spec_sha: str, ligg_version: str, throughput: float | None = None,
               layout: CampaignLayout | None = None) -> list[PlannedRun]:
    """Validate and render every run in memory (raises :class:`SpecError` before anything is written).

    The spreading warnings assume the friction :func:`campaign.friction.expected_friction` gives:
    the spec's ``expected_mu``, else the campaign's measured ``mu_eff`` (``layout``'s results), else
    the default.
    """
    runs: list[PlannedRun] = []
    template_sha = templates_sha256(list(FRAME_TEMPLATES.values()) + [MESH_TEMPLATE])
    measured = measured_runs(layout)
    for params in spec.runs():
        si = to_si(params)
        friction = expected_friction(si, float(gamma(si["amplitude_m"], si["frequency_hz"])), measured)
        scene = build_scene(params, throughput=throughput, friction=friction)
        run_id = make_run_id(params, spec.id_keys(params))
        context = {"run_id": run_id, "frame": si["frame"], "version": __version__, "si": si,
                   "derived": scene.derived_record(), "tray_mesh_files": TRAY_MESHES, "dump_pattern": DUMP_PATTERN}
        deck = render(FRAME_TEMPLATES[si["frame"]], context)
        meshes = {name: render(MESH_TEMPLATE, {"name": name, "mesh": scene.tray_meshes_m[name]})
                  for name in TRAY_MESHES} if si["frame"] == "lab" else {}
        record = {"run_id": run_id, "parameters": params, "si": si, "derived": scene.derived_record(),
                  "choices": scene.choices, "warnings": scene.warnings,
                  "provenance": {"spec_sha256": spec_sha, "package_version": __version__,
                                 "template_sha256": template_sha, "liggghts_version": ligg_version,
                                 "deck_sha256": deck_sha256(deck)}}
        overrides = study_overrides(params)
        if overrides:
            record["study_overrides"] = overrides
        runs.append(PlannedRun(run_id, params, si, scene, deck, meshes, record))
    return runs


def manifest_text(runs: list[PlannedRun]) -> str:
    """The manifest CSV: core columns, then every SI parameter (stable bytes for stable input)."""
    extra = [p.si_name for p in PARAMETERS if p.si_name not in CORE_COLUMNS]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(list(CORE_COLUMNS) + extra)
    for run in runs:
        derived = run.record["derived"]
        row = [run.run_id] + [run.si.get(c, derived.get(c)) for c in CORE_COLUMNS[1:]]
        writer.writerow([_cell(v) for v in row] + [_cell(run.si[c]) for c in extra])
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


def plan_campaign(spec_path: Path, out_dir: Path) -> PlanSummary:
    """Plan ``spec_path`` into ``out_dir`` (see the module docstring for what is kept and written)."""
    spec = load_spec(spec_path)
    if Path(out_dir).exists() and not Path(out_dir).is_dir():
        raise SpecError(f"--out {out_dir} is a file, not a campaign folder; choose a folder (it is created if missing)")
    layout = CampaignLayout(out_dir)
    runs = build_runs(spec, spec_sha=spec.sha256(), ligg_version=liggghts_version(),
                      throughput=measured_throughput(layout), layout=layout)
    summary = PlanSummary(out_dir=Path(out_dir), runs=runs)
    try:
        old_ids = set(layout.run_ids()) if layout.manifest.is_file() else set()
    except LayoutError as exc:  # a damaged manifest: the plan about to be written replaces it
        old_ids = set()
        summary.warnings.append(f"the old manifest could not be read ({exc}); it is replaced by this plan")
    for run in runs:
        summary.warnings += [f"{run.run_id}: {w}" for w in run.scene.warnings]
    # Everything is valid: write; never over the spec being read (`plan X/spec.toml --out X`)
    if _same_file(Path(spec_path), layout.spec):
        if layout.spec.read_text(encoding="utf-8") != spec.to_toml():
            summary.warnings.append(f"{layout.spec} is the spec you gave, so it is left as you wrote it (not "
                                    f"replaced by the resolved spec, every default filled in, that a plan writes "
                                    f"there); plan.json records the resolved spec's hash")
    else:
        write_if_changed(layout.spec, spec.to_toml())
    for run in runs:
        paths = layout.run(run.run_id)
        existed = paths.run_json.is_file()
        if existed and read_state(paths).state in FINISHED_STATES:
            if paths.deck.read_text(encoding="utf-8") != run.deck:
                summary.kept_finished.append(run.run_id)
            else:
                summary.unchanged.append(run.run_id)
            continue
        record_text = json.dumps(run.record, indent=2, sort_keys=True, allow_nan=False) + "\n"
        changed = write_if_changed(paths.deck, run.deck)
        for name, text in run.meshes.items():
            changed |= write_if_changed(paths.tray_mesh(name), text)
        changed |= write_if_changed(paths.run_json, record_text)
        paths.dumps.mkdir(parents=True, exist_ok=True)
        (summary.new if not existed else summary.updated if changed else summary.unchanged).append(run.run_id)
    write_if_changed(layout.manifest, manifest_text(runs))
    plan_record = {"spec_sha256": spec.sha256(), "package_version": __version__,
                   "run_ids": [r.run_id for r in runs], "n_runs": len(runs)}
    if not layout.plan.is_file() or json.loads(layout.plan.read_text(encoding="utf-8")) != plan_record:
        write_json(layout.plan, plan_record)
    summary.no_longer_planned = sorted((old_ids | set(layout.stale_run_ids())) - {r.run_id for r in runs})
    return summary


def print_plan_summary(summary: PlanSummary, out: TextIO | None = None, err: TextIO | None = None,
                       max_rows: int = 30) -> None:
    """The plan table: runs, Gamma, I, grains, steps, estimated core-hours; then totals and warnings."""
    out = out or sys.stdout
    err = err or sys.stderr
    header = f"{'run_id':<52} {'Gamma':>6} {'I':>6} {'grains':>8} {'steps':>10} {'core-h':>8}"
    print(header, file=out)
    for run in summary.runs[:max_rows]:
        s = run.scene
        print(f"{run.run_id:<52} {s.gamma:6.3f} {s.inertial_number:6.2f} {s.n_particles:8d} {s.n_steps:10d} "
              f"{s.est_core_seconds / 3600:8.3f}", file=out)
    if len(summary.runs) > max_rows:
        print(f"... and {len(summary.runs) - max_rows} more runs (see manifest.csv)", file=out)
    rate = summary.runs[0].si["throughput_particle_steps_per_core_s"] if summary.runs else 0
    print(f"{len(summary.runs)} runs, {summary.total_particles:,} grains, "
          f"{sum(r.scene.n_steps for r in summary.runs):,} steps, ~{summary.total_core_hours:.2f} core-hours "
          f"(at {rate:.3g} particle-steps per core-second unless calibrated; see calibration.json)", file=out)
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


__all__ = ["BY_KEY", "PlanSummary", "build_runs", "make_run_id", "manifest_text", "plan_campaign",
           "print_plan_summary"]
