"""The execution interface: one contract test of the handle (execute, states, wait, cancel) that the local backend
(a detached job on this machine) and the real one-node SLURM both pass, as every dump reader passes one reader
contract. Real LIGGGHTS runs of the short smoke scene (seconds each)."""
from __future__ import annotations

import os
import signal
import threading
import time

import pytest

from campaign.layout import CampaignLayout
from campaign.running.recovery import read_state
from campaign.scheduling.execution import ENDED, WaitStopped, execute, follow
from campaign.scheduling.submissions import read_submissions

pytestmark = pytest.mark.liggghts

BACKENDS = ["local", pytest.param("slurm", marks=pytest.mark.slurm)]
#: a smoke run that shakes long enough (about 20 s of CPU) to be caught running
LONG = {"shake_s": 0.5}


@pytest.fixture(params=BACKENDS)
def backend(request: pytest.FixtureRequest) -> str:
    if request.param == "slurm":
        request.getfixturevalue("slurm_cluster")
    return request.param


def wait_until(predicate, timeout_s: float = 120.0, poll_s: float = 0.3) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(poll_s)


def test_execute_queues_the_runs_and_wait_ends_when_every_run_is_done(backend, smoke_campaign):
    layout: CampaignLayout = smoke_campaign([0.3, 0.39])
    execution = execute(layout.root, backend=backend)
    (submission,) = execution.submissions
    assert submission.backend == backend and sorted(submission.tasks.values()) == sorted(layout.run_ids())
    assert set(execution.states(fresh=True).values()) <= {"queued", "running", "done"}
    assert execution.wait(timeout_s=600, poll_s=0.5) == {run_id: "done" for run_id in layout.run_ids()}
    assert execution.ended()
    again = execute(layout.root, backend=backend)  # nothing left to queue: the handle follows the done runs
    assert again.submissions == [] and again.wait(timeout_s=30) == {r: "done" for r in layout.run_ids()}
    assert len(read_submissions(layout)) == 1


def test_cancel_ends_the_runs_and_a_new_execution_takes_them_again(backend, smoke_campaign):
    layout: CampaignLayout = smoke_campaign([0.3], **LONG)
    (run_id,) = layout.run_ids()
    execution = execute(layout.root, backend=backend)
    wait_until(lambda: read_state(layout.run(run_id)).state == "running")
    cancelled = execution.cancel(wait_s=60)
    assert [s.job_id for s in cancelled] == [s.job_id for s in execution.submissions]
    states = execution.wait(timeout_s=120, poll_s=0.5)
    assert states[run_id] in ("cancelled", "failed"), states
    assert read_state(layout.run(run_id)).cause == "interrupted"  # the runner stopped LIGGGHTS and said so
    retry = execute(layout.root, backend=backend)  # an interrupted run is not at fault: taken up again
    assert len(retry.submissions) == 1
    assert retry.wait(timeout_s=600, poll_s=0.5) == {run_id: "done"}


def test_a_signal_stops_the_wait_but_not_the_runs(backend, smoke_campaign):
    layout: CampaignLayout = smoke_campaign([0.3], **LONG)
    (run_id,) = layout.run_ids()
    execution = execute(layout.root, backend=backend)
    wait_until(lambda: read_state(layout.run(run_id)).state == "running")
    timer = threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGTERM))
    timer.start()
    try:
        with pytest.raises(WaitStopped, match=r"stopped waiting \(SIGTERM\) with 1 running of 1 runs: they go on"):
            execution.wait(timeout_s=120, poll_s=0.2)
    finally:
        timer.cancel()
    assert read_state(layout.run(run_id)).state == "running"  # the run goes on
    assert follow(layout.root).wait(timeout_s=600, poll_s=0.5) == {run_id: "done"}  # and is waited for again


def test_a_run_that_no_job_holds_ends_the_wait_as_stalled(backend, smoke_campaign):
    layout: CampaignLayout = smoke_campaign([0.3, 0.39])
    first, second = layout.run_ids()
    execute(layout.root, backend=backend, run_ids=[first]).wait(timeout_s=600, poll_s=0.5)
    states = follow(layout.root).wait(timeout_s=60, poll_s=0.5)
    assert states == {first: "done", second: "stalled"}
    assert set(states.values()) <= set(ENDED)


def test_a_killed_local_job_leaves_its_run_failed_not_waited_for_forever(smoke_campaign):
    from campaign.scheduling.backends.local import parse_job_id_words
    layout: CampaignLayout = smoke_campaign([0.3], **LONG)
    (run_id,) = layout.run_ids()
    execution = execute(layout.root, backend="local")
    wait_until(lambda: read_state(layout.run(run_id)).state == "running")
    _host, pid, _start = parse_job_id_words(execution.submissions[0].job_id)
    os.killpg(pid, signal.SIGKILL)  # the job dies without a word (its LIGGGHTS, in a group of its own, is
    # stopped when the test ends): no runner writes the end
    states = execution.wait(timeout_s=60, poll_s=0.5)
    assert states == {run_id: "failed"}
    status = execution.statuses()[run_id]
    assert status.source == "scheduler" and "ended without finishing this run" in status.reason
