"""Issue 12, item 2: one bad file fails one run, never the campaign.

Probes: one ``nan`` or ``inf`` coordinate in one dump (a traceback, and no results for any run); one grain
far outside the box (W went from 0.010 to 0.115 m); a step dumped twice; a truncated run.json (campaign run
stopped at that run); a state.json with a string where a number belongs; one unwritable run folder
(campaign run aborted for every run); a manifest naming a folder outside runs/.
"""
from __future__ import annotations

import gzip
import os
import re
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from cli.campaign import main as campaign
from campaign.layout import CampaignLayout
from campaign.running.recovery import read_state
from conftest import plan_smoke
from cli.postprocess import main as postprocess
from postprocess.spreading import USABLE_FLAGS
from probes import spread  # noqa: F401 (fixture)


def damage_atom_line(layout: CampaignLayout, run_id: str, column: str, value: str, frame: int = 10) -> Path:
    """Set ``column`` of the first grain of the run's ``frame``-th dump to ``value``; return that file."""
    path = layout.run(run_id).dump_files()[frame]
    lines = path.read_text().splitlines(keepends=True)
    header = next(i for i, line in enumerate(lines) if line.startswith("ITEM: ATOMS"))
    names = lines[header].split()[2:]
    cells = lines[header + 1].split()
    cells[names.index(column)] = value
    lines[header + 1] = " ".join(cells) + "\n"
    path.write_text("".join(lines))
    return path


def rows(layout: CampaignLayout) -> pd.DataFrame:
    return pd.read_csv(layout.results_table).set_index("run_id")


@pytest.mark.liggghts
@pytest.mark.parametrize("column, value", [("x", "nan"), ("z", "inf"), ("x", "-inf"), ("radius", "nan"),
                                           ("radius", "0")])
def test_a_non_finite_number_in_one_dump_flags_that_run_only(spread, capsys, column, value):
    bad, good = spread.run_ids()
    path = damage_atom_line(spread, bad, column, value)
    assert postprocess([str(spread.root), "--no-3d"]) == 0
    table = rows(spread)
    assert table.loc[good, "flag"] in USABLE_FLAGS
    assert table.loc[bad, "flag"] == "damaged_dump" and pd.isna(table.loc[bad, "mu_eff"])
    reason = table.loc[bad, "reason"]
    assert reason.startswith(f"dump {path} step ") and f"1 grain(s) with {column} = " in reason
    assert "the dump is damaged: run the run again (campaign run DIR --rerun RUN_ID)" in reason
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.liggghts
def test_one_grain_far_outside_the_box_flags_the_run_instead_of_a_tenfold_width(spread):
    bad, good = spread.run_ids()
    before = spread.results_for_run(bad).spreading.read_bytes()
    assert pd.read_csv(spread.results_for_run(bad).spreading)["width_m"].max() < 0.03
    damage_atom_line(spread, bad, "x", "1.5")
    assert postprocess([str(spread.root), "--no-3d"]) == 0
    table = rows(spread)
    assert table.loc[good, "flag"] in USABLE_FLAGS
    assert table.loc[bad, "flag"] == "damaged_dump"
    assert re.search(r"1 grain\(s\) outside the simulation box \(first: x = 1\.5 m at atom line 1; the box holds x "
                     r"from -0\.0\d+ to 0\.0\d+ m, run.json derived.domain_m\)", table.loc[bad, "reason"])
    assert spread.results_for_run(bad).spreading.read_bytes() == before, "no W(t) of 0.1 m was written"


@pytest.mark.liggghts
def test_a_step_dumped_twice_is_refused_for_that_run(spread):
    bad, good = spread.run_ids()
    first = spread.run(bad).dump_files()[5]
    with gzip.open(first.with_name(first.name + ".gz"), "wb") as copy:  # a gzipped copy left beside the original
        copy.write(first.read_bytes())
    assert postprocess([str(spread.root), "--no-3d"]) == 0
    table = rows(spread)
    assert table.loc[good, "flag"] in USABLE_FLAGS and table.loc[bad, "flag"] == "read_error"
    assert re.search(r"step \d+ is in two files, \S+ and \S+: two dumps of the same frames", table.loc[bad, "reason"])


@pytest.mark.liggghts
def test_a_frame_written_twice_in_one_file_is_refused_for_that_run(spread):
    bad, good = spread.run_ids()
    one = spread.run(bad).dump_files()[5]
    one.write_text(one.read_text() * 2)  # the same frame twice in one file
    assert postprocess([str(spread.root), "--no-3d"]) == 0
    table = rows(spread)
    assert table.loc[good, "flag"] in USABLE_FLAGS and table.loc[bad, "flag"] == "damaged_dump"
    assert re.search(r"dump step \d+ of \S+ comes after step \d+ of \S+: frames must follow each other in time, once "
                     r"each", table.loc[bad, "reason"])


@pytest.mark.liggghts
def test_a_damaged_run_json_fails_its_run_in_postprocess_only(spread):
    bad, good = spread.run_ids()
    record = spread.run(bad).run_json
    record.write_text(record.read_text()[:200])
    assert postprocess([str(spread.root), "--no-3d"]) == 0
    table = rows(spread)
    assert table.loc[good, "flag"] in USABLE_FLAGS and table.loc[bad, "flag"] == "read_error"
    assert re.search(r"run\.json is damaged \(not JSON: .*\); plan the campaign again", table.loc[bad, "reason"])


@pytest.mark.liggghts
def test_a_damaged_run_json_or_state_fails_one_run_and_the_others_go_on(tmp_path, capsys):
    layout = plan_smoke(tmp_path, [0.3, 0.39, 0.5])
    truncated, typed, intact = layout.run_ids()
    good_record = layout.run(truncated).run_json.read_text()
    layout.run(truncated).run_json.write_text(good_record[:100])
    layout.run(typed).state.write_text('{"run_id": "%s", "state": "planned", "attempt": "x"}' % typed)
    assert campaign(["run", str(layout.root), "--jobs", "2"]) == 1
    capsys.readouterr()
    assert read_state(layout.run(intact)).state == "done"
    assert read_state(layout.run(typed)).state == "done"  # no output yet: taken as planned, and run
    failed = read_state(layout.run(truncated))
    assert failed.state == "failed" and failed.cause == "missing_deck"
    assert re.search(r"run\.json is damaged \(not JSON: .*\); plan the campaign again", failed.reason)
    assert campaign(["status", str(layout.root)]) == 0
    capsys.readouterr()
    spec = layout.root / "spec.toml"
    assert campaign(["plan", str(spec), "--out", str(layout.root)]) == 0  # writes run.json anew
    assert campaign(["run", str(layout.root)]) == 0  # taken up again without --retry-failed
    assert read_state(layout.run(truncated)).state == "done"


def _lock_folder(folder: Path) -> None:
    if os.geteuid() == 0:  # root writes through any mode bits; an immutable folder stops even root
        subprocess.run(["chattr", "+i", str(folder)], check=True)
    else:
        folder.chmod(0o555)


def _unlock_folder(folder: Path) -> None:
    if os.geteuid() == 0:
        subprocess.run(["chattr", "-i", str(folder)], check=True)
    else:
        folder.chmod(0o755)


@pytest.mark.liggghts
def test_an_unwritable_run_folder_fails_its_run_only(tmp_path, capsys):
    layout = plan_smoke(tmp_path, [0.3, 0.39])
    locked, other = layout.run_ids()
    _lock_folder(layout.run(locked).root)
    try:
        assert campaign(["run", str(layout.root), "--jobs", "1"]) == 1
        out = capsys.readouterr().out
        assert re.search(rf"{locked} failed: cannot write \S+: (Operation not permitted|Permission denied); check the "
                         rf"permissions of \S+ and the free space of its disk", out), out
        assert read_state(layout.run(other)).state == "done"
    finally:
        _unlock_folder(layout.run(locked).root)
    assert read_state(layout.run(locked)).state == "planned"  # nothing could be written there
    assert campaign(["run", str(layout.root)]) == 0
    assert read_state(layout.run(locked)).state == "done"


@pytest.mark.parametrize("run_id, words", [("../../outside", "is not a run id"), (".", "is not a run id"),
                                           ("r0", "appears twice")])
def test_a_manifest_naming_a_folder_outside_runs_is_refused(tmp_path, capsys, run_id, words):
    layout = CampaignLayout(tmp_path / "camp")
    layout.root.mkdir()
    layout.manifest.write_text(f"run_id,n_steps\nr0,10\n{run_id},10\n")
    for command in ("status", "run"):
        assert campaign([command, str(layout.root)]) == 2
        err = capsys.readouterr().err
        assert re.search(rf"manifest\.csv line 3: run_id .* {words}", err) and err.count("\n") == 1, err
    assert not (tmp_path / "outside").exists()
    shutil.rmtree(layout.root)
