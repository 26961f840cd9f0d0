"""The DEM calibrations of docs/calibration.md in the smoke tribometer scene, and their stored tables.

    .venv/bin/python bench/calibration/tribometer.py synthetic [--work /work/data/calib-tribo]
    .venv/bin/python bench/calibration/tribometer.py paper     [--work /work/data/calib-tribo]

``synthetic``: the target is mu(H) measured at known parameters (:data:`TRUTH`: rolling_friction 0.1,
tray_friction 0.45) at a = 0.39 mm, f = 28 Hz, H = 3, 5, 8 d, seeds 0-3 (``WORK/target``); the calibration frees
rolling_friction over 0.02-0.4 and tray_friction over 0.2-0.9 against it (``runs:WORK/target``), batches of 6
points of one seed, at most 3 batches, budget 0.3 core-hours (``WORK/synthetic``).

``paper``: the paper's Eq. (10) at the same (a, f), H = 2, 6, 12 d (sd 0.01 each), the same two parameters
and ranges, batches of 6 points of one seed, at most 2 batches, budget 0.3 core-hours (``WORK/paper``).

Each runs one LIGGGHTS run at a time (``--jobs 1``); the same command again runs nothing it has done (the target's
runs are kept, the calibration resumes). Then the tables are copied into ``docs/calibration/tribometer-<name>/``:
the calibration's ``posterior.json``, ``evaluations.csv``, ``batches.csv``, ``summary.json``, every run's CPU
(``run-cpu.csv``, from its state.json), the target's
conditions (``target.json``) and, for ``synthetic``, the target's runs (``target-runs.csv``: one row a run, its mu,
error, flag, its rolling_friction and tray_friction, and CPU). tests/test_calibration_doc.py checks docs/calibration.md's numbers against them.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from cli.campaign import main as campaign  # noqa: E402
from cli.postprocess import main as postprocess  # noqa: E402

SCENE = 'preset = "smoke"\nscene = "tribometer"\ntribometer_shake_periods = 24\n'
POINT = "[grid]\namplitude_mm = [0.39]\nfrequency_hz = [28.0]\n"
TRUTH = {"rolling_friction": 0.1, "tray_friction": 0.45}
TARGET_HEIGHTS_D = (3.0, 5.0, 8.0)
TARGET_SEEDS = (0, 1, 2, 3)
PARAMS = ("rolling_friction=0.02:0.4", "tray_friction=0.2:0.9")
PAPER_HEIGHTS = "2,6,12"
STUDIES = {
    "synthetic": {"batch": 6, "seeds": 1, "max_batches": 3, "budget": 0.3},
    "paper": {"batch": 6, "seeds": 1, "max_batches": 2, "budget": 0.3},
}
TARGET_COLUMNS = ["run_id", "seed", "layer_height_m", "mu_eff", "mu_eff_stderr", "mu_stat_stderr", "flag"]


def target_campaign(work: Path) -> Path:
    """Plan, run and postprocess the synthetic target (known parameters); done runs are not run again."""
    spec = work / "target.toml"
    truth = "".join(f"{k} = {v}\n" for k, v in TRUTH.items())
    spec.write_text(SCENE + truth + "\n" + POINT + f"layer_height_d = {list(TARGET_HEIGHTS_D)}\n"
                    f"seed = {list(TARGET_SEEDS)}\n")
    out = work / "target"
    assert campaign(["plan", str(spec), "--out", str(out)]) == 0
    assert campaign(["run", str(out), "--jobs", "1"]) == 0
    assert postprocess([str(out), "--no-3d"]) == 0
    return out


def calibrate(work: Path, name: str, target: str, *extra: str) -> Path:
    base = work / "base.toml"
    base.write_text(SCENE + "\n" + POINT)
    study = STUDIES[name]
    out = work / name
    argv = ["calibrate", str(base), "--target", target, *[w for p in PARAMS for w in ("--param", p)],
            "--budget", str(study["budget"]), "--batch", str(study["batch"]), "--seeds", str(study["seeds"]),
            "--max-batches", str(study["max_batches"]), "--out", str(out), "--jobs", "1", *extra]
    assert campaign(argv) == 0
    return out


def store(name: str, out: Path, target: Path | None) -> Path:
    """Copy the calibration's tables (and the target's runs) into docs/calibration/tribometer-<name>/."""
    stored = ROOT / "docs" / "calibration" / f"tribometer-{name}"
    stored.mkdir(parents=True, exist_ok=True)
    for file in ("posterior.json", "evaluations.csv", "batches.csv", "summary.json"):
        shutil.copy2(out / "calibration" / file, stored / file)
    cpu = [{"run_id": state.parent.name, "cpu_s": json.loads(state.read_text()).get("cpu_s")}
           for state in sorted((out / "runs").glob("*/state.json"))]
    pd.DataFrame(cpu).to_csv(stored / "run-cpu.csv", index=False)
    request = json.loads((out / "calibration" / "request.json").read_text())
    (stored / "target.json").write_text(json.dumps(request["target"], indent=1) + "\n")
    if target is not None:
        runs = pd.read_csv(target / "results" / "runs.csv")
        cpu = {run_id: json.loads((target / "runs" / run_id / "state.json").read_text()).get("cpu_s")
               for run_id in runs["run_id"]}
        parameters = {run_id: json.loads((target / "runs" / run_id / "run.json").read_text())["parameters"]
                      for run_id in runs["run_id"]}
        table = runs[TARGET_COLUMNS].copy()
        for key in TRUTH:
            table[key] = table["run_id"].map(lambda r: parameters[r][key])
        table["cpu_s"] = table["run_id"].map(cpu)
        table.sort_values(["layer_height_m", "seed"]).to_csv(stored / "target-runs.csv", index=False,
                                                             float_format="%.6g")
    return stored


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("study", choices=tuple(STUDIES))
    parser.add_argument("--work", type=Path, default=Path("/work/data/calib-tribo"),
                        help="where the run folders go (not the repository)")
    args = parser.parse_args(argv)
    args.work.mkdir(parents=True, exist_ok=True)
    if args.study == "synthetic":
        target = target_campaign(args.work)
        out = calibrate(args.work, "synthetic", f"runs:{target}")
    else:
        target = None
        out = calibrate(args.work, "paper", "paper", "--heights", PAPER_HEIGHTS)
    print(f"stored {store(args.study, out, target)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
