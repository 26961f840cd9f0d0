"""``campaign submit`` and ``campaign status`` against a real one-node SLURM (tests/slurm_fixture.py).

Each test submits real job arrays whose tasks run ``campaign run DIR --task-index I`` on short smoke
runs (about 3 s each; two 1-CPU tasks at a time on 2 cores). In CI a SLURM that cannot start fails
these tests; elsewhere they skip. TIMEOUT and NODE_FAIL are not produced here (a timeout costs over a
minute): tests/test_slurm_views.py covers them with a fake runner.
"""
from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import pytest

from campaign import shell
from campaign.scheduling.backends.base import JobArray
from campaign.scheduling.backends.slurm import SlurmBackend, TaskRecord
from cli.campaign import main
from campaign.scheduling.profile import SubmitOptions
from campaign.errors import RunError
from campaign.layout import CampaignLayout
from campaign.running.recovery import read_state
from campaign.scheduling.submissions import read_submissions
from conftest import break_with_unknown_command, plan_smoke

pytestmark = pytest.mark.slurm
#: the tests whose tasks run real smoke runs (the last one runs a stand-in for campaign)
runs_liggghts = pytest.mark.liggghts
LIVE = ("queued", "running")


def wait_for(predicate, what: str, timeout_s: float = 150.0, every_s: float = 0.5):
    """Poll ``predicate()`` until it returns something truthy; fail naming ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(every_s)
    pytest.fail(f"{what} did not happen within {timeout_s:.0f} s")


def job_ended(layout: CampaignLayout, job_id: str, n_tasks: int) -> dict[int, TaskRecord]:
    """Wait until every task of array job ``job_id`` has ended; return SLURM's records by task index."""
    backend = SlurmBackend()

    def ended() -> dict[int, TaskRecord] | None:
        records = {k[1]: r for k, r in backend.task_records(layout).items() if k[0] == job_id}
        if len(records) == n_tasks and all(r.state not in LIVE for r in records.values()):
            return records
        return None
    return wait_for(ended, f"the end of every task of array job {job_id}")


def status(layout: CampaignLayout, capsys) -> dict[str, dict]:
    """``campaign status DIR --json`` by run id."""
    capsys.readouterr()
    assert main(["status", str(layout.root), "--json"]) == 0
    return {row["run_id"]: row for row in json.loads(capsys.readouterr().out)}


def submit(layout: CampaignLayout, capsys, *args: str) -> str:
    """``campaign submit DIR ARGS``; returns what it printed."""
    capsys.readouterr()
    assert main(["submit", str(layout.root), *args]) == 0
    return capsys.readouterr().out


@runs_liggghts
def test_smoke_array_ends_with_every_run_done(slurm_cluster, tmp_path, capsys):
    layout = plan_smoke(tmp_path, [0.3, 0.39, 0.5, 0.6])
    ids = layout.run_ids()
    printed = submit(layout, capsys, "--throttle", "2")
    (submission,) = read_submissions(layout)
    assert f"submitted 4 run(s) as slurm array job {submission.job_id}" in printed
    assert submission.tasks == dict(enumerate(ids)) and submission.options["throttle"] == 2
    script = (layout.root / submission.script).read_text()
    assert "#SBATCH --array=0-3%2" in script and f"run {layout.root} --ranks 1" in script

    # queued or running in a recorded submission: a second submit takes none of them
    assert "nothing to submit" in submit(layout, capsys)
    assert len(read_submissions(layout)) == 1

    records = job_ended(layout, submission.job_id, 4)
    assert {i: r.slurm_state for i, r in records.items()} == dict.fromkeys(range(4), "COMPLETED")
    rows = status(layout, capsys)
    assert {r: rows[r]["state"] for r in ids} == dict.fromkeys(ids, "done")
    assert rows[ids[0]]["job_id"] == f"{submission.job_id}_0"
    for index in range(4):
        log = layout.job_logs_dir / f"{submission.job_id}_{index}.out"
        assert f"campaign: task {index} ({ids[index]}) of {layout.root}" in log.read_text()
    assert "nothing to submit (4 done)" in submit(layout, capsys)
    assert "nothing to submit (4 done)" in submit(layout, capsys, "--only-failed")
    assert len(read_submissions(layout)) == 1


@runs_liggghts
def test_failed_run_is_reported_and_resubmitted_alone(slurm_cluster, tmp_path, capsys):
    layout = plan_smoke(tmp_path, [0.3, 0.39])
    good, broken = layout.run_ids()
    deck = layout.run(broken).deck
    intact = deck.read_text()
    break_with_unknown_command(layout, broken)
    submit(layout, capsys)
    first = read_submissions(layout)[0]
    records = job_ended(layout, first.job_id, 2)
    assert records[1].slurm_state == "FAILED" and records[1].exit_code == "1:0"  # campaign run exits 1
    rows = status(layout, capsys)
    assert rows[good]["state"] == "done"
    assert rows[broken]["state"] == "failed" and "is not the deck that was planned" in rows[broken]["reason"]
    assert "nothing to submit (1 done, 1 failed); resubmit" in submit(layout, capsys)

    deck.write_text(intact)
    printed = submit(layout, capsys, "--only-failed")
    second = read_submissions(layout)[-1]
    assert f"submitted 1 run(s) as slurm array job {second.job_id}" in printed
    assert second.tasks == {1: broken}
    assert "#SBATCH --array=1\n" in (layout.root / second.script).read_text()
    job_ended(layout, second.job_id, 1)
    rows = status(layout, capsys)
    assert rows[good]["state"] == rows[broken]["state"] == "done"
    # the edited deck was refused before LIGGGHTS started (edited_deck), so the resubmitted task made its one attempt
    assert read_state(layout.run(broken)).attempt == 1 and read_state(layout.run(good)).attempt == 1


@runs_liggghts
def test_cancelled_task_shows_as_cancelled(slurm_cluster, tmp_path, capsys):
    layout = plan_smoke(tmp_path, [0.3], shake_s=1.0)  # about a minute: it is cancelled long before its end
    (run_id,) = layout.run_ids()
    submit(layout, capsys)
    job_id = read_submissions(layout)[0].job_id
    wait_for(lambda: read_state(layout.run(run_id)).state == "running", "the run's start")
    assert "nothing to submit (1 running)" in submit(layout, capsys, "--only-failed")
    shell.run(["scancel", job_id], check=True)
    records = job_ended(layout, job_id, 1)
    assert records[0].slurm_state == "CANCELLED"
    row = status(layout, capsys)[run_id]
    assert row["state"] == "cancelled" and "CANCELLED" in row["reason"] and row["source"] == "scheduler"
    capsys.readouterr()
    assert main(["status", str(layout.root)]) == 0
    assert "cancelled" in capsys.readouterr().out
    assert "nothing to submit (1 cancelled); resubmit" in submit(layout, capsys)
    capsys.readouterr()
    assert main(["submit", str(layout.root), "--only-failed", "--dry-run"]) == 0
    out, err = capsys.readouterr()
    assert "#SBATCH --array=0\n" in out and "dry run: 1 run(s) would be submitted" in err


FAKE_CAMPAIGN = """\
#!/bin/bash
# stands in for `campaign`: called as  run DIR --ranks R --retry-failed --task-index I --expect-run-id ID
while [ $# -gt 0 ]; do [ "$1" = --task-index ] && index=$2; shift; done
case $index in
  0) mpirun --allow-run-as-root -np 2 hostname ;;   # the allocation must hold 2 slots for 2 ranks
  1) exit 3 ;;
  2) sleep 120 ;;
esac
"""


def test_real_states_of_a_trivial_array_and_mpi_inside_a_task(slurm_cluster, tmp_path):
    """COMPLETED, FAILED (exit 3) and CANCELLED as SLURM reports them, in a folder whose name has a space;
    task 0 starts 2 MPI ranks inside its --ntasks=2 allocation."""
    root = tmp_path / "a campaign"
    root.mkdir()
    (root / "manifest.csv").write_text("run_id\nr0\nr1\nr2\n")
    fake = tmp_path / "fake-campaign"
    fake.write_text(FAKE_CAMPAIGN)
    fake.chmod(0o755)
    layout = CampaignLayout(root)
    backend = SlurmBackend(command=[str(fake)])
    (submission,) = backend.submit(layout, ["r0", "r1", "r2"], SubmitOptions(ranks=2))
    job_id = submission.job_id
    wait_for(lambda: (v := backend.views(layout).get("r2")) is not None and v.state == "running", "task 2's start")
    shell.run(["scancel", f"{job_id}_2"], check=True)
    records = job_ended(layout, job_id, 3)
    assert [(records[i].slurm_state, records[i].exit_code) for i in range(3)] == \
        [("COMPLETED", "0:0"), ("FAILED", "3:0"), ("CANCELLED", "0:15")]
    assert records[1].reason == "NonZeroExitCode"
    views = backend.views(layout)
    assert {r: v.state for r, v in views.items()} == {"r0": "done", "r1": "failed", "r2": "cancelled"}
    assert views["r1"].detail == f"SLURM {job_id}_1 FAILED, reason NonZeroExitCode, exit 3:0"
    out = (layout.job_logs_dir / f"{job_id}_0.out").read_text()
    assert out.count("\n") >= 3 and len([line for line in out.splitlines() if not line.startswith("campaign:")]) == 2
    # the jobcomp file (configured by .ci/slurm-up) holds one permanent line per ended task
    comp = wait_for(lambda: [r for r in backend._jobcomp_records() if r.array_job_id == job_id and
                             len([x for x in backend._jobcomp_records() if x.array_job_id == job_id]) == 3],
                    "three jobcomp lines", timeout_s=30)
    assert sorted((r.task_index, r.slurm_state) for r in comp) == [(0, "COMPLETED"), (1, "FAILED"), (2, "CANCELLED")]
    assert Path(slurm_cluster.conf).is_file()


class _TwoArrays(SlurmBackend):
    """SLURM with the runs of one submission split into two job arrays (the seam `arrays` is for); the second
    one may ask for a partition the cluster does not have, which sbatch refuses."""

    def __init__(self, *args, second_partition: str | None = None, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.second_partition = second_partition

    def arrays(self, layout, tasks, options, limits):
        first, second = dict(list(tasks.items())[:2]), dict(list(tasks.items())[2:])
        return [JobArray(first, options), JobArray(second, replace(options, partition=self.second_partition))]


def test_one_submission_records_each_of_its_arrays(slurm_cluster, tmp_path):
    """The generic flow queues and records every array of a submission, numbered in turn; when sbatch refuses
    an array, the ones queued before it stay on record and nothing is recorded for it."""
    root = tmp_path / "camp"
    root.mkdir()
    (root / "manifest.csv").write_text("run_id\nr0\nr1\nr2\nr3\n")
    fake = tmp_path / "fake-campaign"
    fake.write_text("#!/bin/bash\nexit 0\n")
    fake.chmod(0o755)
    layout = CampaignLayout(root)
    backend = _TwoArrays(command=[str(fake)])
    first, second = backend.submit(layout, ["r0", "r1", "r2"], SubmitOptions())
    assert (first.number, first.tasks, second.number, second.tasks) == (1, {0: "r0", 1: "r1"}, 2, {2: "r2"})
    assert first.job_id != second.job_id and read_submissions(layout) == [first, second]
    assert "#SBATCH --array=0-1\n" in (root / first.script).read_text()
    assert "#SBATCH --array=2\n" in (root / second.script).read_text()
    for submission in (first, second):
        job_ended(layout, submission.job_id, len(submission.tasks))
    assert {r: v.state for r, v in backend.views(layout).items()} == {"r0": "done", "r1": "done", "r2": "done"}

    refused = _TwoArrays(command=[str(fake)], second_partition="no-such-partition")
    with pytest.raises(RunError, match=r"(?s)sbatch --parsable .* exited with 1: .*[Pp]artition.*; 1 job array\(s\) "
                                       r"queued before it stay queued \(\d+\); the runs of job array 2 and after "
                                       r"stay planned"):
        refused.submit(layout, ["r0", "r1", "r3"], SubmitOptions())
    recorded = read_submissions(layout)
    assert [s.number for s in recorded] == [1, 2, 3] and recorded[-1].tasks == {0: "r0", 1: "r1"}
    job_ended(layout, recorded[-1].job_id, 2)
