"""LIGGGHTS' throughput measured where it is used: particle-steps per CPU second against the grain count, and
against the runs at once on the machine.

    .venv/bin/python -m studies.throughput --out DIR [--sizes smoke,demo,production,large] [--shake-s 0.3]

For each size (:data:`SIZES`: the presets' scenes at a point whose grain count is the one named) it plans an
ordinary campaign of three seeds in ``DIR/<size>/`` with the defaults of the preset (the shaking cut to
``--shake-s``: the settling phase stays the preset's, so a run's mix of pouring and shaking steps is a
production run's within a few percent), runs seed 0 alone, then seeds 1 and 2 together (``campaign run
--jobs 2``), and writes ``DIR/throughput.csv``: one row per run (:data:`COLUMNS`), its particle-steps (the
``Loop time`` lines of its screen output, start-up included) over the CPU seconds LIGGGHTS spent
(``cpu_s``, from ``wait4``: far less sensitive to other work than wall time). :func:`curve_table` reduces
it to one rate per size and runs at once (docs/fidelity/tables/throughput-curve.csv), the curve the planner's estimate
reads (:data:`campaign.planning.throughput.MEASURED_CURVE`).
"""
from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from campaign import atomic
from campaign.layout import CampaignLayout
from campaign.planning.plan import plan_spec
from campaign.running.pool import run_campaign
from campaign.running.recovery import read_state

__all__ = ["COLUMNS", "SIZES", "Size", "curve_table", "markdown_curve_table", "measure", "run_rows"]


@dataclass(frozen=True)
class Size:
    """One size of the curve: a preset's scene at a = 0.39 mm, f = 28 Hz and a section giving the grains named."""

    name: str
    preset: str
    section_mm2: float
    grains_named: int


SIZES = {size.name: size for size in (
    Size("smoke", "smoke", 10.0, 372),
    Size("demo", "demo", 24.0, 891),
    Size("production", "production", 90.0, 3345),
    Size("large", "production", 270.0, 10035),
)}
COLUMNS = ["size", "preset", "section_mm2", "seed", "at_once", "n_particles", "n_steps", "particle_steps", "cpu_s",
           "wall_s", "particle_steps_per_cpu_s"]
#: shaking time of a measuring run (s): 8 periods at 28 Hz
MEASURE_SHAKE_S = 0.3


def size_spec(size: Size, shake_s: float) -> dict:
    """The spec of one size's measuring campaign: the preset at its point, three seeds."""
    return {"preset": size.preset, "shake_s": shake_s,
            "grid": {"amplitude_mm": [0.39], "frequency_hz": [28.0], "section_mm2": [size.section_mm2],
                     "seed": [0, 1, 2]}}


def run_rows(layout: CampaignLayout, size: Size, at_once: dict[str, int]) -> list[dict]:
    """One row per done run of ``layout`` (:data:`COLUMNS`)."""
    rows = []
    manifest = {row["run_id"]: row for row in layout.read_manifest()}
    for run_id, once in at_once.items():
        state = read_state(layout.run(run_id))
        if state.state != "done" or not state.cpu_s or not state.particle_steps_per_core_s or not state.core_s:
            continue
        particle_steps = state.particle_steps_per_core_s * state.core_s  # sum over the run's Loop lines
        rows.append({"size": size.name, "preset": size.preset, "section_mm2": size.section_mm2,
                     "seed": int(float(layout.run(run_id).read_run_json()["si"]["seed"])), "at_once": once,
                     "n_particles": int(float(manifest[run_id]["n_particles"])),
                     "n_steps": int(float(manifest[run_id]["n_steps"])), "particle_steps": round(particle_steps),
                     "cpu_s": state.cpu_s, "wall_s": state.wall_s,
                     "particle_steps_per_cpu_s": round(particle_steps / state.cpu_s, 1)})
    return rows


def measure(out: Path, sizes: list[str], shake_s: float = MEASURE_SHAKE_S) -> pd.DataFrame:
    """Plan and run every size (one alone, two at once) under ``out`` and write ``out/throughput.csv``."""
    rows: list[dict] = []
    for name in sizes:
        size = SIZES[name]
        layout = CampaignLayout(out / name)
        plan_spec(size_spec(size, shake_s), layout.root, source=f"the {name} size of the throughput curve")
        first, *others = layout.run_ids()
        run_campaign(layout, jobs=1, only=[first])
        run_campaign(layout, jobs=2, only=others)
        rows += run_rows(layout, size, {first: 1, **{run_id: 2 for run_id in others}})
        table = pd.DataFrame(rows, columns=COLUMNS)
        atomic.write_text(out / "throughput.csv", table.to_csv(index=False))
    return pd.DataFrame(rows, columns=COLUMNS)


def curve_table(runs: pd.DataFrame) -> pd.DataFrame:
    """The curve: per size and runs at once, the grains, the mean particle-steps per CPU second of its runs and
    their spread (relative sd; 0 for one run), and the ratio of two at once to one alone."""
    grouped = runs.groupby(["size", "at_once"], sort=False)
    table = grouped.agg(n_particles=("n_particles", "first"), runs=("cpu_s", "size"),
                        particle_steps_per_cpu_s=("particle_steps_per_cpu_s", "mean"),
                        rel_sd=("particle_steps_per_cpu_s", lambda v: float(v.std(ddof=1) / v.mean())
                                if len(v) > 1 else 0.0)).reset_index()
    alone = table[table["at_once"] == 1].set_index("size")["particle_steps_per_cpu_s"]
    table["ratio_to_alone"] = [row.particle_steps_per_cpu_s / alone.get(row.size, math.nan)
                               for row in table.itertuples()]
    return table.sort_values(["n_particles", "at_once"]).reset_index(drop=True)


def markdown_curve_table(curve: pd.DataFrame) -> str:
    """The curve as docs/fidelity.md shows it (made from its stored copy, docs/fidelity/tables/throughput-curve.csv)."""
    lines = ["| scene | grains | runs at once | runs | particle-steps per CPU second | spread | against one alone |",
             "|---|---|---|---|---|---|---|"]
    for _, row in curve.iterrows():
        lines.append(f"| {row['size']} | {int(row['n_particles']):,} | {int(row['at_once'])} | {int(row['runs'])} | "
                     f"{row['particle_steps_per_cpu_s'] / 1e6:.2f}e6 | {100 * row['rel_sd']:.1f}% | "
                     f"{row['ratio_to_alone']:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--sizes", default=",".join(SIZES))
    parser.add_argument("--shake-s", type=float, default=MEASURE_SHAKE_S)
    args = parser.parse_args(argv)
    runs = measure(args.out, [s.strip() for s in args.sizes.split(",") if s.strip()], args.shake_s)
    curve = curve_table(runs)
    atomic.write_text(args.out / "curve.csv", curve.to_csv(index=False))
    print(curve.to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
