"""`campaign status`: the table, --json, and the merge of the runs' own states with a scheduler's view."""
from __future__ import annotations

import json
import re

import pytest

from campaign.scheduling.backends.base import SchedulerView
from cli.campaign import main
from campaign.layout import CampaignLayout
from campaign.running.state import RunState
from campaign.scheduling.status import merge_views, scheduler_views


def own(state: str, **fields) -> RunState:
    return RunState(run_id="r0", state=state, **fields)


@pytest.mark.parametrize("own_state, own_fields, view, shown, source", [
    ("done", {}, "failed", "done", "state.json"),          # the run's own end wins
    ("failed", {"reason": "bad deck"}, "running", "failed", "state.json"),
    ("failed", {"reason": "bad deck"}, "queued", "queued", "scheduler"),   # resubmitted
    ("failed", {"reason": "killed by signal 15"}, "cancelled", "cancelled", "scheduler"),  # scancel ended it
    ("planned", {}, "queued", "queued", "scheduler"),     # nothing of its own yet: the scheduler shows through
    ("planned", {}, "running", "running", "scheduler"),
    ("planned", {}, "cancelled", "cancelled", "scheduler"),
    ("planned", {}, "timeout", "timeout", "scheduler"),
    ("planned", {}, "failed", "failed", "scheduler"),
    ("planned", {}, "done", "planned", "state.json"),     # a scheduler 'done' alone proves nothing
    ("running", {"host": "node-3", "runner_pid": 5}, "timeout", "timeout", "scheduler"),  # died, never wrote
    ("running", {"host": "node-3", "runner_pid": 5}, "cancelled", "cancelled", "scheduler"),
    ("running", {"host": "node-3", "runner_pid": 5}, "running", "running", "state.json"),
    ("running", {"host": "node-3", "runner_pid": 5}, "queued", "running", "state.json"),
])
def test_merge_views(own_state, own_fields, view, shown, source):
    merged = merge_views({"r0": own(own_state, **own_fields)},
                         {"r0": SchedulerView("r0", view, job_id="17_0", detail=f"slurm says {view.upper()}")})
    row = merged["r0"]
    assert (row.state, row.source, row.job_id) == (shown, source, "17_0")
    if source == "scheduler":
        assert row.reason.startswith(f"slurm says {view.upper()}")


def test_merge_without_views_keeps_own_states_and_names_other_hosts():
    merged = merge_views({"r0": own("running", host="node-3", runner_pid=5), "r1": RunState(run_id="r1")}, {})
    assert merged["r0"].state == "running" and merged["r0"].reason == "on host node-3, pid 5"
    assert merged["r1"].state == "planned" and merged["r1"].reason is None


def test_scheduler_views_come_from_the_backends_named_in_scheduler_json(tmp_path):
    layout = CampaignLayout(tmp_path)
    assert scheduler_views(layout) == ({}, [])
    layout.scheduler.write_text(json.dumps({"schema": 1, "submissions": []}))
    assert scheduler_views(layout) == ({}, [])
    layout.scheduler.write_text(json.dumps({"backend": "pbs"}))  # a scheduler this installation does not know
    assert scheduler_views(layout) == ({}, ["the pbs backend's view is left out: scheduler 'pbs' is not known; "
                                            "choose one of local, slurm"])
    layout.scheduler.write_text("{broken")
    views, notes = scheduler_views(layout)
    assert views == {} and "not valid JSON" in notes[0]


@pytest.mark.liggghts
def test_status_table_and_json_of_a_finished_campaign(finished_campaign, capsys):
    layout, _code, roles = finished_campaign
    capsys.readouterr()
    assert main(["status", str(layout.root)]) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[0].split() == ["run", "state", "progress", "wall", "try", "reason"]
    lines = {line.split()[0]: line for line in table[1:5]}
    assert lines[roles["good"]].split()[1:3] == ["done", "100%"]
    assert "failed" in lines[roles["unknown"]] and "Unknown command: not_a_liggghts_command" in lines[roles["unknown"]]
    assert "lost" in lines[roles["exploding"]]
    assert table[5] == "4 runs: 2 done, 2 failed"

    assert main(["status", str(layout.root), "--json"]) == 0
    rows = {row["run_id"]: row for row in json.loads(capsys.readouterr().out)}
    assert list(rows) == layout.run_ids()
    assert rows[roles["good"]]["state"] == "done" and rows[roles["good"]]["reason"] is None
    assert rows[roles["good"]]["progress"] == 1.0 and rows[roles["good"]]["wall_s"] > 0
    assert (rows[roles["exploding"]]["state"], rows[roles["exploding"]]["cause"]) == ("failed", "grains_lost")
    assert rows[roles["exploding"]]["step"] < rows[roles["exploding"]]["n_steps"]
    assert "Unknown command" in rows[roles["unknown"]]["reason"]


def test_status_of_a_folder_that_is_not_a_campaign(tmp_path, capsys):
    assert main(["status", str(tmp_path)]) == 2
    assert "campaign plan" in capsys.readouterr().err


def two_run_manifest(tmp_path) -> CampaignLayout:
    layout = CampaignLayout(tmp_path / "camp")
    layout.root.mkdir()
    layout.manifest.write_text("run_id,n_particles,n_steps\nr0,100,1000\nr1,100,1000\n")
    return layout


@pytest.mark.parametrize("damage, words", [
    (lambda text: text.replace("run_id", "name"), r"the header 'name,n_particles,n_steps' has no run_id column"),
    (lambda text: "", r"the header '' has no run_id column"),
    (lambda text: text[:-8], r"line 3: 2 cells where the header has 3 \(the file is truncated or damaged\)"),
    (lambda text: text.replace("r1,100,1000", "r1,100,1000,7"), r"line 3: 4 cells where the header has 3"),
    (lambda text: text.splitlines(keepends=True)[0], r"holds a header but no runs"),
    (lambda text: text[:4], r"the header 'run_' has no run_id column"),  # cut inside the header
])
def test_a_damaged_manifest_is_an_error_that_says_plan_again(tmp_path, capsys, damage, words):
    layout = two_run_manifest(tmp_path)
    assert [r["run_id"] for r in layout.read_manifest()] == ["r0", "r1"]
    layout.manifest.write_text(damage(layout.manifest.read_text()))
    for command in ("status", "run"):
        assert main([command, str(layout.root)]) == 2
        err = capsys.readouterr().err
        assert re.search(rf"manifest\.csv.*{words}", err), err
        assert "delete it and plan the campaign again (campaign plan SPEC --out" in err


def test_status_names_a_state_file_that_is_not_an_object(tmp_path, capsys):
    layout = two_run_manifest(tmp_path)
    for run_id in ("r0", "r1"):
        layout.run(run_id).root.mkdir(parents=True)
    layout.run("r1").state.write_text('["done"]')
    assert main(["status", str(layout.root)]) == 0  # the other run is shown too
    r1 = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("r1 "))
    assert "r1/state.json: it holds a JSON list, not the object of a run's state" in r1
