"""``campaign calibrate`` with LIGGGHTS on the droplet's smoke scene: a synthetic target (two seeds at
rolling_friction 0.1), then a small calibration of rolling_friction against it. Its runs are ordinary run folders
(``campaign status``, postprocess and the report's calibration section work on them); the same command again runs
nothing; another folder given ``--reuse`` copies every run and spends nothing; a calibration killed with SIGKILL
in the middle of a batch resumes to the same ledger as the unkilled one (LIGGGHTS is deterministic for a seed).
About 8 such runs of ~18 s of one core (10 s of CPU measured).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from cli.campaign import main as campaign
from cli.postprocess import main as postprocess
from campaign.layout import CampaignLayout
from campaign.running.recovery import read_state
from specs import write_spec

pytestmark = [pytest.mark.liggghts, pytest.mark.slow]

#: tests/test_replicates.py's scene: the smoke box with a thicker layer shaken 0.25 s, 4 frames a period (~18 s of
#: one core a run), which gives every seed a mu_eff
SCENE = {"preset": "smoke", "shake_s": 0.25, "settle_s": 0.12, "tray_length_mm": 40.0, "frames_per_period": 4}
POINT = {"amplitude_mm": [0.39], "frequency_hz": [28.0], "section_mm2": [20.0]}


def _argv(spec: Path, target: Path, out: Path, *extra: str) -> list[str]:
    return ["calibrate", str(spec), "--target", f"runs:{target}", "--param", "rolling_friction=0.05:0.3",
            "--budget", "0.5", "--batch", "2", "--seeds", "1", "--max-batches", "2", "--out", str(out), "--jobs", "2",
            *extra]


def _ledger(out: Path) -> pd.DataFrame:
    return pd.read_csv(out / "calibration" / "evaluations.csv").drop(columns=["core_s", "reused_from"])


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    folder = tmp_path_factory.mktemp("calibrate-dem")
    target = folder / "target"
    spec = write_spec(folder, {**POINT, "seed": [0, 1]}, name="target.toml", rolling_friction=0.1, **SCENE)
    assert campaign(["plan", str(spec), "--out", str(target)]) == 0
    assert campaign(["run", str(target), "--jobs", "2"]) == 0
    assert postprocess([str(target), "--no-3d"]) == 0
    base = write_spec(folder, POINT, name="base.toml", **SCENE)
    out = folder / "calibration"
    assert campaign(_argv(base, target, out)) == 0
    return base, target, out


def test_a_dem_calibration_leaves_ordinary_run_folders_and_a_report_section(calibrated, capsys):
    base, target, out = calibrated
    layout = CampaignLayout(out)
    ledger = pd.read_csv(out / "calibration" / "evaluations.csv", keep_default_na=False)
    assert len(ledger) == 4 and set(ledger["batch"]) == {0, 1}
    for run_id in ledger["run_id"]:
        assert read_state(layout.run(run_id)).state == "done"
        assert "rolling_friction" in run_id, "a calibrated key names the run id"
    assert float(ledger["core_s"].sum()) > 0
    runs = pd.read_csv(layout.results_table)
    assert set(ledger["run_id"]) <= set(runs["run_id"])
    assert campaign(["status", str(out)]) == 0
    report = layout.report.read_text()
    assert "<h2>Calibration</h2>" in report and "../calibration/calibration.png" in report
    batches = pd.read_csv(out / "calibration" / "batches.csv")
    assert list(batches["batch"]) == [0, 1] and (batches["core_hours"] > 0).all()
    capsys.readouterr()
    assert campaign(_argv(base, target, out)) == 0, "the same command again"
    printed = capsys.readouterr().out
    assert "starts" not in printed and len(pd.read_csv(out / "calibration" / "batches.csv")) == 2


def test_another_calibration_reuses_the_runs_of_a_campaign_with_the_same_run_ids(calibrated, tmp_path: Path):
    base, target, out = calibrated
    again = tmp_path / "again"
    assert campaign(_argv(base, target, again, "--reuse", str(out))) == 0
    ledger = pd.read_csv(again / "calibration" / "evaluations.csv", keep_default_na=False)
    assert (ledger["reused_from"] == str(out)).all() and float(ledger["core_s"].sum()) == 0.0
    pd.testing.assert_frame_equal(_ledger(again), _ledger(out))


def test_a_dem_calibration_killed_mid_batch_resumes_to_the_unkilled_ledger(calibrated, tmp_path: Path):
    base, target, out = calibrated
    killed = tmp_path / "killed"
    command = [sys.executable, "-m", "cli.campaign", *_argv(base, target, killed, "--jobs", "1", "--max-batches", "1")]
    process = subprocess.Popen(command, cwd=Path(__file__).resolve().parents[1], stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 400
        layout = CampaignLayout(killed)
        while time.monotonic() < deadline:  # kill once the first run of batch 0 is done and the second is running
            ids = layout.run_ids() if layout.manifest.is_file() else []
            states = [read_state(layout.run(r)).state for r in ids]
            if states.count("done") == 1 and "running" in states:
                break
            time.sleep(0.5)
        else:
            pytest.fail("batch 0 never had one run done and one running")
        os.killpg(process.pid, signal.SIGKILL)
    finally:
        process.wait(timeout=60)
    assert not (killed / "calibration" / "evaluations.csv").exists(), "killed inside batch 0"
    assert campaign(_argv(base, target, killed, "--max-batches", "1")) == 0
    unkilled = _ledger(out)
    pd.testing.assert_frame_equal(_ledger(killed), unkilled[unkilled["batch"] == 0])
    resumed = pd.read_csv(killed / "calibration" / "evaluations.csv", keep_default_na=False)
    assert (resumed["reused_from"] == "").all() and (resumed["core_s"] > 0).all(), \
        "the run done before the kill is the batch's own: its CPU is spent by this calibration, not reused"
