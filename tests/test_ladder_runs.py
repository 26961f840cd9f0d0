"""campaign ladder on the real binary: a small smoke ladder planned, run and analysed; run again it only analyses;
planned for SLURM, submitted to the real one-node SLURM and analysed after."""
from __future__ import annotations

import math

import pandas as pd
import pytest

from cli.campaign import main
from campaign.layout import CampaignLayout
from campaign.running.state import DONE
from campaign.running.recovery import read_state
from campaign.scheduling.submissions import read_submissions
from studies.rungs import LADDER_COLUMNS

#: a smoke scene with enough frames for a W^3 slope, made cheap by a long timestep (0.5 t_R: the production
#: limit, measured stable in docs/fidelity.md): about 3 s of CPU a run
BASE = ('preset = "smoke"\nshake_s = 0.25\nframes_per_period = 4\ntimestep_rayleigh_fraction = 0.5\n'
        'youngs_modulus_pa = 5e6\n[grid]\n'
        'amplitude_mm = [0.39]\nfrequency_hz = [28]\nsection_mm2 = [10]\n')
ARGS = ["--point", "0.39,28,10", "--knob", "timestep_rayleigh_fraction=0.35", "--knob", "youngs_modulus_pa=2e6",
        "--knob", "transient_tolerance=0.05", "--knob", "fit_window=0.5", "--replicates", "2"]


@pytest.fixture(scope="module")
def ladder(tmp_path_factory: pytest.TempPathFactory) -> tuple[CampaignLayout, list[str], int]:
    folder = tmp_path_factory.mktemp("ladder")
    (folder / "base.toml").write_text(BASE)
    argv = ["ladder", str(folder / "base.toml"), *ARGS, "--out", str(folder / "lad"), "--jobs", "2"]
    code = main(argv)
    return CampaignLayout(folder / "lad"), argv, code


@pytest.mark.liggghts
def test_a_smoke_ladder_runs_and_writes_one_row_per_rung(ladder):
    layout, _argv, code = ladder
    assert code == 0
    table = pd.read_csv(layout.ladder_table)
    assert list(table.columns) == LADDER_COLUMNS
    rungs = list(zip(table["knob"], table["value"].astype(str)))
    assert rungs == [("timestep_rayleigh_fraction", "0.35"), ("timestep_rayleigh_fraction", "0.5"),
                     ("youngs_modulus_pa", "2000000.0"), ("youngs_modulus_pa", "5000000.0"),
                     ("transient_tolerance", "0.02"), ("transient_tolerance", "0.05"),
                     ("fit_window", "0.5"), ("fit_window", "1.0"), ("model", "continuum"), ("model", "dem")]
    dem = table[table["knob"] != "model"]
    assert (dem["replicates"] == 2).all() and dem["mu_eff"].between(0.4, 1.1).all() and (dem["mu_eff_sd"] > 0).all()
    # the faithful rungs: the shorter timestep, the stiffer grains, the strict cut, the whole window, the DEM
    faithful = table[table["faithful"]]
    assert list(zip(faithful["knob"], faithful["value"].astype(str))) == [
        ("timestep_rayleigh_fraction", "0.35"), ("youngs_modulus_pa", "5000000.0"), ("transient_tolerance", "0.02"),
        ("fit_window", "1.0"), ("model", "dem")]
    assert (faithful["mu_error"] == 0).all()
    for _, row in table.iterrows():
        ref = faithful[faithful["knob"] == row["knob"]].iloc[0]
        assert row["mu_error"] == pytest.approx(row["mu_eff"] - ref["mu_eff"], abs=1e-5)
        assert row["significant"] == (abs(row["mu_error"]) > 2 * row["mu_error_sd"])
    # costs: CPU seconds; the shorter timestep costs more, the continuum model almost nothing
    cost = dict(zip(rungs, table["core_s"]))
    assert cost[("timestep_rayleigh_fraction", "0.35")] > 1.2 * cost[("timestep_rayleigh_fraction", "0.5")]
    assert cost[("model", "continuum")] < 0.1 * cost[("model", "dem")]
    # an analysis rung costs the base rung's DEM runs it re-analyses
    assert all(cost[(k, v)] == cost[("model", "dem")] for k, v in rungs if k in ("transient_tolerance", "fit_window"))
    continuum = table[table["value"] == "continuum"].iloc[0]
    assert continuum["replicates"] == 1 and continuum["mu_eff"] == pytest.approx(0.70, abs=0.01)
    assert layout.ladder_chart(".png").stat().st_size > 10_000 and layout.ladder_chart(".svg").is_file()


@pytest.mark.liggghts
def test_analysis_rungs_start_no_run_and_name_no_run_id(ladder):
    layout, _argv, _code = ladder
    ids = layout.run_ids()
    assert len(ids) == 6 and not any("tol" in i or "window" in i or "fit" in i for i in ids)
    assert sorted(p.name for p in layout.runs_dir.iterdir()) == sorted(ids)
    for variant in ("tol0.05", "window0.5"):
        rows = pd.read_csv(layout.results_table_for(variant))
        base = [i for i in ids if "timestep" not in i and "youngs" not in i]
        assert sorted(rows["run_id"]) == sorted(base)  # the base rung's runs, re-analysed
    window = pd.read_csv(layout.results_table_for("window0.5"))
    full = pd.read_csv(layout.results_table).set_index("run_id").loc[window["run_id"]]
    assert (window["n_frames_fitted"].to_numpy() < full["n_frames_fitted"].to_numpy()).all()


@pytest.mark.liggghts
def test_running_the_command_again_on_a_finished_ladder_only_analyses_it(ladder, capsys):
    layout, argv, _code = ladder
    before = {r: read_state(layout.run(r)) for r in layout.run_ids()}
    assert all(s.state == DONE for s in before.values())
    table_before = pd.read_csv(layout.ladder_table)
    capsys.readouterr()
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "unchanged" in out and "new 0" in out
    assert {r: read_state(layout.run(r)) for r in layout.run_ids()} == before  # no run started again
    pd.testing.assert_frame_equal(pd.read_csv(layout.ladder_table).drop(columns=["core_s"]),
                                  table_before.drop(columns=["core_s"]))


@pytest.mark.slurm
@pytest.mark.liggghts
def test_a_ladder_planned_for_slurm_is_submitted_and_then_analysed(slurm_cluster, tmp_path, capsys):
    from test_slurm_real import job_ended
    (tmp_path / "base.toml").write_text(BASE)
    argv = ["ladder", str(tmp_path / "base.toml"), "--point", "0.39,28,10", "--knob",
            "timestep_rayleigh_fraction=0.35", "--replicates", "1", "--out", str(tmp_path / "lad")]
    assert main([*argv, "--plan-only"]) == 0
    layout = CampaignLayout(tmp_path / "lad")
    assert all(read_state(layout.run(r)).state == "planned" for r in layout.run_ids())
    assert not layout.ladder_table.exists()
    capsys.readouterr()
    assert main(["submit", str(layout.root)]) == 0
    (submission,) = read_submissions(layout)
    job_ended(layout, submission.job_id, 2)
    capsys.readouterr()
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "was submitted to a scheduler (scheduler.json): its runs are followed there, not run here" in out
    table = pd.read_csv(layout.ladder_table)
    assert list(table["knob"]) == ["timestep_rayleigh_fraction"] * 2 + ["model"] * 2
    assert (table.loc[table["knob"] != "model", "replicates"] == 1).all()


@pytest.mark.slurm
@pytest.mark.liggghts
def test_a_ladder_with_backend_slurm_plans_submits_waits_and_analyses_in_one_command(slurm_cluster, tmp_path, capsys):
    (tmp_path / "base.toml").write_text(BASE)
    argv = ["ladder", str(tmp_path / "base.toml"), "--point", "0.39,28,10", "--knob",
            "timestep_rayleigh_fraction=0.35", "--replicates", "1", "--out", str(tmp_path / "lad"),
            "--backend", "slurm"]
    assert main(argv) == 0
    layout = CampaignLayout(tmp_path / "lad")
    (submission,) = read_submissions(layout)
    assert submission.backend == "slurm" and sorted(submission.tasks.values()) == sorted(layout.run_ids())
    assert all(read_state(layout.run(r)).state == DONE for r in layout.run_ids())  # waited for every run
    table = pd.read_csv(layout.ladder_table)
    assert list(table["knob"]) == ["timestep_rayleigh_fraction"] * 2 + ["model"] * 2
    assert table.loc[table["knob"] != "model", "mu_eff"].between(0.4, 1.1).all()
    capsys.readouterr()
    assert main(argv) == 0  # run again: nothing is queued, the analysis is the same
    assert len(read_submissions(layout)) == 1
    assert all(math.isfinite(v) for v in table["core_s"])
