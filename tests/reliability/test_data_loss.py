"""Issue 12, item 1: no advice and no command ever destroys finished results.

Probes: a done run's damaged or deleted state.json (the old advice said to delete it, and the next
`campaign run` erased the run's dumps); `campaign plan X/spec.toml --out X` (overwrote the user's
commented spec); `postprocess --every 1000` (replaced every good runs.csv row with too_few_frames); a
re-plan that narrows the grid (dropped done runs from runs.csv).
"""
from __future__ import annotations

import json
import math
import re

import pandas as pd
import pytest

from cli.campaign import main as campaign
from campaign.layout import CampaignLayout
from campaign.running.recovery import read_state
from conftest import plan_smoke
from cli.postprocess import main as postprocess
from postprocess.spreading import USABLE_FLAGS
from probes import SPREADING_GRID, SPREADING_SMOKE, dump_fingerprint, spread  # noqa: F401 (fixture)
from specs import write_spec

pytestmark = pytest.mark.liggghts


@pytest.mark.parametrize("damage", ["truncated", "deleted", "no run_id", "string attempt"])
def test_a_done_run_whose_state_is_damaged_keeps_its_dumps_and_is_rebuilt_done(spread, capsys, damage):
    run_id = spread.run_ids()[0]
    paths = spread.run(run_id)
    before, good = dump_fingerprint(spread, run_id), paths.state.read_text()
    assert len(before) > 6
    if damage == "truncated":
        paths.state.write_text(good[: len(good) // 2])
    elif damage == "deleted":
        paths.state.unlink()  # what the old advice told the user to do
    elif damage == "no run_id":
        paths.state.write_text(json.dumps({k: v for k, v in json.loads(good).items() if k != "run_id"}))
    else:
        paths.state.write_text(json.dumps({**json.loads(good), "attempt": "1"}))
    damaged = paths.state.read_bytes() if paths.state.exists() else None

    assert campaign(["status", str(spread.root)]) == 0
    line = next(row for row in capsys.readouterr().out.splitlines() if row.startswith(run_id))
    assert re.search(r"\bdone\b.*rebuilt from screen\.txt \(all \d+ steps, no error\) and \d+ dump files", line)
    assert postprocess([str(spread.root), "--no-3d"]) == 0  # a rebuilt done run is analysed like any done run
    assert re.search(rf"{run_id}: ({'|'.join(USABLE_FLAGS)}) mu_eff = ", capsys.readouterr().out)

    assert campaign(["run", str(spread.root)]) == 0
    out = capsys.readouterr().out
    assert re.search(rf"{run_id} rebuilt: rebuilt from screen\.txt", out), out
    assert dump_fingerprint(spread, run_id) == before, "no dump was rewritten: LIGGGHTS did not run again"
    state = read_state(paths)
    assert state.state == "done" and state.rebuilt and state.steps and state.grains_end == 372
    if damaged is not None:
        assert paths.damaged_state.read_bytes() == damaged, "the damaged file is kept beside, as it was"


def test_a_damaged_state_of_an_unfinished_run_is_set_aside_until_named(spread, capsys):
    run_id = spread.run_ids()[0]
    paths = spread.run(run_id)
    screen = paths.screen.read_text()
    paths.screen.write_text(screen[: screen.index("Loop time", screen.index("Loop time") + 1)])  # cut before the end
    paths.state.write_text("{")
    before = dump_fingerprint(spread, run_id)

    assert campaign(["run", str(spread.root)]) == 1
    out = capsys.readouterr().out
    assert re.search(rf"{run_id} damaged: .*state\.json is not valid JSON .*not a finished run .*its files are kept "
                     rf"and it is not run again until you name it: `campaign run \S+ --rerun {run_id}`", out), out
    assert dump_fingerprint(spread, run_id) == before
    assert campaign(["status", str(spread.root)]) == 0
    assert re.search(rf"{run_id}\s+damaged", capsys.readouterr().out)
    assert postprocess([str(spread.root), "--no-3d"]) == 0
    assert f"{run_id}: damaged: " in capsys.readouterr().out

    assert campaign(["run", str(spread.root), "--rerun", run_id]) == 0
    assert read_state(paths).state == "done" and read_state(paths).attempt == 1
    assert dump_fingerprint(spread, run_id) != before


def test_no_message_of_a_done_run_advises_deleting_anything(spread, capsys):
    run_id = spread.run_ids()[0]
    assert campaign(["run", str(spread.root), "--task-index", "0"]) == 0  # as a job array task sees it
    out = capsys.readouterr().out
    assert f"{run_id}: done (already done; `campaign run DIR --rerun {run_id}` discards its results and runs it " \
           f"again)" in out
    assert "delete" not in out


def test_plan_out_never_overwrites_the_spec_it_reads(tmp_path, capsys):
    folder = tmp_path / "X"
    folder.mkdir()
    spec = folder / "spec.toml"
    assert campaign(["init", "--preset", "smoke", "--out", str(spec)]) == 0
    written = spec.read_text()
    assert written.count("\n# ") > 40  # the commented example: every key, its unit and range
    assert campaign(["plan", str(spec), "--out", str(folder)]) == 0
    assert spec.read_text() == written
    err = capsys.readouterr().err
    assert f"{spec} is the spec you gave, so it is left as you wrote it" in err
    assert CampaignLayout(folder).run_ids()
    assert campaign(["plan", str(spec), "--out", str(folder)]) == 0  # planning it again changes nothing
    assert spec.read_text() == written


def test_a_postprocess_flag_never_replaces_good_results(spread, capsys):
    table, summaries = spread.results_table.read_bytes(), {
        run_id: spread.results_for_run(run_id).summary.read_bytes() for run_id in spread.run_ids()}
    assert set(pd.read_csv(spread.results_table)["flag"]) <= set(USABLE_FLAGS)  # good results: each with a mu_eff
    assert postprocess([str(spread.root), "--every", "1000"]) == 0
    assert "results/runs.csv is left as it was" in capsys.readouterr().out
    assert spread.results_table.read_bytes() == table
    assert {run_id: spread.results_for_run(run_id).summary.read_bytes() for run_id in spread.run_ids()} == summaries
    beside = pd.read_csv(spread.results_table_for("every1000"))
    assert set(beside["flag"]) == {"too_few_frames"}
    assert spread.results_table_for("every1000") == spread.root / "results" / "variants" / "every1000" / "runs.csv"


def test_runs_csv_keeps_done_runs_outside_the_current_grid(spread, tmp_path, capsys):
    kept, dropped = spread.run_ids()
    narrower = write_spec(tmp_path, {**SPREADING_GRID, "amplitude_mm": [0.39]}, name="narrow.toml", **SPREADING_SMOKE)
    assert campaign(["plan", str(narrower), "--out", str(spread.root)]) == 0
    assert spread.run_ids() == [kept]
    assert postprocess([str(spread.root), "--no-3d"]) == 0
    assert "(no longer in the grid)" in capsys.readouterr().out
    rows = pd.read_csv(spread.results_table).set_index("run_id")
    assert list(rows.index) == [kept, dropped]
    assert rows.loc[kept, "in_grid"] and not rows.loc[dropped, "in_grid"]
    assert rows.loc[dropped, "flag"] in USABLE_FLAGS and math.isfinite(rows.loc[dropped, "mu_eff"])


def test_a_planned_run_never_started_is_not_touched_by_the_rebuild(tmp_path, capsys):
    """A damaged state file of a run that wrote no output is only noted: the run is taken as planned."""
    layout = plan_smoke(tmp_path, [0.39])
    (run_id,) = layout.run_ids()
    layout.run(run_id).state.write_text("[]")
    assert campaign(["status", str(layout.root)]) == 0
    assert re.search(r"planned.*state\.json: it holds a JSON list.*holds no LIGGGHTS output, so the run is taken "
                     r"as planned", capsys.readouterr().out)
