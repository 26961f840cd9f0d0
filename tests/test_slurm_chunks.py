"""Campaigns larger than one job array, on the real one-node SLURM with ``MaxArraySize = 4`` (.ci/slurm-up).

Seven smoke runs (about 3-6 s each) are rows 0-3 and 4-6: one ``campaign submit`` queues two arrays,
the second at offset 4. The tests show every run ending done with the throttle holding across both
arrays (no two runs' own recorded intervals overlap), a failed run of the second array resubmitted
alone, an array waiting in campaign submit for room under ``--max-submit-jobs``, and ``campaign cancel``
stopping every array, and a submit still waiting. The arithmetic is in tests/test_chunks.py.
"""
from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from campaign import shell
from campaign.scheduling.backends import base
from campaign.scheduling.backends.slurm import SlurmBackend
from campaign.scheduling.cancel import cancel_campaign
from cli.campaign import main
from campaign.scheduling.profile import SubmitOptions
from campaign.layout import CampaignLayout
from campaign.running.hosts import same_process_alive
from campaign.running.recovery import read_state
from campaign.scheduling.submissions import read_submissions
from conftest import break_with_unknown_command, plan_smoke
from test_slurm_real import job_ended, status, wait_for

pytestmark = pytest.mark.slurm
runs_liggghts = pytest.mark.liggghts
SEVEN = [0.3, 0.33, 0.36, 0.39, 0.42, 0.45, 0.5]


@pytest.fixture
def cluster_of_4(slurm_cluster) -> None:
    """The test cluster, checked to have the MaxArraySize these tests are about."""
    size = SlurmBackend().config().get("MaxArraySize")
    if size != "4":
        pytest.fail(f"the test cluster has MaxArraySize = {size}, not 4: run .ci/slurm-up, which restarts "
                    f"slurmctld with its config (jobs are kept)", pytrace=False)


@pytest.fixture
def campaigns(tmp_path: Path) -> Iterator[Callable[..., CampaignLayout]]:
    """``campaigns(amplitudes, **keys)`` plans a smoke campaign; afterwards its jobs still queued are cancelled
    (a failed test leaves nothing on the shared cluster)."""
    planned: list[CampaignLayout] = []

    def plan(amplitudes_mm: list[float], **keys: float | str) -> CampaignLayout:
        planned.append(plan_smoke(tmp_path / f"c{len(planned)}", amplitudes_mm, **keys))
        return planned[-1]

    yield plan
    for layout in planned:
        cancel_campaign(layout.root, wait_s=30)


def submit(layout: CampaignLayout, capsys, *args: str) -> tuple[str, str]:
    """``campaign submit DIR ARGS``; what it printed on stdout and stderr."""
    capsys.readouterr()
    assert main(["submit", str(layout.root), *args]) == 0
    return capsys.readouterr()


@runs_liggghts
def test_seven_runs_in_two_arrays_end_done_and_throttle_1_holds_across_them(cluster_of_4, campaigns, capsys):
    layout = campaigns(SEVEN)
    ids = layout.run_ids()
    out, err = submit(layout, capsys, "--throttle", "1")
    first, second = read_submissions(layout)
    assert f"submitted 7 run(s) as 2 slurm array jobs {first.job_id}, {second.job_id}" in out
    assert (first.tasks, first.offset, first.after) == (dict(enumerate(ids[:4])), 0, [])
    assert (second.tasks, second.offset, second.after) == ({4: ids[4], 5: ids[5], 6: ids[6]}, 4, [first.job_id])
    assert f"queued slurm job {second.job_id}, after {first.job_id}: job array 2 of 2" in err
    assert "#SBATCH --array=0-3%1\n" in (layout.root / first.script).read_text()
    second_script = (layout.root / second.script).read_text()
    assert "#SBATCH --array=0-2%1\n" in second_script and "+ 4 ))" in second_script
    shown = shell.run(["scontrol", "-o", "show", "job", second.job_id], check=True).stdout
    assert f"Dependency=afterany:{first.job_id}_*" in shown  # SLURM holds it until the first array has ended
    assert "nothing to submit" in submit(layout, capsys)[0]

    job_ended(layout, first.job_id, 4)
    job_ended(layout, second.job_id, 3)
    rows = status(layout, capsys)
    assert {r: rows[r]["state"] for r in ids} == dict.fromkeys(ids, "done")
    assert [rows[r]["job_id"] for r in ids[4:]] == [f"{second.job_id}_{i}" for i in range(3)]
    capsys.readouterr()
    assert main(["status", str(layout.root)]) == 0
    assert "\n7 runs: 7 done" in capsys.readouterr().out  # one table, one summary over both arrays
    log = (layout.job_logs_dir / f"{second.job_id}_0.out").read_text()
    assert f"campaign: task 4 ({ids[4]}) of {layout.root}" in log

    # the throttle across the campaign: one run at a time, by the runs' own records (second resolution)
    spans = sorted((read_state(layout.run(r)).started_at, read_state(layout.run(r)).finished_at) for r in ids)
    assert all(start and end for start, end in spans)
    overlaps = [(a, b) for a, b in zip(spans, spans[1:]) if b[0] < a[1]]
    assert overlaps == [], f"runs overlapped under --throttle 1: {overlaps}"


@runs_liggghts
def test_a_failed_run_of_the_second_array_is_resubmitted_alone(cluster_of_4, campaigns, capsys, monkeypatch):
    """Also: under --max-submit-jobs 4 the second array waits in campaign submit until the queue has room."""
    monkeypatch.setattr(base, "ROOM_POLL_S", 0.5)
    layout = campaigns(SEVEN)
    ids = layout.run_ids()
    broken = ids[5]
    deck = layout.run(broken).deck
    intact = deck.read_text()
    break_with_unknown_command(layout, broken)
    out, err = submit(layout, capsys, "--max-submit-jobs", "4")
    first, second = read_submissions(layout)
    assert "job array 2 of 2 (rows 4-6) waits here for room" in err and "submitted 7 run(s)" in out
    # queued when at most 4 - 3 = 1 of the user's jobs was left: 3 of the first array's runs had ended
    # (the fourth may be running still; a run records its end before its task leaves the queue)
    ends = [read_state(layout.run(r)).finished_at for r in ids[:4]]
    assert len([end for end in ends if end is not None and end <= second.submitted_at]) >= 3, \
        (second.submitted_at, ends)
    job_ended(layout, second.job_id, 3)
    rows = status(layout, capsys)
    assert {r: rows[r]["state"] for r in ids} == {**dict.fromkeys(ids, "done"), broken: "failed"}
    assert rows[broken]["job_id"] == f"{second.job_id}_1"
    assert read_state(layout.run(broken)).cause == "edited_deck"  # refused before LIGGGHTS started

    deck.write_text(intact)
    out, _ = submit(layout, capsys, "--only-failed")
    third = read_submissions(layout)[-1]
    assert f"submitted 1 run(s) as slurm array job {third.job_id}" in out
    assert (third.tasks, third.offset) == ({5: broken}, 5)
    script = (layout.root / third.script).read_text()
    assert "#SBATCH --array=0\n" in script and "+ 5 ))" in script
    job_ended(layout, third.job_id, 1)
    rows = status(layout, capsys)
    assert {r: rows[r]["state"] for r in ids} == dict.fromkeys(ids, "done")
    # the edited deck was refused before LIGGGHTS started (edited_deck), so the resubmitted task made its one attempt
    assert {r: read_state(layout.run(r)).attempt for r in ids} == dict.fromkeys(ids, 1)


@runs_liggghts
def test_cancel_stops_every_array_of_the_campaign(cluster_of_4, campaigns, capsys):
    layout = campaigns(SEVEN, shake_s=1.0)  # about a minute each: cancelled long before the end
    ids = layout.run_ids()
    submit(layout, capsys)
    first, second = read_submissions(layout)
    started = wait_for(lambda: [r for r in ids if read_state(layout.run(r)).state == "running"], "a run's start")
    capsys.readouterr()
    assert main(["cancel", str(layout.root)]) == 0
    out = capsys.readouterr().out
    assert f"cancelled 2 array job(s) (slurm {first.job_id}, slurm {second.job_id}; 7 task(s))" in out
    assert "7 cancelled; resubmit them with: campaign submit" in out
    assert SlurmBackend().live_jobs([first.job_id, second.job_id]) == set()
    rows = status(layout, capsys)
    assert {r: rows[r]["state"] for r in ids} == dict.fromkeys(ids, "cancelled")
    for run_id in started:  # the runner stopped LIGGGHTS and wrote its end
        state = read_state(layout.run(run_id))
        assert state.state == "failed" and not same_process_alive(state.child_pid, state.child_started)
    recorded = json.loads(layout.scheduler.read_text())["submissions"]
    assert all(s["cancelled_at"] for s in recorded)
    capsys.readouterr()
    assert main(["cancel", str(layout.root)]) == 0
    assert "nothing to cancel: no job of this campaign is in the queue (7 cancelled)" in capsys.readouterr().out
    capsys.readouterr()
    assert main(["submit", str(layout.root), "--only-failed", "--dry-run"]) == 0
    assert "dry run: 7 run(s) would be submitted in 2 job arrays" in capsys.readouterr().err


def test_cancel_stops_a_submit_waiting_for_room(cluster_of_4, tmp_path, monkeypatch):
    """The first array fills --max-submit-jobs 4; while the second waits, campaign cancel (called from the
    submit's own report line, so no thread or timing is involved) cancels the first and stops the wait."""
    monkeypatch.setattr(base, "ROOM_POLL_S", 0.2)
    root = tmp_path / "camp"
    root.mkdir()
    (root / "manifest.csv").write_text("run_id\n" + "".join(f"r{i}\n" for i in range(7)))
    fake = tmp_path / "fake-campaign"
    fake.write_text("#!/bin/bash\nsleep 120\n")
    fake.chmod(0o755)
    layout = CampaignLayout(root)
    lines: list[str] = []
    summaries: list[str] = []

    def report(line: str) -> None:
        lines.append(line)
        if "waits here for room" in line:
            summaries.append(cancel_campaign(root, wait_s=30).summary(layout))

    try:
        queued = SlurmBackend(command=[str(fake)]).submit(layout, [f"r{i}" for i in range(7)],
                                                          SubmitOptions(max_submit_jobs=4), report=report)
    finally:
        cancel_campaign(root, wait_s=30)
    assert [s.tasks for s in queued] == [{i: f"r{i}" for i in range(4)}]
    assert summaries and summaries[0].startswith(f"cancelled 1 array job(s) (slurm {queued[0].job_id}; 4 task(s))")
    assert lines[-1] == ("job array 2 of 2 (rows 4-6) is not queued: campaign cancel cancelled this campaign "
                         "meanwhile")
    assert [s.job_id for s in read_submissions(layout)] == [queued[0].job_id]
    views = SlurmBackend().views(layout)
    assert {r: v.state for r, v in views.items()} == {f"r{i}": "cancelled" for i in range(4)}


def test_no_wait_leaves_what_does_not_fit_planned_and_a_throttle_waits_for_earlier_arrays(cluster_of_4, tmp_path):
    """--no-wait queues the first array (4 jobs under --max-submit-jobs 4) and leaves rows 4-6; a later
    submit of those with --throttle 2 starts after the campaign's array still in the queue."""
    root = tmp_path / "camp"
    root.mkdir()
    (root / "manifest.csv").write_text("run_id\n" + "".join(f"r{i}\n" for i in range(7)))
    fake = tmp_path / "fake-campaign"
    fake.write_text("#!/bin/bash\nsleep 120\n")
    fake.chmod(0o755)
    layout = CampaignLayout(root)
    backend = SlurmBackend(command=[str(fake)])
    lines: list[str] = []
    try:
        (first,) = backend.submit(layout, [f"r{i}" for i in range(7)], SubmitOptions(max_submit_jobs=4),
                                  report=lines.append, wait=False)
        assert first.tasks == {i: f"r{i}" for i in range(4)}
        assert lines[-1].startswith("job array 2 of 2 (rows 4-6) is not queued: ")
        assert "more would pass max_submit_jobs = 4; it and the arrays after it stay planned" in lines[-1]
        (second,) = backend.submit(layout, ["r4", "r5", "r6"], SubmitOptions(throttle=2), report=lines.append)
        assert (second.offset, second.after) == (4, [first.job_id])
        shown = shell.run(["scontrol", "-o", "show", "job", second.job_id], check=True).stdout
        assert f"Dependency=afterany:{first.job_id}_*" in shown
    finally:
        cancel_campaign(root, wait_s=30)
