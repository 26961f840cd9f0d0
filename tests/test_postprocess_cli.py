"""`postprocess DIR` and `postprocess profiles FILE`: outputs, incrementality, and every bad input's message."""
from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cli.campaign import main as campaign_main
from campaign.layout import CampaignLayout
from physics import continuum
from physics.grid import cell_centres
from cli.postprocess import main
from physics.frictionlaws import ExponentialHeightFriction
from specs import write_spec

D = 300e-6
A_MM, F_HZ, S = 0.39, 28.0, 90e-6
LAW = ExponentialHeightFriction(mu_inf=0.62, mu_0=0.37, n_grains=7.8, grain_diameter_m=D)
RUN_COLUMNS = ["run_id", "seed", "amplitude_m", "frequency_hz", "section_m2", "gamma", "inertial_number",
               "w3_slope_m3_s", "w3_slope_stderr", "fit_r2", "mu_eff", "mu_eff_stderr", "flag"]
SPREADING_COLUMNS = ["t_s", "width_m", "width_fit_m", "height_m", "section_m2", "residual_rms"]


@pytest.fixture(scope="module")
def measured_csv(tmp_path_factory) -> Path:
    """Laser-style profiles from the continuum model with mu(H) of Eq. (9), 2% noise, 1 mm samples."""
    x = cell_centres(0.15, 1500)
    times = np.linspace(0, 3, 81)
    pred = continuum.spread(x, continuum.roof_profile(x, 0.04, S), times, A_MM * 1e-3, F_HZ, friction=LAW)
    rng = np.random.default_rng(2)
    parts = []
    for t, h in zip(times, pred.height_m):
        sampled = h[::5]
        parts.append(pd.DataFrame({"t_s": t, "x_m": x[::5],
                                   "h_m": sampled + 0.02 * sampled.max() * rng.standard_normal(sampled.size)}))
    path = tmp_path_factory.mktemp("measured") / "profiles.csv"
    pd.concat(parts).to_csv(path, index=False)
    return path


def profiles_args(csv: Path, out: Path, *extra: str) -> list[str]:
    return ["profiles", str(csv), "--amplitude-mm", str(A_MM), "--frequency-hz", str(F_HZ), "--out", str(out), *extra]


def test_measured_profiles_give_mu_and_the_height_law(measured_csv, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(profiles_args(measured_csv, out)) == 0
    assert "ok: dW^3/dt =" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["flag"] == "ok"
    assert summary["w3_slope_m3_s"] > 0 and summary["fit_r2"] > 0.99
    law = summary["height_law"]
    assert law["free"] == ["mu_inf"] and law["mu_0"] == 0.37 and law["n_grains"] == 7.8
    assert law["mu_inf"] == pytest.approx(0.62, rel=0.05)  # the known mu_inf, through 2% noise
    # The paper-like case a free fit of mu_0, N and mu_inf diverges on (N to its bound, mu_inf to nonsense):
    # the law leaves N out with that reason, holds the paper's N, and then finds mu_0 and mu_inf.
    free = summary["law"]["attempts"][0]
    assert free["level"] == "free" and not free["accepted"] and "n_grains" in free["reason"]
    assert summary["law"]["level"] == "paper_n"
    assert summary["law"]["n_grains"]["status"] == "assumed" and "not pinned" in summary["law"]["n_grains"]["reason"]
    mu_0, mu_inf = summary["law"]["mu_0"], summary["law"]["mu_inf"]["profiles"]
    assert abs(mu_0["value"] - 0.37) < 3 * mu_0["stderr"] and abs(mu_inf["value"] - 0.62) < 3 * mu_inf["stderr"]
    local = pd.read_csv(out / "local_friction.csv")
    assert list(local.columns[:3]) == ["t_s", "height_m", "mu"]
    error = np.abs(local["mu"].to_numpy() / LAW(local["height_m"].to_numpy()) - 1)
    # local mu(H) follows the law through the noise (the first window starts where the roof has just become
    # the parabola, 0.4 tau, so it is the least adiabatic: 3.1% median)
    assert np.median(error) < 0.035 and error.max() < 0.1
    assert summary["mu_eff"] == pytest.approx(float(np.median(local["mu"])), rel=0.1)
    spreading = pd.read_csv(out / "spreading.csv")
    assert list(spreading.columns[:6]) == SPREADING_COLUMNS and len(spreading) == 81
    assert summary["residual_centre"] == pytest.approx(0.02, rel=0.3)  # the noise, not the shape


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "p.csv"
    path.write_text(text)
    return path


def _rows(n: int = 10, t: float = 0.0) -> str:
    return "".join(f"{t},{i * 1e-3},{1e-3 * (1 - ((i - n / 2) / n) ** 2)}\n" for i in range(n))


@pytest.mark.parametrize("text, message", [
    ("t_s,x_mm,h_m\n0,1,1\n", r"has no column 'x_m' \(it has t_s, x_mm, h_m\); the columns must be t_s \(s\), "
                              r"x_m \(m\), h_m \(m\): rename them, converting mm to m"),
    ("t_s,x_m,h_m\n" + _rows() + "0,abc,1\n", r"column 'x_m' holds 'abc' on data row 11, which is not a finite "
                                                r"number; fix or delete that row"),
    ("t_s,x_m,h_m\n" + _rows(t=-1.0), r"t_s = -1.0 s is negative; times are counted from the start of shaking"),
    ("t_s,x_m,h_m\n" + _rows(5), r"the profile at t_s = 0.0 s has 5 samples; each profile needs at least 8 x_m"),
    ("", r"is not a readable CSV .*give a CSV with a header line t_s,x_m,h_m"),
])
def test_bad_profiles_files_exit_2_with_the_reason(tmp_path, capsys, text, message):
    assert main(profiles_args(_write(tmp_path, text), tmp_path / "out")) == 2
    err = capsys.readouterr().err
    assert err.startswith("postprocess profiles: error: profiles file ")
    assert len(err.strip().splitlines()) == 1
    assert re.search(message, err), err


def test_a_missing_profiles_file(tmp_path, capsys):
    assert main(profiles_args(tmp_path / "none.csv", tmp_path / "out")) == 2
    assert "none.csv does not exist; give a CSV with columns t_s, x_m, h_m" in capsys.readouterr().err


@pytest.mark.parametrize("option, value, message", [
    ("--amplitude-mm", "-1", r"--amplitude-mm -1 is not allowed: allowed 0 < --amplitude-mm <= 5 mm \(the paper "
                             r"reaches 1 mm; .*\); e.g. --amplitude-mm 0.39"),
    ("--amplitude-mm", "-0.3", r"--amplitude-mm -0.3 is not allowed: allowed 0 < --amplitude-mm <= 5 mm"),
    ("--amplitude-mm", "nan", r"--amplitude-mm nan is not allowed: allowed 0 < --amplitude-mm <= 5 mm"),
    ("--frequency-hz", "0", r"--frequency-hz 0 is not allowed: allowed 1 <= --frequency-hz <= 200 Hz; "
                            r"e.g. --frequency-hz 28"),
    ("--grain-diameter-um", "-300", r"--grain-diameter-um -300 is not allowed: allowed 10 <= --grain-diameter-um "
                                    r"<= 10000 um; e.g. --grain-diameter-um 300"),
])
def test_bad_profiles_options_name_the_option_as_typed(measured_csv, tmp_path, capsys, option, value, message):
    args = profiles_args(measured_csv, tmp_path / "out")
    if option in args:
        args[args.index(option) + 1] = value
    else:
        args += [option, value]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err
    assert not (tmp_path / "out").exists()


def test_the_library_checks_the_profiles_options_too(measured_csv, tmp_path):
    from campaign.errors import SpecError
    from postprocess.measured import process_profiles

    with pytest.raises(SpecError, match=r"--amplitude-mm -1 is not allowed: allowed 0 < --amplitude-mm <= 5 mm"):
        process_profiles(measured_csv, -1e-3, F_HZ, tmp_path / "out")
    with pytest.raises(SpecError, match=r"--frequency-hz 500 is not allowed: allowed 1 <= --frequency-hz <= 200 Hz"):
        process_profiles(measured_csv, A_MM * 1e-3, 500.0, tmp_path / "out")


def test_a_missing_option(measured_csv, capsys):
    assert main(["profiles", str(measured_csv), "--amplitude-mm", "0.3"]) == 2
    err = capsys.readouterr().err
    assert "the following arguments are required: --frequency-hz, --out" in err
    assert "see `postprocess profiles --help`" in err


def test_a_folder_that_is_not_a_campaign(tmp_path, capsys):
    assert main([str(tmp_path)]) == 2
    assert f"{tmp_path} is not a planned campaign (no manifest.csv)" in capsys.readouterr().err
    assert main([str(tmp_path / "nowhere")]) == 2
    assert "does not exist; give the folder `campaign plan` wrote" in capsys.readouterr().err


def test_campaign_is_the_default_subcommand(tmp_path, capsys, monkeypatch):
    """``postprocess DIR`` is ``postprocess campaign DIR``; a folder named like a subcommand is given explicitly."""
    for argv in ([str(tmp_path)], ["campaign", str(tmp_path)]):
        assert main(argv) == 2
        assert f"postprocess: error: {tmp_path} is not a planned campaign (no manifest.csv)" in capsys.readouterr().err
    monkeypatch.chdir(tmp_path)
    (tmp_path / "profiles").mkdir()
    assert main(["campaign", "profiles"]) == 2
    assert "profiles is not a planned campaign" in capsys.readouterr().err
    assert main(["profiles"]) == 2
    assert "postprocess profiles: error: the following arguments are required: file" in capsys.readouterr().err
    assert main([]) == 2
    assert "the following arguments are required: dir (see `postprocess campaign --help`)" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stopped:
        main(["--help"])
    assert stopped.value.code == 0
    assert "{campaign,profiles}" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["--bin-width-d", "0.5"], "--bin-width-d 0.5 is not allowed; it must be >= 1 grain diameter"),
    (["--every", "0"], "--every 0 is not allowed; it must be a whole number >= 1"),
    (["--no-such-option"], "unrecognized arguments: --no-such-option"),
])
def test_bad_options(tmp_path, capsys, args, message):
    assert main([str(tmp_path), *args]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("options, message", [
    ({"bin_width_d": 0.5}, r"--bin-width-d 0.5 is not allowed; it must be >= 1 grain diameter \(a bin must hold a "
                           r"whole grain\); the default is 2"),
    ({"bin_width_d": float("inf")}, r"--bin-width-d inf is not allowed; it must be >= 1 grain diameter"),
    ({"every": 0}, r"--every 0 is not allowed; it must be a whole number >= 1 \(read every N-th frame\); "
                   r"the default is 1"),
    ({"every": 2.5}, r"--every 2.5 is not allowed; it must be a whole number >= 1"),
])
def test_the_library_checks_bin_width_and_every(tmp_path, options, message):
    from campaign.errors import SpecError
    from postprocess.pipeline import process_campaign, process_run

    with pytest.raises(SpecError, match=message):
        process_campaign(tmp_path, progress=None, **options)
    with pytest.raises(SpecError, match=message):
        process_run(CampaignLayout(tmp_path), "any", **options)


def test_the_layout_names_the_result_files(tmp_path):
    layout = CampaignLayout(tmp_path)
    results = layout.results_for_run("r1")
    assert results.root == layout.results_for("r1") == tmp_path / "results" / "r1"
    assert [p.name for p in (results.spreading, results.local_friction, results.summary, results.profiles)] == [
        "spreading.csv", "local_friction.csv", "summary.json", "profiles.csv"]
    assert layout.results_table == tmp_path / "results" / "runs.csv"


# --- a real run, end to end ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> CampaignLayout:
    """A smoke campaign (372 grains, 4 frames per period, 0.3 s of shaking) planned and run by `campaign`."""
    folder = tmp_path_factory.mktemp("e2e")
    spec = write_spec(folder, None, preset="smoke", frames_per_period=4, shake_s=0.3, settle_s=0.1)
    assert campaign_main(["plan", str(spec), "--out", str(folder / "camp")]) == 0
    assert campaign_main(["run", str(folder / "camp")]) == 0
    return CampaignLayout(folder / "camp")


def _copy(layout: CampaignLayout, tmp_path: Path) -> CampaignLayout:
    shutil.copytree(layout.root, tmp_path / "camp", copy_function=shutil.copy2)
    return CampaignLayout(tmp_path / "camp")


@pytest.mark.liggghts
def test_a_real_run_end_to_end(finished_run, tmp_path, capsys):
    layout = _copy(finished_run, tmp_path)
    assert main([str(layout.root)]) == 0
    out = capsys.readouterr().out
    runs = pd.read_csv(layout.results_table)
    assert list(runs.columns[: len(RUN_COLUMNS) - 1]) == RUN_COLUMNS[:-1] and "flag" in runs.columns
    row = runs.iloc[0]
    assert row["flag"] == "ok", row["reason"]
    assert f"{row['run_id']}: ok mu_eff = " in out
    assert 0 < row["mu_eff"] < row["gamma"]
    assert 0 < row["mu_eff_stderr"] < 0.2 * row["mu_eff"]
    assert row["fit_r2"] > 0.95
    assert 0.5 < row["packing_fraction"] < 0.66
    assert row["section_m2"] == pytest.approx(10e-6, rel=0.15)  # the planned 10 mm^2
    assert row["section_fit_ratio"] == pytest.approx(1.0, abs=0.1)  # S = 2HW/3 of the fit against the grains
    result = layout.results_for(row["run_id"])
    spreading = pd.read_csv(result / "spreading.csv")
    assert list(spreading.columns[:6]) == SPREADING_COLUMNS
    assert spreading["grain_volume_m3"].nunique() == 1  # no grain lost
    # S(t) = V / (L_y phi(t)): it moves only with the packing
    product = spreading["section_m2"] * spreading["packing_fraction"]
    assert product.max() == pytest.approx(product.min(), rel=1e-9)
    assert spreading["width_m"].iloc[-1] > 1.5 * spreading["width_m"].iloc[0]
    assert spreading["residual_centre"][spreading["in_fit"]].median() < 0.15
    local = pd.read_csv(result / "local_friction.csv")
    assert list(local.columns[:3]) == ["t_s", "height_m", "mu"] and len(local) >= 3
    profiles = pd.read_csv(result / "profiles.csv")
    assert list(profiles.columns) == ["t_s", "x_m", "h_m"]
    # the DEM profiles go through `postprocess profiles` too (polynomial width instead of the moment one)
    assert main(["profiles", str(result / "profiles.csv"), "--amplitude-mm", "0.39", "--frequency-hz", "28",
                 "--out", str(tmp_path / "again")]) == 0
    again = json.loads((tmp_path / "again" / "summary.json").read_text())
    assert again["mu_eff"] == pytest.approx(row["mu_eff"], rel=0.15)


@pytest.mark.liggghts
def test_a_bin_narrower_than_the_largest_grain_is_bad_input_exit_2(finished_run, tmp_path, capsys):
    """The run's planned sizes (run.json) refuse the bin before any dump is read: bad input, one line, exit 2."""
    layout = _copy(finished_run, tmp_path)
    assert main([str(layout.root), "--bin-width-d", "1"]) == 2  # the smoke grains reach 1.2 d
    err = capsys.readouterr().err
    assert re.fullmatch(r"postprocess: error: --bin-width-d 1 is narrower than the largest grain of \S+, 1\.2 d "
                        r"\(0\.36 mm, run\.json derived\.grain_diameters_m\): a bin must hold a whole grain; use "
                        r"--bin-width-d 1\.2 or more \(the default is 2\); nothing was read or written\n", err), err
    assert not layout.results_folder("bin1d").exists()


@pytest.mark.liggghts
def test_a_run_with_too_few_frames_shows_no_slope_and_no_r2(finished_run, tmp_path, capsys):
    layout = _copy(finished_run, tmp_path)
    assert main([str(layout.root), "--every", "20"]) == 0
    row = pd.read_csv(layout.results_table_for("every20")).iloc[0]
    assert row["flag"] == "too_few_frames" and row["reason"].endswith("frames; at least 6 are needed")
    assert row["n_frames"] < 6
    for column in ("w3_slope_m3_s", "w3_slope_stderr", "fit_r2", "mu_eff", "mu_eff_stderr"):
        assert np.isnan(row[column]), column


@pytest.mark.liggghts
def test_unchanged_runs_are_not_read_again(finished_run, tmp_path, capsys):
    layout = _copy(finished_run, tmp_path)
    assert main([str(layout.root)]) == 0
    run_id = layout.run_ids()[0]
    summary = layout.results_for(run_id) / "summary.json"
    before = summary.stat().st_mtime_ns
    capsys.readouterr()
    assert main([str(layout.root)]) == 0
    out = capsys.readouterr().out
    assert "(unchanged, not read again)" in out and "0 read, 1 unchanged" in out
    assert summary.stat().st_mtime_ns == before
    dump = layout.run(run_id).dump_files()[-1]
    os.utime(dump, ns=(dump.stat().st_atime_ns, dump.stat().st_mtime_ns + 10**9))
    assert main([str(layout.root)]) == 0
    assert "1 read, 0 unchanged" in capsys.readouterr().out


@pytest.mark.liggghts
def test_runs_not_done_are_skipped_unless_asked(finished_run, tmp_path, capsys):
    layout = _copy(finished_run, tmp_path)
    run_id = layout.run_ids()[0]
    state = layout.run(run_id).state
    state.write_text(state.read_text().replace('"done"', '"failed"'))  # dumps, but the run failed: not done
    assert main([str(layout.root)]) == 0
    out = capsys.readouterr().out
    assert f"{run_id}: state failed (pass --include-unfinished to read it anyway)" in out
    assert "no run of" in out and len(pd.read_csv(layout.results_table)) == 0
    assert main([str(layout.root), "--include-unfinished"]) == 0
    assert len(pd.read_csv(layout.results_table)) == 1


@pytest.mark.liggghts
def test_a_run_killed_while_dumping_loses_only_its_last_frame(finished_run, tmp_path, capsys):
    layout = _copy(finished_run, tmp_path)
    run_id = layout.run_ids()[0]
    last = layout.run(run_id).dump_files()[-1]
    last.write_bytes(last.read_bytes()[: last.stat().st_size // 2])
    n_files = len(layout.run(run_id).dump_files())
    assert main([str(layout.root)]) == 0
    out = capsys.readouterr().out
    assert f"warning: the last frame (step {last.name.split('.')[1]}) of {last} is cut short" in out
    spreading = pd.read_csv(layout.results_for(run_id) / "spreading.csv")
    assert len(spreading) == n_files - 1
