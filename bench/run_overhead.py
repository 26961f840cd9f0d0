"""Benchmark what `campaign run` adds to a LIGGGHTS run: the same deck through it and through liggghts directly.

    .venv/bin/python bench/run_overhead.py [--preset demo|smoke] [--repeats 3]

Plans one run of the preset's scene (demo: 891 grains, ~200k steps, ~30 s on one core) into a
temporary folder, then alternates, ``--repeats`` times each:

- the baseline: ``liggghts -in in.liggghts -log log.liggghts > screen.txt`` in the run folder;
- ``campaign run DIR --rerun RUN_ID`` (a new Python process: imports, claim under the lock, the outputs discarded,
  stdbuf, screen tail, state.json, throughput.json), checked to have run the run again.

Only ratios are printed as results (the machine is shared; absolute times vary run to run). Besides
wall time, the ratio of CPU seconds (this process's children: LIGGGHTS, and the runner with its
LIGGGHTS) is printed: it is far less sensitive to other work on the machine than wall time.
Goal: campaign run / liggghts <= 1.02.
"""
from __future__ import annotations

import argparse
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

from campaign import shell
from campaign.layout import CampaignLayout
from campaign.planning.plan import plan_campaign
from campaign.running.recovery import read_state

GRIDS = {"demo": "amplitude_mm = [0.39]\nfrequency_hz = [28]\nsection_mm2 = [24]\n",
         "smoke": "amplitude_mm = [0.39]\nfrequency_hz = [28]\nsection_mm2 = [10]\n"}


def plan_one(folder: Path, preset: str) -> CampaignLayout:
    spec = folder / "spec.toml"
    spec.write_text(f'preset = "{preset}"\n[grid]\n{GRIDS[preset]}')
    plan_campaign(spec, folder / "camp")
    return CampaignLayout(folder / "camp")


def children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def time_direct(layout: CampaignLayout, run_id: str) -> float:
    paths = layout.run(run_id)
    with paths.screen.open("wb") as screen:
        t0 = time.perf_counter()
        proc = shell.popen(["liggghts", "-in", paths.deck.name, "-log", paths.log.name], cwd=paths.root,
                           stdout=screen)
        code = proc.wait()
        elapsed = time.perf_counter() - t0
    if code != 0:
        sys.exit(f"liggghts exited with {code}; see {paths.screen}")
    return elapsed


def time_campaign_run(layout: CampaignLayout, run_id: str) -> float:
    """``campaign run DIR --rerun RUN_ID``: the run's outputs discarded and the run made again. (Removing the state
    file is not enough: a run folder with a finished screen output and dumps is rebuilt as done, and nothing runs;
    this benchmark once timed that, 0.01 of a run.)"""
    t0 = time.perf_counter()
    done = shell.run([sys.executable, "-m", "cli.campaign", "run", str(layout.root), "--rerun", run_id])
    elapsed = time.perf_counter() - t0
    if done.returncode != 0:
        sys.exit(f"campaign run exited with {done.returncode}: {done.stdout}{done.stderr}")
    state = read_state(layout.run(run_id))
    if state.state != "done" or state.attempt < 1 or not state.steps:
        sys.exit(f"campaign run did not run {run_id} again (state {state.state}, attempt {state.attempt}): "
                 f"the ratio would time nothing")
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", choices=sorted(GRIDS), default="demo")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="run_overhead_") as tmp:
        layout = plan_one(Path(tmp), args.preset)
        (run_id,) = layout.run_ids()
        timers = {"liggghts": time_direct, "campaign run": time_campaign_run}
        wall: dict[str, list[float]] = {name: [] for name in timers}
        cpu: dict[str, list[float]] = {name: [] for name in timers}
        for k in range(args.repeats):
            for name in (list(timers) if k % 2 == 0 else list(timers)[::-1]):
                cpu0 = children_cpu_s()
                wall[name].append(timers[name](layout, run_id))
                cpu[name].append(children_cpu_s() - cpu0)
            print(f"repeat {k + 1}: campaign run / liggghts = {wall['campaign run'][-1] / wall['liggghts'][-1]:.3f} "
                  f"wall, {cpu['campaign run'][-1] / cpu['liggghts'][-1]:.3f} CPU", flush=True)
        for what, times in (("wall", wall), ("CPU", cpu)):
            ratios = [t / d for t, d in zip(times["campaign run"], times["liggghts"])]
            print(f"{args.preset} run, {args.repeats} alternating repeats, {what}: campaign run / liggghts = "
                  f"{statistics.median(ratios):.3f} (median of pairs; min {min(ratios):.3f}, max {max(ratios):.3f}; "
                  f"ratio of sums {sum(times['campaign run']) / sum(times['liggghts']):.3f}); goal <= 1.02")


if __name__ == "__main__":
    main()
