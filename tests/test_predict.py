"""`campaign predict`: continuum predictions beside the manifest, and the shaking-time rule."""
from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from campaign.planning.assumed_friction import DEFAULT_EXPECTED_MU
from campaign.planning import predict
from cli.campaign import main
from campaign.layout import CampaignLayout
from physics import continuum, theory
from specs import PAPER_GRID, write_spec

DEMO_SI = {"amplitude_m": 0.39e-3, "frequency_hz": 28.0, "section_m2": 90e-6, "box_width_m": 0.04,
           "shake_s": 1.0, "tray_length_m": 0.2}


def hand_made_campaign(folder: Path, runs: dict[str, dict[str, float]]) -> Path:
    """A planned campaign as the planner lays it out: manifest.csv and runs/<id>/run.json."""
    layout = CampaignLayout(folder)
    folder.mkdir(parents=True, exist_ok=True)
    with layout.manifest.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["run_id", "amplitude_m", "frequency_hz", "section_m2"])
        for run_id, si in runs.items():
            writer.writerow([run_id, si["amplitude_m"], si["frequency_hz"], si["section_m2"]])
    for run_id, si in runs.items():
        paths = layout.run(run_id)
        paths.root.mkdir(parents=True)
        paths.run_json.write_text(json.dumps({"run_id": run_id, "si": si}))
    return folder


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def tau_s(si: dict[str, float], mu: float) -> float:
    u = float(theory.spreading_coefficient_m_s(mu, si["amplitude_m"], si["frequency_hz"]))
    return si["box_width_m"] ** 3 / (72 * si["section_m2"] * u)


def test_required_shake_time_is_the_transient_plus_a_measuring_window() -> None:
    si = DEMO_SI
    tau = tau_s(si, 0.7)
    required = continuum.required_shake_time_s(si["amplitude_m"], si["frequency_hz"], si["section_m2"],
                                               si["box_width_m"], mu=DEFAULT_EXPECTED_MU)
    assert DEFAULT_EXPECTED_MU == 0.7
    assert required == pytest.approx(continuum.RECTANGLE_TRANSIENT_TAU * tau + max(tau, 10 / 28.0))
    assert 0.65 < required < 0.75  # 1.4 tau = 0.34 s, then 10 periods (0.36 s) > tau
    more_friction = continuum.required_shake_time_s(si["amplitude_m"], 28.0, 90e-6, 0.04, mu=0.8)
    assert more_friction > required
    assert continuum.required_shake_time_s(si["amplitude_m"], 28.0, 90e-6, 0.04, mu=1.3) == math.inf
    assert isinstance(required, float)


def test_predict_writes_one_row_per_run_and_a_trace_per_run(tmp_path: Path) -> None:
    short = dict(DEMO_SI, shake_s=0.2)
    stuck = dict(DEMO_SI, amplitude_m=0.1e-3)  # Gamma = 0.32 < mu
    folder = hand_made_campaign(tmp_path / "camp", {"demo": DEMO_SI, "short": short, "stuck": stuck})
    predictions = predict.predict_campaign(folder)
    assert [p.run_id for p in predictions] == ["demo", "short", "stuck"]
    rows = read_csv(folder / "prediction.csv")
    assert tuple(rows[0]) == predict.PREDICTION_COLUMNS
    by_id = {row["run_id"]: row for row in rows}
    expected_slope = float(theory.slope_from_mu(0.7, 90e-6, 28.0, 0.39e-3))
    for run_id in ("demo", "short"):
        row = by_id[run_id]
        assert float(row["mu_assumed"]) == 0.7
        assert row["mu_source"].startswith("the default; no run of this campaign has a mu_eff yet")
        assert float(row["w3_slope_m3_s"]) == pytest.approx(expected_slope, rel=2e-3)
        assert float(row["transient_s"]) == pytest.approx(1.4 * tau_s(DEMO_SI, 0.7))
    assert by_id["demo"]["enough_shaking"] == "True" and by_id["short"]["enough_shaking"] == "False"
    assert float(by_id["short"]["planned_shake_s"]) == 0.2
    assert by_id["stuck"]["w3_slope_m3_s"] == "0.0" and by_id["stuck"]["required_shake_s"] == "inf"
    assert by_id["stuck"]["enough_shaking"] == "False"

    trace = read_csv(folder / "predictions" / "demo.csv")
    assert tuple(trace[0]) == predict.TRACE_COLUMNS
    t = np.array([float(r["t_s"]) for r in trace])
    width = np.array([float(r["width_m"]) for r in trace])
    height = np.array([float(r["height_m"]) for r in trace])
    assert t[0] == 0 and t[-1] == pytest.approx(1.0)
    assert width[0] == pytest.approx(math.sqrt(20 / 12) * 0.04, rel=1e-3)
    assert height[0] == pytest.approx(90e-6 / 0.04)
    assert np.all(np.diff(width) > 0) and np.all(np.diff(height) <= 0)
    # A run planned too short is predicted until the spreading law could have been measured.
    short_trace = read_csv(folder / "predictions" / "short.csv")
    assert float(short_trace[-1]["t_s"]) == pytest.approx(float(by_id["short"]["required_shake_s"]))
    stuck_trace = read_csv(folder / "predictions" / "stuck.csv")
    assert {r["width_m"] for r in stuck_trace} == {stuck_trace[0]["width_m"]}


def test_mu_option_and_summary_through_the_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = hand_made_campaign(tmp_path / "camp", {"demo": DEMO_SI, "short": dict(DEMO_SI, shake_s=0.2)})
    assert main(["predict", str(folder), "--mu", "0.5"]) == 0
    captured = capsys.readouterr()
    assert "demo: mu = 0.5 (--mu on the command line)" in captured.out and "prediction.csv" in captured.out
    assert "short: shake_s = 0.2 s is shorter" in captured.err
    rows = read_csv(folder / "prediction.csv")
    assert float(rows[0]["mu_assumed"]) == 0.5
    slope = float(theory.slope_from_mu(0.5, 90e-6, 28.0, 0.39e-3))
    assert float(rows[0]["w3_slope_m3_s"]) == pytest.approx(slope, rel=2e-3)
    # the assumed mu is what mu_from_slope gives back from the predicted slope
    assert float(theory.mu_from_slope(float(rows[0]["w3_slope_m3_s"]), 90e-6, 28.0, 0.39e-3)) == pytest.approx(
        0.5, rel=2e-3)


def test_predict_refuses_a_folder_that_is_not_planned_and_a_bad_mu(tmp_path: Path,
                                                                    capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["predict", str(tmp_path / "nothing")]) == 2
    assert "not a planned campaign" in capsys.readouterr().err
    folder = hand_made_campaign(tmp_path / "camp", {"demo": DEMO_SI})
    assert main(["predict", str(folder), "--mu", "-1"]) == 2
    assert "--mu = -1.0 is not allowed: the assumed basal friction" in capsys.readouterr().err
    broken = hand_made_campaign(tmp_path / "broken", {"x": {k: v for k, v in DEMO_SI.items() if k != "shake_s"},
                                                      "y": DEMO_SI})
    assert main(["predict", str(broken)]) == 1  # one bad file skips its run; the other is predicted
    err = capsys.readouterr().err
    assert "campaign predict: skipped x: run x: run.json has no usable si.shake_s" in err
    assert (broken / "predictions" / "y.csv").is_file() and not (broken / "predictions" / "x.csv").exists()


def test_predict_after_campaign_plan(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = write_spec(tmp_path, PAPER_GRID, shake_s=1.0)
    out = tmp_path / "camp"
    assert main(["plan", str(spec), "--out", str(out)]) == 0
    assert main(["predict", str(out)]) == 0
    layout = CampaignLayout(out)
    rows = read_csv(out / "prediction.csv")
    assert [r["run_id"] for r in rows] == layout.run_ids()
    for row in rows:
        si = layout.run(row["run_id"]).read_run_json()["si"]
        assert (out / "predictions" / f"{row['run_id']}.csv").is_file()
        expected = float(theory.slope_from_mu(0.7, si["section_m2"], si["frequency_hz"], si["amplitude_m"]))
        assert float(row["w3_slope_m3_s"]) == pytest.approx(expected, rel=2e-3)
        assert float(row["planned_shake_s"]) == si["shake_s"]
        assert float(row["required_shake_s"]) == pytest.approx(continuum.required_shake_time_s(
            si["amplitude_m"], si["frequency_hz"], si["section_m2"], si["box_width_m"], mu=0.7))


@pytest.mark.parametrize("mu", [1e-4, 1e-12, 0.049, 2.01, 5.0, math.nan])
def test_an_unphysical_mu_is_refused_before_anything_runs(tmp_path: Path, mu: float) -> None:
    from campaign.errors import SpecError

    folder = hand_made_campaign(tmp_path / "camp", {"demo": DEMO_SI})
    with pytest.raises(SpecError, match=rf"--mu = {re.escape(repr(mu))} is not allowed: the assumed basal friction "
                       r"\(dimensionless\) must be in \[0.05, 2\], since the paper's mu stays within 30% of "
                       r"mu_d = 0.6; give e.g. --mu 0.7, or leave it out to use the measured mu_eff"):
        predict.predict_campaign(folder, mu=mu)
    assert not (folder / "prediction.csv").exists()


def test_the_range_ends_are_allowed(tmp_path: Path) -> None:
    folder = hand_made_campaign(tmp_path / "camp", {"demo": DEMO_SI})
    assert predict.predict_campaign(folder, mu=0.05)[0].w3_slope_m3_s > 0
    assert predict.predict_campaign(folder, mu=2.0)[0].w3_slope_m3_s == 0  # mu >= Gamma: no spreading


def test_a_run_over_the_time_budget_is_skipped_and_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    long = dict(DEMO_SI, frequency_hz=200.0, shake_s=1000.0)  # hours of the continuum model
    folder = hand_made_campaign(tmp_path / "camp", {"demo": DEMO_SI, "long": long})
    assert main(["predict", str(folder), "--budget-s", "2"]) == 1
    err = capsys.readouterr().err
    assert re.search(r"^campaign predict: skipped long: the continuum prediction over 1e\+03 s would take about "
                     r"[\d.e+]+ s \([\d.e+]+ time steps\), over the time budget of 2 s per run \(--budget-s\); raise "
                     r"--budget-s, shorten shake_s or assume a larger --mu$", err, re.M), err
    rows = {row["run_id"]: row for row in read_csv(folder / "prediction.csv")}
    assert rows["demo"]["skipped"] == "" and float(rows["demo"]["w3_slope_m3_s"]) > 0
    assert rows["long"]["skipped"].startswith("the continuum prediction over 1e+03 s would take about")
    assert rows["long"]["w3_slope_m3_s"] == "nan"
    assert not (folder / "predictions" / "long.csv").exists()


def test_a_run_that_reaches_the_step_limit_is_skipped(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    """The estimate is below the budget but the model needs more steps than the budget allows (an
    underestimate the real estimate does not make on demand: it is faked)."""
    folder = hand_made_campaign(tmp_path / "camp", {"demo": DEMO_SI})
    monkeypatch.setattr(predict, "estimated_seconds", lambda *args: (0.1, 100.0, 1.0))  # 1 s a step
    assert main(["predict", str(folder), "--budget-s", "5"]) == 1  # allows max(1000, 3 x 5 / 1) steps
    err = capsys.readouterr().err
    assert re.search(r"skipped demo: the continuum prediction with mu = 0.7 over 1 s needs about [\d,]+ time steps "
                     r"\(limit 1,000\), over the time budget of 5 s per run", err), err
    assert err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.parametrize("budget", ["0", "-1", "nan"])
def test_a_budget_that_is_not_positive_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                  budget: str) -> None:
    folder = hand_made_campaign(tmp_path / "camp", {"demo": DEMO_SI})
    assert main(["predict", str(folder), "--budget-s", budget]) == 2
    assert "the time budget per run must be above 0 s; the default is 10 s" in capsys.readouterr().err
    assert not (folder / "prediction.csv").exists()
