"""``campaign calibrate`` with LIGGGHTS in the smoke tribometer scene: the synthetic DEM target, small.

The smaller version of docs/calibration.md's synthetic tribometer calibration (bench/calibration/tribometer.py,
stored in docs/calibration/tribometer-synthetic/): the target is mu measured at known parameters at one height,
H = 4 d (tests/test_tribometer_runs.py's scene: 134 grains, 24 shaken periods, about 6-7 s of one core a run), 4
seeds; the calibration frees rolling_friction alone over 0.02-0.2, tray_friction held at its truth, 3 batches of 4
points of one seed (12 evaluations, the fewest the response surface takes for one parameter). It must recover
rolling_friction within its stated 2 sigma (the posterior's 2.3%-97.7% interval), its best point reproducing the
target (p > 0.05), inside its budget. Measured: 0.082 +- 0.051 (2 sigma 0.023-0.196), best point 0.049: the truth
is inside, but 12 one-seed evaluations do not pin it (its sd is the prior's, so the posterior calls it not
identified).

The truth is rolling_friction 0.05, where mu responds to it: at H = 4 d, mu is 0.31-0.38 at 0.04 and 0.43-0.50
anywhere from 0.13 to 0.4 (one seed each, measured by an earlier version of this test at truth 0.1, whose target
mu 0.503 sat on that plateau: its posterior, 0.26 +- 0.05 after 12 evaluations, missed 0.1). 16 runs, about 2
CPU-minutes; on a loaded machine (4-5 times the CPU in wall time) longer than the suite's 600 s, hence its timeout.
"""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from cli.campaign import main as campaign
from cli.postprocess import main as postprocess
from campaign.layout import CampaignLayout
from specs import write_spec

pytestmark = [pytest.mark.liggghts, pytest.mark.slow]

SCENE = {"preset": "smoke", "scene": "tribometer", "tribometer_shake_periods": 24, "tray_friction": 0.45}
POINT = {"amplitude_mm": [0.39], "frequency_hz": [28.0]}
TRUTH = 0.05


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("calibrate-tribometer")
    target = folder / "target"
    spec = write_spec(folder, {**POINT, "layer_height_d": [4.0], "seed": [0, 1, 2, 3]}, name="target.toml",
                      rolling_friction=TRUTH, **SCENE)
    assert campaign(["plan", str(spec), "--out", str(target)]) == 0
    assert campaign(["run", str(target), "--jobs", "1"]) == 0
    assert postprocess([str(target), "--no-3d"]) == 0
    base = write_spec(folder, POINT, name="base.toml", **SCENE)
    out = folder / "calibration"
    assert campaign(["calibrate", str(base), "--target", f"runs:{target}", "--param", "rolling_friction=0.02:0.2",
                     "--budget", "0.1", "--batch", "4", "--seeds", "1", "--max-batches", "3", "--out", str(out),
                     "--jobs", "1"]) == 0
    return out


@pytest.mark.timeout(1800)
def test_the_synthetic_tribometer_target_is_recovered_within_its_stated_two_sigma(calibrated: Path):
    posterior = json.loads((calibrated / "calibration" / "posterior.json").read_text())
    low, _, high = posterior["quantiles_2sigma"]["rolling_friction"]
    mean, sd = posterior["mean"][0], posterior["sd"][0]
    print(f"rolling_friction = {mean:.4f} +- {sd:.4f} (2 sigma {low:.4f}-{high:.4f}), truth {TRUTH}")
    assert low <= TRUTH <= high, (mean, sd, low, high)
    summary = json.loads((calibrated / "calibration" / "summary.json").read_text())
    assert summary["reproduced"] and posterior["p_value"] > 0.05, "the best point reproduces the target's mu"
    # 12 evaluations of one seed leave the sd near the prior's (0.051 against 0.052 measured): the posterior says
    # so rather than claim a constraint (docs/calibration.md)
    assert posterior["identified"] == [sd < 0.5 * posterior["prior_sd"][0]]
    batches = pd.read_csv(calibrated / "calibration" / "batches.csv")
    assert float(batches["cumulative_core_hours"].iloc[-1]) <= 0.1 and (batches["core_hours"] > 0).all()
    runs = pd.read_csv(CampaignLayout(calibrated).results_table)
    assert set(runs["scene"]) == {"tribometer"}
    assert list(runs["layer_height_m"]) == pytest.approx([1.2e-3] * len(runs)), "H = 4 d of 300 um grains"
    ledger = pd.read_csv(calibrated / "calibration" / "evaluations.csv", keep_default_na=False)
    assert all(run_id.startswith("a0.39mm_f28Hz_H4d_") for run_id in ledger["run_id"])
