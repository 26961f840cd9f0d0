"""state.json: round trip, atomic writes, and telling a live runner from a dead or reused pid."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time

import psutil
import pytest

from campaign.layout import CampaignLayout
from campaign.running.state import DAMAGED, DONE, PLANNED, RUNNING, RunState, write_state
from campaign.running.hosts import orphan_child_alive, own_identity, process_started, same_process_alive, stale_reason
from campaign.running.recovery import read_state


@pytest.fixture
def run_paths(tmp_path):
    paths = CampaignLayout(tmp_path).run("r0")
    paths.root.mkdir(parents=True)
    return paths


def dead_pid() -> int:
    """The pid of a process that has ended and been reaped."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_no_state_file_means_planned(run_paths):
    state = read_state(run_paths)
    assert state.state == PLANNED and state.run_id == "r0" and state.attempt == 0


def test_round_trip_keeps_every_field_and_unknown_keys(run_paths):
    state = RunState(run_id="r0", state=DONE, attempt=2, host="h", runner_pid=12, runner_started=1.5, wall_s=3.25,
                     steps=1000, grains_end=372, particle_steps_per_core_s=5.5e6, warnings=["WARNING: x"])
    write_state(run_paths, state)
    on_disk = json.loads(run_paths.state.read_text())
    assert on_disk["state"] == "done" and on_disk["schema"] == 1 and "reason" not in on_disk
    on_disk["written_by_a_newer_version"] = 7
    run_paths.state.write_text(json.dumps(on_disk))
    again = read_state(run_paths)
    assert again.extra == {"written_by_a_newer_version": 7}
    again.extra = {}
    assert again == state
    assert [p.name for p in run_paths.root.iterdir()] == ["state.json"]  # no temporary file left behind


def test_corrupt_or_unknown_state_without_outputs_is_planned_and_says_why(run_paths):
    run_paths.state.write_text("{not json")
    state = read_state(run_paths)
    assert state.state == PLANNED and re.search(r"state\.json is not valid JSON .*holds no LIGGGHTS output",
                                                state.reason)
    run_paths.state.write_text(json.dumps({"run_id": "r0", "state": "exploded"}))
    assert "state 'exploded' is not one of planned, running, done, failed" in read_state(run_paths).reason


def test_corrupt_state_with_outputs_is_damaged_never_planned(run_paths):
    run_paths.dumps.mkdir()
    (run_paths.dumps / "dump.1000.txt").write_text("ITEM: TIMESTEP\n1000\n")
    for text in ("{not json", json.dumps({"state": "done"}), json.dumps({"run_id": "r0", "state": "done",
                                                                          "attempt": "two"})):
        run_paths.state.write_text(text)
        state = read_state(run_paths)
        assert state.state == DAMAGED, text
        assert re.search(r"its files are kept and it is not run again until you name it: `campaign run \S+ "
                         r"--rerun r0` discards its outputs", state.reason)
    assert "attempt = \"two\" is not a whole number" in state.reason


def test_own_process_is_alive_and_not_stale():
    pid, started = own_identity()
    assert same_process_alive(pid, started)
    state = RunState(run_id="r0", state=RUNNING, host=os.uname().nodename, runner_pid=pid, runner_started=started)
    assert stale_reason(state) is None


def test_dead_runner_is_stale():
    pid = dead_pid()
    assert process_started(pid) is None
    state = RunState(run_id="r0", state=RUNNING, runner_pid=pid, runner_started=1.0)
    assert stale_reason(state) == f"its runner (pid {pid}) is gone"


def test_reused_pid_is_stale():
    pid, started = own_identity()
    state = RunState(run_id="r0", state=RUNNING, runner_pid=pid, runner_started=started - 3600)
    assert "now belongs to another process" in stale_reason(state)
    assert not same_process_alive(pid, started - 3600)


def test_exited_but_unreaped_process_counts_as_gone():
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    started = process_started(proc.pid)
    deadline = time.monotonic() + 30
    while psutil.Process(proc.pid).status() != psutil.STATUS_ZOMBIE:  # exited; not reaped until proc.wait()
        assert time.monotonic() < deadline
        time.sleep(0.02)
    assert process_started(proc.pid) is None
    assert not same_process_alive(proc.pid, started)
    proc.wait()


def test_other_host_is_never_judged_stale_from_here():
    state = RunState(run_id="r0", state=RUNNING, host="compute-node-17", runner_pid=dead_pid(), runner_started=1.0,
                     child_pid=os.getpid())
    assert stale_reason(state) is None
    assert not orphan_child_alive(state)


@pytest.mark.parametrize("text", ["[]", '["done"]', "3", '"done"', "null"])
def test_state_that_is_not_a_json_object_says_so(run_paths, text):
    run_paths.state.write_text(text)
    assert re.search(r"state\.json: it holds a JSON \w+, not the object of a run's state", read_state(run_paths).reason)
