"""The ratios that matter, in one run: planning, reading dumps, postprocessing and the continuum model.

    .venv/bin/python bench/ratios.py [--preset demo|smoke] [--runs 10000]

Each ratio sets a cost against a baseline measured here, in this process, a moment before or after
(the machine is shared; absolute times vary from run to run, ratios much less). CPU seconds are used
where the thing measured is CPU-bound (this process: ``time.process_time``; LIGGGHTS: ``wait4`` of
its process, as ``campaign run`` records ``cpu_s``), so that other users' load counts little.

1. **Planning 10,000 runs** (``campaign plan`` of a 10 x 10 x 10 x 10 smoke grid into a temporary
   folder) against the floor of writing the same files (every deck, run.json and the manifest written
   bare, no validation, rendering or atomic replace): planner / floor, and the planner's seconds per run.
2. **Reading dumps**: ``iter_frames`` reading the four columns the pipeline needs against a full
   ``pandas.read_csv`` of every column (12 synthetic frames of 50,000 grains; bench/dump_read.py has the
   full comparison, with LPP's reader).
3. **Postprocessing one run against its LIGGGHTS time**: one run of the preset is run by LIGGGHTS (its
   CPU time), then postprocessed (``process_run``, CPU time): postprocess / LIGGGHTS; and with the
   report's part of that run (``run_artifacts``: the ParaView series and the 3D snapshots, offscreen).
4. **The continuum model per run against the DEM's**: ``campaign predict``'s model of the same run
   (``predict_run``, CPU time) against the same LIGGGHTS CPU time.
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from campaign import shell
from campaign.layout import CampaignLayout
from campaign.planning.plan import build_runs, manifest_text, plan_campaign
from campaign.planning.predict import predict_run
from campaign.running.runner import wait_with_cpu_time
from campaign.shell import liggghts_version
from campaign.planning.spec import load_spec
from campaign.record import RunRecord
from postprocess.dumps import iter_frames
from postprocess.pipeline import process_run
from postprocess.report import run_artifacts

GRIDS = {"demo": "amplitude_mm = [0.39]\nfrequency_hz = [28]\nsection_mm2 = [24]\n",
         "smoke": "amplitude_mm = [0.39]\nfrequency_hz = [28]\nsection_mm2 = [10]\n"}
NEEDED = ["type", "x", "z", "radius"]


def _dump_read_module():
    spec = importlib.util.spec_from_file_location("dump_read", Path(__file__).with_name("dump_read.py"))
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


def grid_spec(folder: Path, runs: int) -> Path:
    """A smoke spec of ``runs`` runs: amplitudes x frequencies x sections x seeds, as even as ``runs`` allows."""
    side = round(runs ** 0.25)
    if side ** 4 != runs:
        raise SystemExit(f"--runs {runs} must be a fourth power (10000 = 10^4)")
    amplitudes = [round(0.2 + 0.02 * k, 3) for k in range(side)]
    frequencies = [20.0 + k for k in range(side)]
    sections = [8.0 + k for k in range(side)]
    path = folder / "grid.toml"
    path.write_text(f'preset = "smoke"\n[grid]\namplitude_mm = {amplitudes}\nfrequency_hz = {frequencies}\n'
                    f"section_mm2 = {sections}\nseed = {list(range(side))}\n")
    return path


def plan_ratio(folder: Path, runs: int) -> tuple[float, float]:
    """(planner CPU s / floor CPU s, planner CPU s per run)."""
    spec_path = grid_spec(folder, runs)
    started = time.process_time()
    summary = plan_campaign(spec_path, folder / "planned")
    planner = time.process_time() - started
    assert len(CampaignLayout(folder / "planned").run_ids()) == runs == len(summary.new)
    # the floor: the same bytes written bare (the decks and records rendered beforehand, not timed)
    spec = load_spec(spec_path)
    planned = build_runs(spec, spec_sha="0" * 64, ligg_version=liggghts_version())
    texts = [(run.run_id, run.deck, str(run.record)) for run in planned]
    manifest = manifest_text(planned)
    floor_dir = folder / "floor"
    started = time.process_time()
    for run_id, deck, record in texts:
        run_dir = floor_dir / "runs" / run_id
        (run_dir / "dumps").mkdir(parents=True)
        (run_dir / "in.liggghts").write_text(deck)
        (run_dir / "run.json").write_text(record)
    (floor_dir / "manifest.csv").write_text(manifest)
    floor = time.process_time() - started
    return planner / floor, planner / runs


def read_ratio(folder: Path) -> float:
    """iter_frames (4 columns) / full pandas.read_csv, CPU seconds, best of 3 each, interleaved."""
    dump_read = _dump_read_module()
    paths = dump_read.write_frames(folder, 50_000, 12, compress=False)
    ours, full = [], []
    for _ in range(3):
        started = time.process_time()
        for frame in iter_frames([str(p) for p in paths], NEEDED):
            frame.data["x"].sum()
        ours.append(time.process_time() - started)
        started = time.process_time()
        for path in paths:
            pd.read_csv(path, sep=r"\s+", skiprows=9, header=None)[2].sum()
        full.append(time.process_time() - started)
    return min(ours) / min(full)


def liggghts_cpu_s(layout: CampaignLayout, run_id: str) -> float:
    """Run the planned deck with LIGGGHTS itself; its CPU seconds (wait4)."""
    paths = layout.run(run_id)
    with paths.screen.open("wb") as screen:
        proc = shell.popen(["liggghts", "-in", paths.deck.name, "-log", paths.log.name], cwd=paths.root,
                           stdout=screen, stderr=screen)
        cpu_s = wait_with_cpu_time(proc)
    if proc.returncode != 0 or cpu_s is None:
        raise SystemExit(f"liggghts exited with {proc.returncode}; see {paths.screen}")
    return cpu_s


def run_ratios(folder: Path, preset: str) -> tuple[float, float, float, float, float, float]:
    """(postprocess / LIGGGHTS, continuum / LIGGGHTS, LIGGGHTS CPU s, postprocess CPU s, continuum CPU s,
    report artifacts CPU s)."""
    spec = folder / "one.toml"
    spec.write_text(f'preset = "{preset}"\n[grid]\n{GRIDS[preset]}')
    plan_campaign(spec, folder / "one")
    layout = CampaignLayout(folder / "one")
    (run_id,) = layout.run_ids()
    dem = liggghts_cpu_s(layout, run_id)
    started = time.process_time()
    row, fresh = process_run(layout, run_id, force=True)
    post = time.process_time() - started
    assert fresh and row["n_frames"] > 0
    started = time.process_time()
    run_artifacts(layout, run_id, snapshots=True)  # the report's part of one run: ParaView series, 3D snapshots
    artifacts = time.process_time() - started
    si = RunRecord.read(layout.run(run_id)).parameters
    started = time.process_time()
    predict_run(run_id, si)
    model = time.process_time() - started
    return post / dem, model / dem, dem, post, model, artifacts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", choices=sorted(GRIDS), default="demo", help="the scene of ratios 3 and 4")
    parser.add_argument("--runs", type=int, default=10_000, help="runs planned in ratio 1 (a fourth power)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_ratios_") as tmp:
        folder = Path(tmp)
        (folder / "plan").mkdir()
        (folder / "read").mkdir()
        (folder / "run").mkdir()
        plan, per_run = plan_ratio(folder / "plan", args.runs)
        print(f"1. planning {args.runs:,} runs / writing their files bare = {plan:.1f} "
              f"({per_run * 1e3:.2f} ms of CPU per run planned)", flush=True)
        print(f"2. iter_frames (4 columns) / full pandas.read_csv = {read_ratio(folder / 'read'):.2f} "
              f"(12 frames x 50,000 grains; goal <= 0.5)", flush=True)
        post, model, dem, post_s, model_s, artifacts_s = run_ratios(folder / "run", args.preset)
        print(f"3. postprocessing one {args.preset} run / its LIGGGHTS run = {post:.3f} "
              f"(CPU {post_s:.2f} s / {dem:.1f} s: frames, fit, overlaps); with its report's ParaView series and "
              f"3D snapshots {(post_s + artifacts_s) / dem:.3f} (CPU {post_s + artifacts_s:.2f} s)")
        print(f"4. continuum model of that run / its LIGGGHTS run = {model:.2g} "
              f"(CPU {model_s * 1e3:.0f} ms / {dem:.1f} s; {1 / model:,.0f}x cheaper)")
    print(f"(python {sys.version.split()[0]}, {os.cpu_count()} cores; CPU seconds, this process and LIGGGHTS')")


if __name__ == "__main__":
    main()
