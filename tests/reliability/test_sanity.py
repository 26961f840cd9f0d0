"""Issue 12, item 3: sanity by physics.

Probes: `postprocess profiles` given x and h in mm (printed "ok" with S = 10.5 m^2, mu_eff = 0.0012), h
scaled by 1e6, every row duplicated; a deck edited by hand (dt x 4) ran to done unchecked; grid values
0.39 and 0.3900000000000001 made two runs, both labelled a0.39mm.
"""
from __future__ import annotations

import hashlib
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cli.campaign import main as campaign
from campaign.running.recovery import read_state
from conftest import plan_smoke, scale_timestep
from physics import continuum
from physics.grid import cell_centres
from cli.postprocess import main as postprocess
from specs import write_spec

A_MM, F_HZ, S_M2 = 0.39, 28.0, 90e-6


@pytest.fixture(scope="module")
def profiles() -> pd.DataFrame:
    """Profiles of a spreading layer in metres (the continuum model, mu = 0.6), 1 mm samples."""
    x = cell_centres(0.12, 1200)
    times = np.linspace(0, 2, 41)
    pred = continuum.spread(x, continuum.roof_profile(x, 0.04, S_M2), times, A_MM * 1e-3, F_HZ, friction=0.6)
    return pd.concat([pd.DataFrame({"t_s": t, "x_m": x[::5], "h_m": h[::5]}) for t, h in zip(times, pred.height_m)],
                     ignore_index=True)


def run_profiles(table: pd.DataFrame, folder: Path, capsys) -> tuple[int, str]:
    path = folder / "profiles.csv"
    table.to_csv(path, index=False)
    code = postprocess(["profiles", str(path), "--amplitude-mm", str(A_MM), "--frequency-hz", str(F_HZ),
                        "--out", str(folder / "out")])
    return code, capsys.readouterr().err


def test_profiles_in_metres_pass(profiles, tmp_path, capsys):
    code, err = run_profiles(profiles, tmp_path, capsys)
    assert code == 0 and err == ""


@pytest.mark.parametrize("x_scale, h_scale, words", [
    (1e3, 1e3, r"x_m spans [\d,.]+ m \(from -[\d,.]+ to [\d,.]+\), more than the longest tray of 5 m: are these mm "
               r"\(or um\)\? give metres"),
    (1.0, 1e3, r"h_m reaches [\d,.]+ m = [\d,.]+ grain diameters \(--grain-diameter-um 300\); a layer's peak must "
               r"lie between 0\.5 and 3000 d \(0\.00015 to 0\.9 m\): are these mm \(or um\)\? give metres"),
    (1.0, 1e6, r"h_m reaches [\d,.]+ m = .* are these mm \(or um\)\?"),
    (1.0, 1e-4, r"h_m reaches \d\.\d+e-07 m = 0\.00\d+ grain diameters .* are these in m\?"),
    (1e3, 1.0, r"x_m spans [\d,.]+ m"),
])
def test_profiles_in_the_wrong_units_are_refused(profiles, tmp_path, capsys, x_scale, h_scale, words):
    scaled = profiles.assign(x_m=profiles["x_m"] * x_scale, h_m=profiles["h_m"] * h_scale)
    code, err = run_profiles(scaled, tmp_path, capsys)
    assert code == 2 and err.count("\n") == 1, err
    assert re.search(rf"^postprocess profiles: error: profiles file \S+: {words}", err), err
    assert not (tmp_path / "out").exists()


def test_a_section_far_above_any_layer_is_refused(profiles, tmp_path, capsys):
    wide = profiles.assign(x_m=profiles["x_m"] * 15, h_m=profiles["h_m"] * 30)  # 3.6 m wide, 0.13 m high: S 0.04 m2
    code, err = run_profiles(wide, tmp_path, capsys)
    assert code == 2 and re.search(r"the section S = sum h dx is 0\.0\d+ m\^2 \(median over the profiles\), outside "
                                   r"9e-08 \(one grain, d\^2\) to 0\.01 m\^2", err), err


def test_duplicated_rows_and_profiles_out_of_time_order_are_refused(profiles, tmp_path, capsys):
    doubled = profiles.loc[profiles.index.repeat(2)].reset_index(drop=True)  # every row twice
    code, err = run_profiles(doubled, tmp_path, capsys)
    assert code == 2 and re.search(r"data rows 1 and 2 both hold t_s = 0 s, x_m = -0\.\d+ m \(\d+ such rows\): "
                                   r"each profile holds one h_m per x_m", err), err
    pasted = pd.concat([profiles, profiles], ignore_index=True)  # the file twice, one after the other
    code, err = run_profiles(pasted, tmp_path, capsys)
    assert code == 2 and re.search(rf"data row {len(profiles) + 1} has t_s = 0 s after 2 s: profiles must "
                                   r"follow each other in time", err), err


@pytest.mark.liggghts
def test_an_edited_deck_is_refused_unless_allowed_and_then_recorded(tmp_path, capsys):
    layout = plan_smoke(tmp_path, [0.39])
    (run_id,) = layout.run_ids()
    paths = layout.run(run_id)
    scale_timestep(layout, run_id, 4.0)  # dt x 4, by hand
    assert campaign(["run", str(layout.root)]) == 1
    state = read_state(paths)
    assert state.state == "failed" and state.cause == "edited_deck"
    assert re.search(r"not started: \S+in\.liggghts is not the deck that was planned \(sha256 \w{12}\.\.\., run\.json "
                     r"records \w{12}\.\.\.\): it was edited after `campaign plan`; plan again to restore it, or pass "
                     r"--allow-edited", state.reason)
    assert not paths.screen.exists(), "LIGGGHTS never started"
    capsys.readouterr()

    assert campaign(["plan", str(layout.root / "spec.toml"), "--out", str(layout.root)]) == 0  # restores the deck
    assert campaign(["run", str(layout.root)]) == 0  # taken up again without --retry-failed
    state = read_state(paths)
    assert state.state == "done" and state.deck_edited is None and state.attempt == 1

    scale_timestep(layout, run_id, 4.0)
    assert campaign(["run", str(layout.root), "--rerun", run_id, "--allow-edited"]) in (0, 1)  # dt x 4 may lose grains
    state = read_state(paths)
    assert state.attempt == 2 and state.deck_edited is True and state.steps
    assert state.deck_sha256 == hashlib.sha256(paths.deck.read_bytes()).hexdigest()


def test_grid_values_equal_to_printing_precision_are_one_value(tmp_path, capsys):
    spec = write_spec(tmp_path, {"amplitude_mm": [0.39, 0.3900000000000001], "frequency_hz": [28],
                                 "section_mm2": [10]}, preset="smoke")
    assert campaign(["plan", str(spec), "--out", str(tmp_path / "camp")]) == 2
    err = capsys.readouterr().err
    assert "grid.amplitude_mm lists 0.39 twice (given as 0.39 and 0.3900000000000001: equal to 12 significant " \
           "digits, the precision of the decks, so they make the same run); each value gives a run, list it once" in err
    assert not (tmp_path / "camp").exists()
    spec = write_spec(tmp_path, {"amplitude_mm": [0.3900000000000001], "frequency_hz": [28], "section_mm2": [10]},
                      preset="smoke")
    assert campaign(["plan", str(spec), "--out", str(tmp_path / "camp")]) == 0
    capsys.readouterr()
    spec = write_spec(tmp_path, {"amplitude_mm": [0.39], "frequency_hz": [28], "section_mm2": [10]}, preset="smoke")
    assert campaign(["plan", str(spec), "--out", str(tmp_path / "camp")]) == 0
    assert "new 0, updated 0, unchanged 1" in capsys.readouterr().out  # the same run, the same id
