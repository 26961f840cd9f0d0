"""``campaign calibrate`` on the continuum model, the zero-cost rung: the loop recovers a known law within its stated
2 sigma, says so when the target is out of reach, resumes after SIGKILL (in the middle of a batch, and between the
ledger and the sampler) to the posterior an unkilled calibration reaches, and refuses bad input before anything runs.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from campaign.errors import SpecError
from cli.campaign import main as campaign
from studies.calibration_study import CalibrationWords, prepare, run_calibration
from studies.calibrate import calibrate

ROOT = Path(__file__).resolve().parents[1]
PARAMS = ("mu_0=0.1:0.8", "n_grains=1:20")


@pytest.fixture
def spec(tmp_path: Path) -> Path:
    path = tmp_path / "spec.toml"
    path.write_text('preset = "smoke"\n[grid]\namplitude_mm = [0.39]\nfrequency_hz = [28]\nsection_mm2 = [10]\n')
    return path


def words(spec: Path, out: Path, **changes) -> CalibrationWords:
    base = dict(spec=spec, target="paper", params=PARAMS, budget_core_hours=1.0, out=out, model="continuum",
                continuum_noise=0.01, batch=8, seeds=2, max_batches=5)
    base.update(changes)
    return CalibrationWords(**base)


def test_the_loop_recovers_the_papers_law_within_its_stated_two_sigma(spec: Path, tmp_path: Path):
    study = run_calibration(words(spec, tmp_path / "out", max_batches=12), say=lambda m: None)
    posterior = study.result.posterior
    assert posterior is not None and study.verdict.reproduced
    truth = np.array([0.37, 7.8])
    assert np.all(np.abs(posterior.mean - truth) <= 2 * posterior.sd), (posterior.mean, posterior.sd)
    assert all(posterior.identified) and posterior.sd[0] < 0.05 and posterior.sd[1] < 2.0
    assert study.result.stop_reason.startswith("stable, then refined")
    assert list(study.result.batches["kind"])[-1] == "refine"
    paths = study.result.paths
    summary = json.loads(paths.summary.read_text())
    assert summary["reproduced"] and summary["posterior"]["correlation"][0][1] > 0.5  # mu_0 and N trade off
    assert "not spec keys: nothing to paste" in paths.fragment.read_text()
    assert paths.figure.with_suffix(".png").stat().st_size > 20_000
    ledger = paths.evaluations.read_text().splitlines()
    assert len(ledger) - 1 == len(study.result.batches) * 8 * 5 * 2  # points x conditions x seeds


def test_a_target_out_of_the_box_is_reported_out_of_reach_with_the_best_compromise(spec: Path, tmp_path: Path):
    study = run_calibration(words(spec, tmp_path / "out", params=("mu_0=0.5:0.8", "n_grains=1:20"), max_batches=6),
                            say=lambda m: None)
    assert not study.verdict.reproduced
    assert study.verdict.headline.startswith("OUT OF THE SCENE'S REACH")
    assert "Best compromise: mu_0 = 0.5" in study.verdict.headline
    assert "not a fit" in study.result.paths.fragment.read_text()


RESUMED = """
import os, signal, sys
from pathlib import Path
sys.path.insert(0, {root!r}); sys.path.insert(0, {tests!r})
from test_calibrate import words
from studies.calibration_study import prepare
from studies.calibrate import calibrate
import studies.calibration_sampler as sampler_module
request, evaluator = prepare(words(Path({spec!r}), Path({out!r})), say=lambda m: None)
kill = {kill!r}
if kill == "mid-batch":
    inner = evaluator.evaluate
    def evaluate(points, earlier):
        if len(earlier) >= 2 * request.batch_size:   # batch 2: evaluate, then die before anything is recorded
            inner(points[:3], earlier)
            os.kill(os.getpid(), signal.SIGKILL)
        return inner(points, earlier)
    evaluator.evaluate = evaluate
else:
    tell = sampler_module.CmaSampler.tell
    def told(self, asked, values):
        if self.told == 3:                           # batch 3 is in the ledger, the sampler not told
            os.kill(os.getpid(), signal.SIGKILL)
        return tell(self, asked, values)
    sampler_module.CmaSampler.tell = told
calibrate(request, evaluator, Path({out!r}), say=lambda m: None)
"""


@pytest.mark.parametrize("kill", ["mid-batch", "between-ledger-and-sampler"])
def test_a_calibration_killed_with_sigkill_resumes_to_the_posterior_of_an_unkilled_one(spec: Path, tmp_path: Path,
                                                                                         kill: str):
    reference = calibrate(*prepare(words(spec, tmp_path / "unkilled"), say=lambda m: None), tmp_path / "unkilled",
                          say=lambda m: None)
    out = tmp_path / "killed"
    script = RESUMED.format(root=str(ROOT), tests=str(ROOT / "tests"), spec=str(spec), out=str(out), kill=kill)
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(script)], capture_output=True, text=True,
                          env={**os.environ, "OPENBLAS_NUM_THREADS": "1"}, timeout=300)
    assert done.returncode == -signal.SIGKILL, done.stderr
    paths = reference.paths.__class__(out / "calibration")
    finished = {int(line.split(",")[0]) for line in paths.evaluations.read_text().splitlines()[1:]}
    asked = sorted(p.name for p in paths.batches_dir.iterdir())
    if kill == "mid-batch":
        assert finished == {0, 1} and asked == ["000.json", "001.json", "002.json"], "killed inside batch 2"
    else:
        assert finished == {0, 1, 2, 3}
    resumed = calibrate(*prepare(words(spec, out), say=lambda m: None), out, say=lambda m: None)
    assert resumed.posterior is not None and reference.posterior is not None
    np.testing.assert_array_equal(resumed.posterior.mean, reference.posterior.mean)
    np.testing.assert_array_equal(resumed.posterior.cov, reference.posterior.cov)
    ledgers = [pd.read_csv(folder / "calibration" / "evaluations.csv").drop(columns="core_s")
               for folder in (out, tmp_path / "unkilled")]
    pd.testing.assert_frame_equal(*ledgers)  # the same points, values and seeds (only the CPU seconds differ)


def test_a_resumed_calibration_must_be_asked_the_same_but_may_have_more_budget(spec: Path, tmp_path: Path):
    out = tmp_path / "out"
    run_calibration(words(spec, out, max_batches=3), say=lambda m: None)
    again = run_calibration(words(spec, out, max_batches=4, budget_core_hours=2.0), say=lambda m: None)
    assert len(again.result.batches) == 4
    with pytest.raises(SpecError, match=r"holds a calibration asked differently \(batch_size: recorded 8, now 6\)"):
        calibrate(*prepare(words(spec, out, batch=6), say=lambda m: None), out, say=lambda m: None)


@pytest.mark.parametrize("changes, match", [
    ({"params": ("mu_zero=0.1:0.8",)}, r"--param mu_zero: the continuum rung varies the paper's law.*mu_inf, mu_0"),
    ({"params": ("mu_0=0.1:3",)}, r"--param mu_0=0.1:3 is outside the allowed range 0.05 <= mu_0 <= 2"),
    ({"params": ("mu_0=0.1",)}, r"--param 'mu_0=0.1' must be NAME=LO:HI"),
    ({"model": "dem", "params": ("rolling_fiction=0:0.3",), "target": "runs:{out}"},
     r"--param rolling_fiction: unknown spec key; did you mean 'rolling_friction'"),
    ({"model": "dem", "params": ("rolling_friction=0:1.5",), "target": "runs:{out}"},
     r"--param rolling_friction HI = 1.5 is out of range: allowed 0 <= rolling_friction <= 1.*give --param "
     r"rolling_friction=LO:HI inside"),
    ({"model": "dem", "params": ("frame=0:1",), "target": "runs:{out}"}, r"--param frame: a choice of words"),
    ({"target": "experiment"}, r"--target 'experiment': unknown target 'experiment'"),
    ({"heights": "0.5,4"}, r"--heights 0.5 is out of range: allowed 1 <= H <= 100 grain diameters"),
    ({"seeds": 0}, r"--seeds 0 must be a whole number from 1 to 50"),
])
def test_bad_input_is_refused_naming_the_field_the_value_and_the_allowed_range(spec: Path, tmp_path: Path,
                                                                              changes, match):
    target_dir = tmp_path / "target"
    (target_dir / "results").mkdir(parents=True)
    (target_dir / "results" / "runs.csv").write_text(
        "run_id,amplitude_m,frequency_hz,planned_section_m2,mu_eff,flag,grain_diameter_m\n"
        "a,0.00039,28,1e-05,0.6,ok,0.0003\nb,0.00039,28,1e-05,0.62,ok,0.0003\n")
    changes = {k: (v.format(out=target_dir) if isinstance(v, str) else v) for k, v in changes.items()}
    with pytest.raises(SpecError, match=match):
        prepare(words(spec, tmp_path / "out", **changes), say=lambda m: None)
    assert not (tmp_path / "out").exists(), "nothing is written before the input is checked"


def test_the_command_line_calibrates_and_names_a_bad_option_in_one_line(spec: Path, tmp_path: Path, capsys):
    out = tmp_path / "out"
    argv = ["calibrate", str(spec), "--target", "paper", "--param", "mu_0=0.1:0.8", "--budget", "1", "--out",
            str(out), "--model", "continuum", "--batch", "6", "--max-batches", "3"]
    assert campaign(argv) == 0
    printed = capsys.readouterr().out
    assert "mu_0 = 0.3" in printed and "fragment.toml" in printed
    assert campaign(argv[:-2] + ["--max-batches", "0"]) == 2
    assert "--max-batches 0 must be a whole number from 1 to 200" in capsys.readouterr().err
