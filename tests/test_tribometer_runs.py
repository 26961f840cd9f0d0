"""The tribometer on the real binary: seed replicates stay inside their error bars, two tilts give one mu, the floor's
friction is another number; clumps run in both scenes with their mass and section those of the grains' real volume.

The scene (:data:`SCENE`): the smoke tribometer, a layer 4 d high in a box 10 d x 3 d periodic in x and y (134
grains), settled 3 periods and shaken 24 at a = 0.39 mm, f = 28 Hz, tilt 0.05: about 6 s of one core a run. The
replicates are seeds 16-23, which the error model's calibration (seeds 0-15 of the same scene, docs/results.md) did
not use, so that the test confirms it rather than repeats it. The statistic is the replicate test's
(tests/test_replicates.py): ``r = sd(mu) / rms(bar)`` with ``0.3 < r <= 1.5`` (for honest bars and n = 8 it fails
with probability 2.8%), every bar at most 0.06; the per-period error alone (``mu_stat_stderr``) is printed beside it.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from campaign.layout import CampaignLayout
from cli.campaign import main as campaign
from cli.postprocess import main as postprocess
from physics.clumps import sphere_radius_over_diameter
from postprocess.spreading import USABLE_FLAGS
from specs import write_spec

pytestmark = [pytest.mark.liggghts, pytest.mark.slow]

SCENE = {"preset": "smoke", "scene": "tribometer", "layer_height_d": 4.0, "tribometer_shake_periods": 24}
POINT = {"amplitude_mm": [0.39], "frequency_hz": [28.0]}
SEEDS = list(range(16, 24))
LOW_TILT_SEEDS = [16, 17, 18, 19]


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def _campaign(folder: Path, grid: dict, **keys) -> CampaignLayout:
    folder.mkdir(parents=True, exist_ok=True)
    spec = write_spec(folder, grid, **keys)
    out = folder / "camp"
    assert campaign(["plan", str(spec), "--out", str(out)]) == 0
    assert campaign(["run", str(out), "--jobs", "1"]) == 0
    assert postprocess([str(out), "--no-3d"]) == 0
    return CampaignLayout(out)


@pytest.fixture(scope="session")
def replicates(tmp_path_factory: pytest.TempPathFactory) -> CampaignLayout:
    return _campaign(tmp_path_factory.mktemp("tribometer"), {**POINT, "seed": SEEDS}, **SCENE)


@pytest.fixture(scope="session")
def low_tilt(tmp_path_factory: pytest.TempPathFactory) -> CampaignLayout:
    return _campaign(tmp_path_factory.mktemp("tribometer-tilt"), {**POINT, "seed": LOW_TILT_SEEDS}, **SCENE,
                     tilt=0.03)


def test_replicates_scatter_within_the_per_run_bars(replicates: CampaignLayout) -> None:
    rows = _rows(replicates.results_table)
    assert len(rows) == len(SEEDS)
    assert all(r["flag"] in USABLE_FLAGS for r in rows), [(r["seed"], r["flag"], r["reason"]) for r in rows]
    mu = np.array([float(r["mu_eff"]) for r in rows])
    bars = np.array([float(r["mu_eff_stderr"]) for r in rows])
    per_period = np.array([float(r["mu_stat_stderr"]) for r in rows])
    sd, rms = float(np.std(mu, ddof=1)), float(np.sqrt(np.mean(bars ** 2)))
    print(f"tribometer replicates: mu = {mu.mean():.3f}, sd {sd:.4f}, rms bar {rms:.4f} (ratio {sd / rms:.2f}); "
          f"per-period error alone: rms {np.sqrt(np.mean(per_period ** 2)):.4f} (ratio "
          f"{sd / np.sqrt(np.mean(per_period ** 2)):.2f})")
    assert 0.3 < sd / rms <= 1.5, (sd, rms, mu.tolist(), bars.tolist())
    assert np.all(bars <= 0.06) and np.all(per_period > 0) and np.all(per_period <= bars + 1e-12)
    assert 0.5 < float(mu.mean()) < 0.65  # seeds 0-15 of this scene: 0.566, sd 0.040


def test_the_drift_is_the_centre_of_mass_s_both_ways_and_mu_is_not_the_floor_s_friction(
        replicates: CampaignLayout) -> None:
    for row in _rows(replicates.results_table):
        assert row["drift_source"] == "strobe" and row["scene"] == "tribometer"
        assert float(row["drift_strobe_m_s"]) == pytest.approx(float(row["drift_velocity_m_s"]), rel=0.01)
        assert 2 <= int(row["transient_periods"]) <= 10 and int(row["n_periods"]) == 24
        assert float(row["basal_fz_over_weight"]) == pytest.approx(1.0, abs=0.005)
        assert float(row["basal_balance_rms"]) < 0.05  # the tilt closes the momentum balance
        assert 0.33 < float(row["basal_friction"]) < 0.47 < float(row["mu_eff"]) + 0.03
        assert row["basal_flag"] in ("disagrees", "ok") and "mu from the drift" in row["basal_reason"] or \
            row["basal_flag"] == "ok"
    flags = [r["basal_flag"] for r in _rows(replicates.results_table)]
    assert flags.count("disagrees") >= 6  # the drift's mu (0.57) is not the floor's friction (0.41)


def test_points_csv_combines_the_tribometer_s_replicates(replicates: CampaignLayout) -> None:
    (point,) = _rows(replicates.points_table)
    runs = _rows(replicates.results_table)
    mu = np.array([float(r["mu_eff"]) for r in runs])
    assert int(point["n"]) == len(SEEDS) and float(point["mu_eff_mean"]) == pytest.approx(mu.mean(), rel=1e-8)
    # a one-point campaign: its planned H does not vary between points, so it is no column (docs/results.md)
    assert point["planned_section_m2"] == "" and "layer_height_m" not in point
    assert float(point["basal_friction_mean"]) == pytest.approx(np.mean([float(r["basal_friction"]) for r in runs]))
    assert float(point["drift_mean_m_s"]) > 0 and float(point["height_mean_m"]) == pytest.approx(1.2e-3, rel=0.1)


def test_two_tilts_give_one_mu_within_their_errors(replicates: CampaignLayout, low_tilt: CampaignLayout) -> None:
    """Linear response: tilt 0.03 (4 seeds) against 0.05 (8 seeds) at one point; the drift scales with the tilt."""
    at = {}
    for layout, tilt in ((low_tilt, 0.03), (replicates, 0.05)):
        rows = _rows(layout.results_table)
        assert all(r["flag"] in USABLE_FLAGS for r in rows), [(r["seed"], r["flag"], r["reason"]) for r in rows]
        mu = np.array([float(r["mu_eff"]) for r in rows])
        at[tilt] = (float(mu.mean()), float(np.std(mu, ddof=1) / math.sqrt(mu.size)),
                    float(np.mean([float(r["drift_m_s"]) for r in rows])))
    (mu_low, sem_low, v_low), (mu_high, sem_high, v_high) = at[0.03], at[0.05]
    print(f"tilt 0.03: mu = {mu_low:.3f} +/- {sem_low:.3f}; tilt 0.05: mu = {mu_high:.3f} +/- {sem_high:.3f}")
    assert abs(mu_low - mu_high) < 2.5 * math.hypot(sem_low, sem_high)
    assert 0.4 < v_low / v_high < 0.8  # 0.6 at linear order


@pytest.fixture(scope="session")
def clumps(tmp_path_factory: pytest.TempPathFactory) -> dict[str, CampaignLayout]:
    """A 2-clump tribometer (12 periods) and a 2-clump droplet (0.08 s of shaking): about 15 s of one core each."""
    folder = tmp_path_factory.mktemp("clumps")
    tribo = _campaign(folder / "tribometer", {**POINT, "seed": [0]}, **{**SCENE, "tribometer_shake_periods": 12},
                      grain_shape="clump2")
    droplet = _campaign(folder / "droplet", {**POINT, "section_mm2": [10.0]}, preset="smoke", shake_s=0.08,
                        grain_shape="clump2")
    return {"tribometer": tribo, "droplet": droplet}


def _bodies(layout: CampaignLayout) -> tuple[np.ndarray, np.ndarray, float]:
    """The last frame's clumps: each body's volume-equivalent diameter (from its spheres' radius) and LIGGGHTS' mass
    of it, and the frame's volume counted by the spheres' shares."""
    (run_id,) = layout.run_ids()
    dump = layout.run(run_id).dump_files()[-1]
    lines = dump.read_text().splitlines()
    columns = lines[8].split()[2:]
    data = np.array([line.split() for line in lines[9:]], dtype=float)
    col = {c: data[:, columns.index(c)] for c in ("mol", "radius", "mass", "f_volumeweight_ms")}
    bodies, first = np.unique(col["mol"], return_index=True)
    diameter = col["radius"][first] / sphere_radius_over_diameter(2)
    return diameter, col["mass"][first], float((col["mass"] * col["f_volumeweight_ms"]).sum() / 2650.0)


def test_a_clump_s_mass_is_its_grain_s_real_volume(clumps: dict[str, CampaignLayout]) -> None:
    for name, layout in clumps.items():
        diameter, mass, shared = _bodies(layout)
        real = np.pi / 6 * diameter ** 3  # a clump's union of spheres has the volume of its grain, pi D^3/6
        assert mass / 2650.0 == pytest.approx(real, rel=3e-3), name  # LIGGGHTS' Monte Carlo mass, 1e6 tries
        assert shared == pytest.approx(real.sum(), rel=3e-3), name  # the spheres' shares add up to the grains' volume
        (state,) = [layout.run(r) for r in layout.run_ids()]
        assert "done" in state.state.read_text()


def test_clump_runs_postprocess_with_the_real_volume(clumps: dict[str, CampaignLayout]) -> None:
    (tribo,) = _rows(clumps["tribometer"].results_table)
    assert tribo["flag"] in USABLE_FLAGS and tribo["drift_source"] == "velocity" and tribo["grain_shape"] == "clump2"
    assert 0.4 < float(tribo["mu_eff"]) < 0.8 and 0.5 < float(tribo["packing_fraction"]) < 0.66
    diameter, _mass, _shared = _bodies(clumps["tribometer"])
    assert float(tribo["layer_mass_kg"]) == pytest.approx(2650.0 * np.pi / 6 * (diameter ** 3).sum(), rel=3e-3)
    (droplet,) = _rows(clumps["droplet"].results_table)
    (run_id,) = clumps["droplet"].run_ids()
    frames = _rows(clumps["droplet"].results_for_run(run_id).spreading)
    diameter, _mass, _shared = _bodies(clumps["droplet"])
    assert float(frames[-1]["grain_volume_m3"]) == pytest.approx(np.pi / 6 * (diameter ** 3).sum(), rel=3e-3)
    assert int(frames[-1]["n_grains"]) == diameter.size
    # S and the packing of the grains' real volume: the spheres' summed volume would read them 1.185 times larger
    assert 0.5 < float(droplet["packing_fraction_start"]) < 0.62
    assert float(droplet["section_start_m2"]) == pytest.approx(10e-6, rel=0.05)
    assert float(droplet["overlap_p99_d"]) < 0.02  # a clump's own spheres are no contact
