"""Seed replicates of one point on the real binary stay inside the reported per-run error bars.

The scene: the smoke box (8 mm) with a thicker layer, S = 20 mm2 (744 grains, 8 d deep when the box
is removed, 4 d at the end), shaken 0.25 s (7 periods, 4 frames each) at a = 0.39 mm, f = 28 Hz: about
18 s of one core per run, 8 runs on 2 cores in about 80 s. Every replicate gives a mu_eff; most are
flagged not_linear, because the W^3 slope falls 15-30% while this thin layer spreads (the smoke-scale
layer is the DEM's thin-layer regime; the demo scale is mostly ok).

The statistic is ``r = sd / rms``: the sample standard deviation of mu_eff between the replicates over
the root-mean-square of their per-run bars. If the bars are honest, ``(n - 1) r^2`` is about
chi-square with ``n - 1`` degrees of freedom, so with n = 8 the sd alone is uncertain by about 27%:

* the test asks ``r <= 1.5``. For honest bars that fails with probability P(chi2_7 > 15.75) = 2.8%;
  measured, these bars give r = 0.82 on 12 replicates (0.87 on the first 8), where it fails with
  probability P(chi2_7 > 7 (1.5/0.85)^2) = 0.3%. Bars 3 times too small (the old bootstrap's on the
  demo were 2-5 times) pass it with probability P(chi2_7 < 7 (1.5/2.5)^2) = 7%.
* the test asks ``r > 0.3``: bars more than 3 times too large would not be useful. It fails for
  r = 0.85 with probability P(chi2_7 < 0.87) = 0.3%.
* every bar is at most 0.05 (measured: 0.007-0.020).

The same seeds give the same runs (LIGGGHTS is deterministic), so the outcome is fixed; these
probabilities say how much margin the criteria leave, so that a harmless change of the analysis
or of the binary does not flip it. Measured on the demo scene (tests cannot afford it): 24
replicates at a = 0.39 mm, r = 0.99 (docs/results.md).
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from cli.campaign import main as campaign
from campaign.layout import CampaignLayout
from cli.postprocess import main as postprocess
from postprocess.spreading import USABLE_FLAGS
from specs import write_spec

pytestmark = [pytest.mark.liggghts, pytest.mark.slow]

REPLICATES = 8
SCENE = {"preset": "smoke", "shake_s": 0.25, "settle_s": 0.12, "tray_length_mm": 40.0, "frames_per_period": 4}
GRID = {"amplitude_mm": [0.39], "frequency_hz": [28.0], "section_mm2": [20.0], "seed": list(range(REPLICATES))}


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.fixture(scope="session")
def replicates(tmp_path_factory: pytest.TempPathFactory) -> CampaignLayout:
    folder = tmp_path_factory.mktemp("replicates")
    spec = write_spec(folder, GRID, **SCENE)
    out = folder / "camp"
    assert campaign(["plan", str(spec), "--out", str(out)]) == 0
    assert campaign(["run", str(out), "--jobs", "2"]) == 0
    assert postprocess([str(out)]) == 0
    return CampaignLayout(out)


def test_replicates_scatter_within_the_per_run_bars(replicates: CampaignLayout) -> None:
    rows = _rows(replicates.results_table)
    assert len(rows) == REPLICATES
    assert all(row["flag"] in USABLE_FLAGS for row in rows), [(r["seed"], r["flag"], r["reason"]) for r in rows]
    mu = np.array([float(r["mu_eff"]) for r in rows])
    bars = np.array([float(r["mu_eff_stderr"]) for r in rows])
    sd, rms = float(np.std(mu, ddof=1)), float(np.sqrt(np.mean(bars**2)))
    assert 0.3 < sd / rms <= 1.5, (sd, rms, mu.tolist(), bars.tolist())
    assert np.all(bars <= 0.05) and np.all(bars > 0), bars.tolist()
    assert 0.5 < float(mu.mean()) < 0.8  # this scene's mu_eff: 0.64 on 12 replicates


def test_points_csv_combines_the_replicates(replicates: CampaignLayout) -> None:
    (point,) = _rows(replicates.points_table)
    runs = _rows(replicates.results_table)
    mu = np.array([float(r["mu_eff"]) for r in runs])
    bars = np.array([float(r["mu_eff_stderr"]) for r in runs])
    assert int(point["n_runs"]) == int(point["n"]) == REPLICATES
    assert point["seeds"] == " ".join(str(s) for s in range(REPLICATES))
    assert float(point["mu_eff_mean"]) == pytest.approx(float(mu.mean()), rel=1e-8)
    assert float(point["mu_eff_sd"]) == pytest.approx(float(np.std(mu, ddof=1)), rel=1e-8)
    assert float(point["mu_eff_sem"]) == pytest.approx(float(np.std(mu, ddof=1)) / math.sqrt(REPLICATES), rel=1e-8)
    assert float(point["mu_eff_stderr_mean"]) == pytest.approx(float(bars.mean()), rel=1e-8)
    assert float(point["scatter_ratio"]) == pytest.approx(float(np.std(mu, ddof=1) / np.sqrt(np.mean(bars**2))),
                                                         rel=1e-8)
    assert float(point["amplitude_m"]) == pytest.approx(0.39e-3)
    assert set(point["run_ids"].split()) == {r["run_id"] for r in runs}


def test_the_section_is_that_of_the_compacted_layer(replicates: CampaignLayout) -> None:
    """The poured layer compacts while it shakes: S of the fitted frames is smaller than the first frame's."""
    rows = _rows(replicates.results_table)
    start = np.array([float(r["packing_fraction_start"]) for r in rows])
    fitted = np.array([float(r["packing_fraction"]) for r in rows])
    assert float(np.mean(fitted - start)) > 0.003  # measured: +0.008 on average (0.561 -> 0.569)
    assert float(np.mean([float(r["mu_sys_section"]) for r in rows])) > 0  # the loose pour's larger S: larger mu
    for row in rows:
        assert row["packing_source"] == "fitted_frames"
        assert abs(float(row["volume_drift"])) < 1e-9  # no grain lost
        assert float(row["section_m2"]) == pytest.approx(float(row["section_start_m2"]) * float(
            row["packing_fraction_start"]) / float(row["packing_fraction"]), rel=0.01)


#: The inner state's numbers whose bars the replicates check (docs/results.md, "The inner state's bars against seed
#: replicates"; measured: docs/inner/replicates.csv). The bars of K_core, K_mid and R add a run-to-run term measured
#: on this scene (postprocess.inner.RUN_SCATTER): without it their r was 1.45, 2.27 and 1.85; the others are the
#: jackknife over periods alone (measured r 0.51-1.03).
INNER_BARS = ("stress_ratio_core", "stress_ratio_mid", "response_factor", "response_factor_phase", "slip_share_contact",
              "floor_friction_accelerating", "floor_friction_decelerating", "floor_friction_loop_area",
              "closure_leftover")


def test_the_inner_states_bars_hold_against_the_replicates(replicates: CampaignLayout) -> None:
    """The same statistic r = sd / rms bar and the same bounds as mu_eff's, for K, R, the slip, the loop and the
    closure's leftover (each window holds the last 4 periods of the 7)."""
    rows = _rows(replicates.results_table)
    assert all(row["inner_flag"] == "ok" and int(row["inner_periods"]) == 4 for row in rows), \
        [(r["seed"], r["inner_flag"], r["inner_reason"]) for r in rows]
    for name in INNER_BARS:
        values = np.array([float(r[name]) for r in rows])
        bars = np.array([float(r[f"{name}_stderr"]) for r in rows])
        sd, rms = float(np.std(values, ddof=1)), float(np.sqrt(np.mean(bars**2)))
        print(f"{name}: mean {values.mean():.4f}, sd {sd:.4f}, rms bar {rms:.4f}, r {sd / rms:.2f}")
        assert np.all(np.isfinite(values)) and np.all(bars > 0), (name, values.tolist(), bars.tolist())
        assert 0.3 < sd / rms <= 1.5, (name, sd, rms, values.tolist(), bars.tolist())
    k = np.array([float(r["stress_ratio_core"]) for r in rows])
    assert 0.35 < k.mean() < 0.55  # measured 0.45: far from the paper's isotropic 1


LOW_ROLLING = 0.05  # against the default 0.2


@pytest.fixture(scope="session")
def low_rolling(tmp_path_factory: pytest.TempPathFactory) -> CampaignLayout:
    """The same scene and seeds 0-2 with rolling_friction = 0.05 (3 runs, about 30 s on 2 cores)."""
    folder = tmp_path_factory.mktemp("low-rolling")
    spec = write_spec(folder, {**GRID, "seed": [0, 1, 2]}, **SCENE, rolling_friction=LOW_ROLLING)
    out = folder / "camp"
    assert campaign(["plan", str(spec), "--out", str(out)]) == 0
    assert campaign(["run", str(out), "--jobs", "2"]) == 0
    assert postprocess([str(out), "--no-3d"]) == 0
    return CampaignLayout(out)


def test_rolling_friction_moves_mu_eff_far_beyond_the_seed_scatter(replicates: CampaignLayout,
                                                                   low_rolling: CampaignLayout) -> None:
    """docs/scene.md's numbers: mu_eff 0.644 (8 seeds, sd 0.008) at the default 0.2, 0.468 (3 seeds, sd 0.014) at 0.05."""
    default = np.array([float(r["mu_eff"]) for r in _rows(replicates.results_table)])
    low_rows = _rows(low_rolling.results_table)
    assert all(row["flag"] in USABLE_FLAGS for row in low_rows), [(r["seed"], r["flag"]) for r in low_rows]
    low = np.array([float(r["mu_eff"]) for r in low_rows])
    assert low.max() < default.min()  # every seed, not only the means
    shift = float(default.mean() - low.mean())
    assert 0.12 < shift < 0.25, (default.tolist(), low.tolist())  # measured 0.17
    assert shift > 8 * float(np.std(default, ddof=1)), "far beyond the seeds' scatter"
    assert 0.60 < float(default.mean()) < 0.68 and 0.42 < float(low.mean()) < 0.52
