"""Benchmark the tribometer's CPU per mu point against the droplet's, at one driving point.

    .venv/bin/python bench/tribometer.py [--preset demo|smoke] [--replicates 3] [--jobs 2]

Plans and runs ``--replicates`` seeds of the droplet (a = 0.39 mm, f = 28 Hz; demo: S = 24 mm2, smoke: 10 mm2) and
of the tribometer at the same driving (demo: H = 6 d, smoke: 4 d; tilt 0.05) with the real binary, postprocesses
both, and prints per scene: the CPU seconds a run (LIGGGHTS' own, state.json ``cpu_s``), the seeds' scatter of mu,
the seeds a point needs for mu within 5% (two standard errors of the mean: ``n = (2 sd / (0.05 mu))^2``, at least
one), and the CPU of such a point; then the ratio tribometer / droplet. Only the ratio means much on a shared
machine: both scenes run side by side. docs/fidelity.md gives the same measure from the stored studies of
docs/tribometer/ (:func:`studies.tables.point_cost`).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from campaign.layout import CampaignLayout
from campaign.planning.plan import plan_campaign
from campaign.running.pool import run_campaign
from postprocess.pipeline import process_campaign
from postprocess.spreading import USABLE_FLAGS
from studies.tables import TOLERANCE, seeds_for_tolerance

SCENES = {
    "demo": {"droplet": 'preset = "demo"\n[grid]\namplitude_mm = [0.39]\nfrequency_hz = [28]\nsection_mm2 = [24]\n',
             "tribometer": 'preset = "demo"\nscene = "tribometer"\nframes_per_period = 1\n[grid]\namplitude_mm = '
                           '[0.39]\nfrequency_hz = [28]\nlayer_height_d = [6]\n'},
    "smoke": {"droplet": 'preset = "smoke"\n[grid]\namplitude_mm = [0.39]\nfrequency_hz = [28]\nsection_mm2 = [10]\n',
              "tribometer": 'preset = "smoke"\nscene = "tribometer"\ntribometer_shake_periods = 24\n[grid]\n'
                            'amplitude_mm = [0.39]\nfrequency_hz = [28]\nlayer_height_d = [4]\n'},
}
def measure(folder: Path, text: str, replicates: int, jobs: int) -> dict[str, float]:
    """Plan, run and postprocess ``replicates`` seeds of the spec ``text``; CPU a run, mu, its scatter, the point."""
    spec = folder / "spec.toml"
    seeds = ", ".join(str(s) for s in range(replicates))
    spec.write_text(text + f"seed = [{seeds}]\n")
    plan_campaign(spec, folder / "camp")
    layout = CampaignLayout(folder / "camp")
    run_campaign(layout, jobs=jobs)
    table = process_campaign(layout.root, progress=None).table
    usable = table[table["flag"].isin(USABLE_FLAGS)]
    cpu = [json.loads(layout.run(r).state.read_text())["cpu_s"] for r in layout.run_ids()]
    mu = usable["mu_eff"].to_numpy(dtype=float)
    if mu.size < 2:
        sys.exit(f"{folder.name}: {mu.size} of {replicates} runs gave a mu; flags {table['flag'].tolist()}")
    sd = float(np.std(mu, ddof=1))
    n = seeds_for_tolerance(float(mu.mean()), sd)
    return {"cpu_s": float(np.mean(cpu)), "mu": float(mu.mean()), "sd": sd, "seeds": n,
            "point_cpu_s": n * float(np.mean(cpu))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", choices=sorted(SCENES), default="demo")
    parser.add_argument("--replicates", type=int, default=3)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    rows = {}
    with tempfile.TemporaryDirectory(prefix="bench_tribometer_") as tmp:
        for scene, text in SCENES[args.preset].items():
            folder = Path(tmp) / scene
            folder.mkdir()
            rows[scene] = measure(folder, text, args.replicates, args.jobs)
    table = pd.DataFrame(rows).T
    print(table.to_string(float_format=lambda v: f"{v:.4g}"))
    ratio = rows["tribometer"]["point_cpu_s"] / rows["droplet"]["point_cpu_s"]
    print(f"ratio tribometer / droplet, CPU per mu point within {TOLERANCE:.0%}: {ratio:.2f} "
          f"(CPU a run {rows['tribometer']['cpu_s'] / rows['droplet']['cpu_s']:.2f}, seeds "
          f"{rows['tribometer']['seeds']:g} / {rows['droplet']['seeds']:g}; {args.replicates} replicates each)")


if __name__ == "__main__":
    main()
