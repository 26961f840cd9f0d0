"""Issue 12, item 5: say what is true.

Probes: with `liggghts` missing from PATH every run failed with "exited with code 127 ... without an ERROR
line", and nothing ran once PATH was fixed until --retry-failed; while the claim lock was held `campaign run`
waited silently and ignored SIGTERM for up to 120 s; a re-plan that removed a run while a runner worked: the
runner still started the removed run.
"""
from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from cli.campaign import main as campaign
from campaign.running.claims import claim_lock, holder_path
from campaign.layout import CampaignLayout
from campaign.running.thermo import ThermoTail
from campaign.running.recovery import read_state
from campaign.running.verdict import judge
from conftest import SHORT_SMOKE, plan_smoke
from probes import spread  # noqa: F401 (fixture)
from specs import write_spec


def bin_with(tmp_path: Path, *programs: str) -> str:
    """A PATH of one folder holding only ``programs`` (links to the real ones)."""
    folder = tmp_path / "bin"
    folder.mkdir(exist_ok=True)
    for name in programs:
        (folder / name).symlink_to(shutil.which(name))
    return str(folder)


@pytest.mark.liggghts
def test_a_missing_liggghts_is_said_once_and_no_run_is_marked_failed(tmp_path, capsys, monkeypatch):
    layout = plan_smoke(tmp_path, [0.3, 0.39])
    capsys.readouterr()
    real_path = os.environ["PATH"]
    monkeypatch.setenv("PATH", bin_with(tmp_path, "stdbuf"))
    assert campaign(["run", str(layout.root), "--jobs", "2"]) == 1
    captured = capsys.readouterr()
    assert re.fullmatch(r"campaign run: failed: liggghts is not found on PATH \(\S+\); no run was started and none is "
                        r"marked failed: install it \(make deps\) or fix PATH, then run again\n", captured.err)
    assert captured.out == ""
    for run_id in layout.run_ids():
        assert not layout.run(run_id).state.exists()
    assert campaign(["run", str(layout.root), "--task-index", "0"]) == 1  # a job array task says the same
    assert "liggghts is not found on PATH" in capsys.readouterr().err
    monkeypatch.setenv("PATH", real_path)
    assert campaign(["run", str(layout.root), "--jobs", "2"]) == 0  # no --retry-failed needed
    assert {read_state(layout.run(r)).state for r in layout.run_ids()} == {"done"}


def test_a_missing_mpirun_is_named_for_runs_of_several_ranks(tmp_path, capsys, monkeypatch):
    if (os.cpu_count() or 1) < 2:  # CI has 2 cores: there the test must run, never skip
        refuse = pytest.fail if os.environ.get("CI") == "true" else pytest.skip
        refuse("--ranks 2 needs two cores")  # pragma: no cover
    layout = plan_smoke(tmp_path, [0.39])
    capsys.readouterr()
    monkeypatch.setenv("PATH", bin_with(tmp_path, "stdbuf", "liggghts"))
    assert campaign(["run", str(layout.root), "--ranks", "2"]) == 1
    assert "campaign run: failed: mpirun is not found on PATH" in capsys.readouterr().err
    assert not layout.run(layout.run_ids()[0]).state.exists()


def test_a_launcher_that_cannot_find_its_program_is_missing_program_and_retaken(tmp_path):
    """If the program disappears between the check and the start, stdbuf exits 127 with nothing on the screen."""
    screen = tmp_path / "screen.txt"
    screen.write_text("stdbuf: failed to run command 'liggghts': No such file or directory\n")
    verdict = judge(exit_code=127, tail=ThermoTail.last_bytes(screen), n_steps=1000, grains_expected=None)
    assert verdict.cause == "missing_program" and "was not found (exit code 127)" in verdict.reason
    from campaign.running.state import RETAKEN_CAUSES
    assert "missing_program" in RETAKEN_CAUSES


def _runner(layout: CampaignLayout, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "cli.campaign", "run", str(layout.root), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_a_lock_wait_says_what_it_waits_for_and_obeys_sigterm(tmp_path):
    layout = plan_smoke(tmp_path, [0.39])
    held, release = threading.Event(), threading.Event()

    def hold() -> None:
        with claim_lock(layout, what="a test holding the lock"):
            held.set()
            release.wait(60)

    holder = threading.Thread(target=hold)
    holder.start()
    try:
        assert held.wait(10)
        runner = _runner(layout)
        line = runner.stderr.readline()
        assert re.search(rf"waiting for the claim lock {re.escape(str(layout.lock))}, held by pid {os.getpid()} on "
                         rf"\S+ \(a test holding the lock, since \S+\); Ctrl-C or SIGTERM stops waiting", line), line
        start = time.monotonic()
        runner.send_signal(signal.SIGTERM)
        out, err = runner.communicate(timeout=30)
        assert time.monotonic() - start < 10, "SIGTERM is obeyed within a poll, not after the 120 s wait"
        assert "stopped while waiting" in out + err
    finally:
        release.set()
        holder.join()
    assert read_state(layout.run(layout.run_ids()[0])).state == "planned"


@pytest.mark.liggghts
def test_a_runner_never_starts_a_run_a_replan_removed(tmp_path):
    spec = write_spec(tmp_path, {"amplitude_mm": [0.3, 0.39], "frequency_hz": [28], "section_mm2": [10]},
                      **SHORT_SMOKE)
    layout = CampaignLayout(tmp_path / "camp")
    assert campaign(["plan", str(spec), "--out", str(layout.root)]) == 0
    first, removed = layout.run_ids()
    runner = _runner(layout, "--jobs", "1")
    deadline = time.monotonic() + 60
    while read_state(layout.run(first)).state != "running":  # the first run has started: the second waits
        assert time.monotonic() < deadline and runner.poll() is None
        time.sleep(0.05)
    narrower = write_spec(tmp_path, {"amplitude_mm": [0.3], "frequency_hz": [28], "section_mm2": [10]},
                          name="narrower.toml", **SHORT_SMOKE)
    assert campaign(["plan", str(narrower), "--out", str(layout.root)]) == 0
    out, err = runner.communicate(timeout=120)
    assert read_state(layout.run(first)).state == "done"
    assert read_state(layout.run(removed)).state == "planned" and not layout.run(removed).screen.exists()
    assert re.search(rf"{removed} skipped: no longer in the plan of \S+ \(a re-plan removed it while this runner "
                     rf"worked\): not started", out), out


def test_a_holder_record_left_half_written_by_a_killed_runner_is_swept_under_the_lock(tmp_path):
    layout = CampaignLayout(tmp_path)
    holder = holder_path(layout)
    stale = holder.parent / f".{holder.name}.abc123.tmp"
    stale.write_text('{"pid": 1')  # kill -9 between mkstemp and os.replace
    with claim_lock(layout, what="test"):
        assert holder.exists()
    assert not stale.exists() and not list(tmp_path.glob(".*.tmp"))


# --- issue 23, item 9 ----------------------------------------------------------------------------------------

@pytest.mark.liggghts
def test_a_number_in_a_message_is_written_as_a_number(spread):
    """A NaN in a dump was reported as 'x = np.float64(nan)'."""
    from cli.postprocess import main as postprocess
    from probes import edit_frame, rows

    bad, _good = spread.run_ids()

    def nan_x(header, atoms, names):
        atoms[0][names.index("x")] = "nan"
        return header, atoms

    edit_frame(spread.run(bad).dump_files()[10], nan_x)
    assert postprocess([str(spread.root), "--no-3d"]) == 0
    reason = rows(spread).loc[bad, "reason"]
    assert "1 grain(s) with x = nan (first at atom line 1)" in reason and "np." not in reason


@pytest.mark.parametrize("command", [["postprocess"], ["status"], ["run"], ["submit", "--dry-run"], ["predict"]])
def test_a_file_given_for_a_campaign_folder_is_called_a_file(tmp_path, capsys, command):
    """'does not exist' was said of a path that is a file."""
    from cli.postprocess import main as postprocess

    spec = tmp_path / "spec.toml"
    spec.write_text("preset = 'smoke'\n")
    if command == ["postprocess"]:
        assert postprocess([str(spec)]) == 2
    else:
        assert campaign([command[0], str(spec), *command[1:]]) == 2
    err = capsys.readouterr().err
    assert re.fullmatch(rf"\S+( \w+)?: error: {re.escape(str(spec))} is a file, not a campaign folder; give the folder "
                        rf"\S+.*wrote\n", err), err
    assert "does not exist" not in err


def test_a_spec_with_a_byte_order_mark_is_read(tmp_path, capsys):
    """A spec saved by an editor that writes a UTF-8 BOM was refused as invalid TOML at line 1, column 1."""
    spec = write_spec(tmp_path, {"amplitude_mm": [0.39], "frequency_hz": [28], "section_mm2": [10]}, **SHORT_SMOKE)
    spec.write_bytes(b"\xef\xbb\xbf" + spec.read_bytes())
    assert campaign(["plan", str(spec), "--out", str(tmp_path / "camp")]) == 0
    assert "not valid TOML" not in capsys.readouterr().err
    assert CampaignLayout(tmp_path / "camp").run_ids()
