"""SLURM's view of a campaign: parsers of real squeue/scontrol/jobcomp text, and ``views`` on states the
real one-node SLURM cannot produce on demand (TIMEOUT takes over a minute; NODE_FAIL needs a node to die),
through a fake :data:`campaign.shell.RUNNER`.

The text below is what Slurm 22.05.8 printed on the test cluster (.ci/slurm-up), scontrol lines cut to
the fields the parser reads plus their neighbours.
"""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from campaign import shell
from campaign.scheduling.backends.base import SchedulerView
from campaign.scheduling.backends.slurm import (SlurmBackend, TaskRecord, merge_records, parse_config, parse_jobcomp,
                                     parse_sbatch_job_id, parse_scontrol_jobs, parse_squeue, state_word)
from campaign.errors import RunError
from campaign.layout import CampaignLayout
from campaign.running.state import RunState
from campaign.scheduling.submissions import Submission, record_submission

SQUEUE = """\
1|2|CANCELLED|None
1|0|COMPLETED|None
1|3|FAILED|JobLaunchFailure
1|1|FAILED|NonZeroExitCode
5|1|PENDING|JobArrayTaskLimit
5|2|PENDING|JobArrayTaskLimit
5|0|RUNNING|None
7|N/A|RUNNING|None
"""
SCONTROL = """\
JobId=1 ArrayJobId=1 ArrayTaskId=3 ArrayTaskThrottle=3 JobName=t.sh UserId=root(0) JobState=FAILED Reason=JobLaunchFailure Dependency=(null) Requeue=0 ExitCode=0:11 RunTime=00:00:00 SubmitTime=2026-12-14T01:30:14 Command=/tmp/exp/t.sh WorkDir=/tmp/exp
JobId=4 ArrayJobId=1 ArrayTaskId=2 ArrayTaskThrottle=3 JobName=t.sh UserId=root(0) JobState=CANCELLED Reason=None Dependency=(null) Requeue=0 ExitCode=0:15 RunTime=00:00:04 SubmitTime=2026-12-14T01:30:14 Command=/tmp/exp/t.sh WorkDir=/tmp/exp
JobId=3 ArrayJobId=1 ArrayTaskId=1 ArrayTaskThrottle=3 JobName=t.sh UserId=root(0) JobState=FAILED Reason=NonZeroExitCode Dependency=(null) Requeue=0 ExitCode=3:0 RunTime=00:00:00 SubmitTime=2026-12-14T01:30:14 Command=/tmp/exp/t.sh WorkDir=/tmp/exp
JobId=2 ArrayJobId=1 ArrayTaskId=0 ArrayTaskThrottle=3 JobName=t.sh UserId=root(0) JobState=COMPLETED Reason=None Dependency=(null) Requeue=0 ExitCode=0:0 RunTime=00:00:00 SubmitTime=2026-12-14T01:30:14 Command=/tmp/exp/t.sh WorkDir=/tmp/exp
JobId=5 ArrayJobId=5 ArrayTaskId=1-5%1 ArrayTaskThrottle=1 JobName=wrap UserId=root(0) JobState=PENDING Reason=JobArrayTaskLimit Dependency=(null) ExitCode=0:0 SubmitTime=2026-12-14T01:31:02
"""
JOBCOMP = """\
JobId=2 UserId=root(0) GroupId=root(0) Name=t.sh JobState=COMPLETED Partition=debug TimeLimit=UNLIMITED StartTime=2026-12-14T01:30:15 EndTime=2026-12-14T01:30:15 NodeList=localhost NodeCnt=1 ProcCnt=1 WorkDir=/tmp/exp ReservationName= Tres=cpu=1,mem=21694M,node=1,billing=1 Account= QOS= WcKey= Cluster=unknown SubmitTime=2026-12-14T01:30:14 EligibleTime=2026-12-14T01:30:15 ArrayJobId=1 ArrayTaskId=0 DerivedExitCode=0:0 ExitCode=0:0
JobId=3 UserId=root(0) GroupId=root(0) Name=t.sh JobState=FAILED Partition=debug TimeLimit=UNLIMITED StartTime=2026-12-14T01:30:15 EndTime=2026-12-14T01:30:15 NodeList=localhost NodeCnt=1 ProcCnt=1 WorkDir=/tmp/exp ReservationName= Tres=cpu=1,mem=21694M,node=1,billing=1 Account= QOS= WcKey= Cluster=unknown SubmitTime=2026-12-14T01:30:14 EligibleTime=2026-12-14T01:30:15 ArrayJobId=1 ArrayTaskId=1 DerivedExitCode=0:0 ExitCode=3:0
JobId=4 UserId=root(0) GroupId=root(0) Name=t.sh JobState=CANCELLED Partition=debug TimeLimit=UNLIMITED StartTime=2026-12-14T01:30:18 EndTime=2026-12-14T01:30:22 NodeList=localhost NodeCnt=1 ProcCnt=1 WorkDir=/tmp/exp ReservationName= Tres=cpu=1,mem=21694M,node=1,billing=1 Account= QOS= WcKey= Cluster=unknown SubmitTime=2026-12-14T01:30:14 EligibleTime=2026-12-14T01:30:15 ArrayJobId=1 ArrayTaskId=2 DerivedExitCode=0:0 ExitCode=0:0
JobId=9 UserId=root(0) GroupId=root(0) Name=wrap JobState=COMPLETED Partition=debug TimeLimit=UNLIMITED NodeList=localhost SubmitTime=2026-12-14T01:40:00 DerivedExitCode=0:0 ExitCode=0:0
"""
CONFIG = """\
Configuration data as of 2026-12-14T01:31:10
AccountingStorageType   = (null)
JobCompHost             = localhost
JobCompLoc              = {jobcomp}
JobCompType             = jobcomp/filetxt
MaxArraySize            = {max_array_size}
MinJobAge               = 600 sec
"""


def test_parse_squeue_skips_non_array_jobs():
    records = parse_squeue(SQUEUE)
    assert len(records) == 7
    assert records[0] == TaskRecord("1", 2, "CANCELLED", reason="None", source="squeue")
    assert [(r.task_index, r.state) for r in records if r.array_job_id == "5"] == [(1, "queued"), (2, "queued"),
                                                                                 (0, "running")]


def test_parse_scontrol_expands_pending_ranges_and_reads_exit_codes():
    records = {(r.array_job_id, r.task_index): r for r in parse_scontrol_jobs(SCONTROL)}
    assert records[("1", 1)].exit_code == "3:0" and records[("1", 1)].reason == "NonZeroExitCode"
    assert records[("1", 3)].exit_code == "0:11"
    assert [k for k in records if k[0] == "5"] == [("5", i) for i in range(1, 6)]
    assert records[("5", 4)].slurm_state == "PENDING"


def test_parse_jobcomp_keeps_array_tasks_only():
    records = parse_jobcomp(JOBCOMP)
    assert [(r.task_index, r.slurm_state) for r in records] == [(0, "COMPLETED"), (1, "FAILED"), (2, "CANCELLED")]
    assert records[0].submit_time == "2026-12-14T01:30:14"


@pytest.mark.parametrize("slurm, word", [("COMPLETED", "done"), ("PENDING", "queued"), ("RUNNING", "running"),
                                         ("COMPLETING", "running"), ("FAILED", "failed"), ("NODE_FAIL", "failed"),
                                         ("OUT_OF_MEMORY", "failed"), ("CANCELLED", "cancelled"),
                                         ("CANCELLED by 0", "cancelled"), ("TIMEOUT", "timeout"),
                                         ("PREEMPTED", "failed"), ("WEIRD", "unknown"), ("", "unknown")])
def test_state_words(slurm, word):
    assert state_word(slurm) == word


def test_details_name_the_task_state_reason_and_exit():
    record = parse_scontrol_jobs(SCONTROL)[2]
    assert record.detail() == "SLURM 1_1 FAILED, reason NonZeroExitCode, exit 3:0"
    assert TaskRecord("4", 0, "COMPLETED", reason="None", exit_code="0:0").detail() == "SLURM 4_0 COMPLETED"


def test_parse_sbatch_job_id():
    assert parse_sbatch_job_id("12\n") == "12"
    assert parse_sbatch_job_id("12;cluster\n") == "12"
    with pytest.raises(RunError, match="holds no job id"):
        parse_sbatch_job_id("sbatch: error: Batch job submission failed\n")


def test_parse_config():
    config = parse_config(CONFIG.format(jobcomp="/x/jobcomp.txt", max_array_size=1001))
    assert config["JobCompLoc"] == "/x/jobcomp.txt" and config["MaxArraySize"] == "1001"


def test_jobcomp_fills_forgotten_tasks_but_not_from_an_earlier_job_with_the_same_id():
    live = [TaskRecord("1", 0, "RUNNING", source="squeue")]
    permanent = parse_jobcomp(JOBCOMP)
    merged = merge_records(live, [], permanent, {"1": "2026-12-14T01:30:14"})
    assert merged[("1", 0)].slurm_state == "RUNNING"  # the live view wins
    assert merged[("1", 2)].slurm_state == "CANCELLED" and merged[("1", 2)].source == "jobcomp"
    # submitted an hour after those lines were written: job 1 is another job now (ids restart after a wipe)
    later = merge_records([], [], permanent, {"1": "2026-12-14T02:30:14"})
    assert later == {}


# --- views through a fake RUNNER ------------------------------------------------------------------


class FakeSlurm:
    """Answers squeue, scontrol and sbatch like SLURM would, from fixed text; records the calls."""

    def __init__(self, squeue: str, scontrol: str, jobcomp_path: Path, squeue_code: int = 0,
                 squeue_error: str = "", max_array_size: int = 1001) -> None:
        self.squeue, self.scontrol, self.jobcomp_path = squeue, scontrol, jobcomp_path
        self.max_array_size = max_array_size
        self.squeue_code, self.squeue_error = squeue_code, squeue_error
        self.calls: list[list[str]] = []

    def __call__(self, argv, **_kwargs) -> subprocess.CompletedProcess[str]:
        argv = list(argv)
        self.calls.append(argv)
        if argv[0] == "squeue":
            return subprocess.CompletedProcess(argv, self.squeue_code, self.squeue, self.squeue_error)
        if argv[:3] == ["scontrol", "show", "config"]:
            text = CONFIG.format(jobcomp=self.jobcomp_path, max_array_size=self.max_array_size)
            return subprocess.CompletedProcess(argv, 0, text, "")
        if argv[:3] == ["scontrol", "-o", "show"]:
            lines = [line for line in self.scontrol.splitlines() if f"ArrayJobId={argv[4]} " in line]
            return subprocess.CompletedProcess(argv, 0, "\n".join(lines) + "\n", "")
        if argv[0] == "sbatch":
            return subprocess.CompletedProcess(argv, 0, "42\n", "")
        raise AssertionError(f"unexpected command {argv}")


@pytest.fixture
def fake_slurm(tmp_path, monkeypatch):
    """Stub programs on PATH (shell.run checks they exist) and a fake RUNNER answering for them."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for name in ("sbatch", "squeue", "scontrol"):
        (bin_dir / name).write_text("#!/bin/sh\nexit 99\n")
        (bin_dir / name).chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}:{__import__('os').environ['PATH']}")

    def install(squeue: str, scontrol: str = "", jobcomp: str = "", **kwargs) -> FakeSlurm:
        path = tmp_path / "jobcomp.txt"
        path.write_text(jobcomp)
        fake = FakeSlurm(squeue, scontrol, path, **kwargs)
        monkeypatch.setattr(shell, "RUNNER", fake)
        return fake
    return install


def campaign_with_submissions(root: Path) -> CampaignLayout:
    root.mkdir()
    (root / "manifest.csv").write_text("run_id\nr0\nr1\nr2\nr3\n")
    layout = CampaignLayout(root)
    record_submission(layout, Submission("slurm", "20", 1, "jobs/submit-1.sh", "2026-12-14T01:00:00+00:00",
                                         {0: "r0", 1: "r1", 2: "r2", 3: "r3"}, {}))
    record_submission(layout, Submission("slurm", "30", 2, "jobs/submit-2.sh", "2026-12-14T01:10:00+00:00",
                                         {1: "r1"}, {}))
    return layout


def test_views_of_timeout_and_node_fail_tasks(tmp_path, fake_slurm):
    squeue = "20|0|TIMEOUT|TimeLimit\n20|1|FAILED|NonZeroExitCode\n20|2|NODE_FAIL|NodeDown\n30|1|PENDING|Priority\n"
    scontrol = ("JobId=21 ArrayJobId=20 ArrayTaskId=0 JobState=TIMEOUT Reason=TimeLimit ExitCode=0:15\n"
                "JobId=23 ArrayJobId=20 ArrayTaskId=2 JobState=NODE_FAIL Reason=NodeDown ExitCode=0:0\n")
    jobcomp = ("JobId=24 JobState=COMPLETED SubmitTime=2026-12-14T01:00:01 ArrayJobId=20 ArrayTaskId=3 "
               "ExitCode=0:0\n")
    fake = fake_slurm(squeue, scontrol, jobcomp)
    views = SlurmBackend(command=["c"]).views(campaign_with_submissions(tmp_path / "camp"))
    assert views["r0"] == SchedulerView("r0", "timeout", "20_0", "SLURM 20_0 TIMEOUT, reason TimeLimit, exit 0:15")
    assert views["r1"] == SchedulerView("r1", "queued", "30_1", "SLURM 30_1 PENDING, reason Priority")  # latest wins
    assert views["r2"].state == "failed" and "NODE_FAIL, reason NodeDown" in views["r2"].detail
    assert views["r3"] == SchedulerView("r3", "done", "20_3", "SLURM 20_3 COMPLETED")  # from jobcomp only
    assert ["squeue", "-t", "all", "-r", "-h", "-o", "%F|%K|%T|%r", "-j", "20,30"] in fake.calls


def test_views_when_the_controller_forgot_everything(tmp_path, fake_slurm):
    jobcomp = ("JobId=21 JobState=TIMEOUT SubmitTime=2026-12-14T01:00:01 ArrayJobId=20 ArrayTaskId=0 ExitCode=0:0\n"
               "JobId=31 JobState=CANCELLED SubmitTime=2026-12-14T01:10:01 ArrayJobId=30 ArrayTaskId=1 "
               "ExitCode=0:0\n")
    fake_slurm("", jobcomp=jobcomp, squeue_code=1,
               squeue_error="slurm_load_jobs error: Invalid job id specified\n")
    views = SlurmBackend(command=["c"]).views(campaign_with_submissions(tmp_path / "camp"))
    assert {r: v.state for r, v in views.items()} == {"r0": "timeout", "r1": "cancelled"}


def test_views_say_clearly_when_squeue_cannot_reach_the_controller(tmp_path, fake_slurm):
    fake_slurm("", squeue_code=1, squeue_error="squeue: error: Unable to contact slurm controller\n")
    with pytest.raises(RunError, match="Unable to contact slurm controller.*scontrol ping"):
        SlurmBackend(command=["c"]).views(campaign_with_submissions(tmp_path / "camp"))


def test_no_submission_means_no_scheduler_call(tmp_path, fake_slurm):
    fake = fake_slurm("")
    (tmp_path / "manifest.csv").write_text("run_id\nr0\n")
    assert SlurmBackend(command=["c"]).views(CampaignLayout(tmp_path)) == {}
    assert fake.calls == []


def test_check_refuses_an_array_above_max_array_size(tmp_path, fake_slurm):
    """Arrays split by the base class never pass MaxArraySize; a scheduler whose own ``arrays`` does is
    refused before anything is written or queued."""
    from campaign.scheduling.backends.base import JobArray
    from campaign.scheduling.profile import SubmitOptions

    class OneArray(SlurmBackend):
        def arrays(self, layout, tasks, options, limits):
            return [JobArray(tasks, options)]

    fake = fake_slurm("", max_array_size=3)
    layout = campaign_with_submissions(tmp_path / "camp")
    with pytest.raises(RunError, match=r"job array 1 has task index 3, above this cluster's MaxArraySize = 3 "
                                       r"\(indices 0-2\)"):
        OneArray(command=["c"]).submit(layout, ["r0", "r3"], SubmitOptions())
    assert not any(call[0] == "sbatch" for call in fake.calls) and not (layout.root / "jobs").exists()


def test_only_failed_settles_a_running_state_whose_task_timed_out(tmp_path, fake_slurm, monkeypatch):
    """A task killed at its time limit (or with its node) leaves ``running`` on node-3; the resubmitted
    task must not find it "running elsewhere", so submit records the end the runner could not."""
    from campaign.running.state import write_state
    from campaign.running.recovery import read_state
    from campaign.scheduling.submissions import read_submissions
    from campaign.scheduling.submit import submit_campaign
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    layout = campaign_with_submissions(tmp_path / "camp")
    write_state(layout.run("r0"), RunState(run_id="r0", state="running", attempt=1, host="node-3", runner_pid=5))
    for run_id in ("r2", "r3"):
        write_state(layout.run(run_id), RunState(run_id=run_id, state="done", attempt=1))
    fake = fake_slurm("20|0|TIMEOUT|TimeLimit\n30|1|PENDING|Priority\n")
    result = submit_campaign(layout.root, only_failed=True)
    assert result.job_id == "42" and result.run_ids == ["r0"]
    assert result.counts == {"timeout": 1, "queued": 1, "done": 2}
    state = read_state(layout.run("r0"))
    assert (state.state, state.cause, state.attempt) == ("failed", "interrupted", 1)
    assert "SLURM 20_0 TIMEOUT, reason TimeLimit" in state.reason and "recorded by campaign submit" in state.reason
    assert read_submissions(layout)[-1].tasks == {0: "r0"}
    assert any(call[0] == "sbatch" for call in fake.calls)
    assert "--array=0\n" in (layout.root / "jobs" / "submit-3.sh").read_text()


# --- merging with the runs' own states ------------------------------------------------------------------


@pytest.mark.parametrize("own, cause, view, shown", [
    ("planned", None, "queued", "queued"),
    ("planned", None, "cancelled", "cancelled"),   # cancelled while pending
    ("running", None, "timeout", "timeout"),       # killed before it could write its end
    ("running", None, "failed", "failed"),         # NODE_FAIL
    ("failed", "interrupted", "cancelled", "cancelled"),  # scancel: the runner wrote failed/interrupted
    ("failed", "interrupted", "timeout", "timeout"),
    ("failed", "exit_code", "cancelled", "cancelled"),  # SIGTERM reached LIGGGHTS first: it exited 1
    ("failed", "error", "failed", "failed"),
    ("failed", "error", "queued", "queued"),       # resubmitted with --only-failed, waiting
    ("done", None, "failed", "done"),              # the run's own done always wins
    ("done", None, "cancelled", "done"),
    ("running", None, "running", "running"),
])
def test_merge_views(own, cause, view, shown):
    from campaign.scheduling.status import merge_views
    state = RunState(run_id="r", state=own, cause=cause)
    merged = merge_views({"r": state}, {"r": SchedulerView("r", view, "9_0", f"SLURM 9_0 {view.upper()}")})
    assert merged["r"].state == shown


def test_views_of_an_array_with_an_offset_and_of_tasks_cancelled_while_pending(tmp_path, fake_slurm):
    """Task 40_1 of an array at offset 4 is manifest row 5. Tasks cancelled while pending leave no line SLURM
    keeps once it forgets them (jobcomp writes one for the array, without task ids): the record of
    ``campaign cancel`` says cancelled. (MinJobAge is 600 s on the test cluster, so this is faked.)"""
    root = tmp_path / "camp"
    root.mkdir()
    (root / "manifest.csv").write_text("run_id\n" + "".join(f"r{i}\n" for i in range(7)))
    layout = CampaignLayout(root)
    record_submission(layout, Submission("slurm", "39", 1, "jobs/submit-1.sh", "2026-12-14T01:00:00+00:00",
                                         {0: "r0", 1: "r1", 2: "r2", 3: "r3"}, {}, cancelled_at="2026-12-14T01:05:00+00:00"))
    record_submission(layout, Submission("slurm", "40", 2, "jobs/submit-2.sh", "2026-12-14T01:00:01+00:00",
                                         {4: "r4", 5: "r5", 6: "r6"}, {}, offset=4, after=["39"]))
    jobcomp = ("JobId=41 JobState=CANCELLED SubmitTime=2026-12-14T01:00:00 ArrayJobId=39 ArrayTaskId=0 ExitCode=0:0\n"
               "JobId=39 JobState=CANCELLED SubmitTime=2026-12-14T01:00:00 ExitCode=0:0\n")
    fake_slurm("40|0|RUNNING|None\n40|1|PENDING|JobArrayTaskLimit\n", jobcomp=jobcomp)
    views = SlurmBackend(command=["c"]).views(layout)
    assert views["r4"] == SchedulerView("r4", "running", "40_0", "SLURM 40_0 RUNNING")
    assert views["r5"] == SchedulerView("r5", "queued", "40_1", "SLURM 40_1 PENDING, reason JobArrayTaskLimit")
    assert "r6" not in views  # neither SLURM nor a cancel says anything of it
    assert views["r0"].state == "cancelled" and views["r0"].detail == "SLURM 39_0 CANCELLED"  # it ran: jobcomp
    assert views["r2"] == SchedulerView("r2", "cancelled", "39_2", "SLURM 39_2 cancelled by campaign cancel at "
                                                                   "2026-12-14T01:05:00+00:00")


def test_scheduler_json_of_schema_1_reads_with_offset_0(tmp_path):
    import json
    from campaign.scheduling.submissions import read_submissions
    (tmp_path / "manifest.csv").write_text("run_id\nr0\n")
    (tmp_path / "scheduler.json").write_text(json.dumps({"schema": 1, "submissions": [
        {"backend": "slurm", "job_id": "7", "number": 1, "script": "jobs/submit-1.sh", "submitted_at": "",
         "tasks": {"0": "r0"}, "options": {}}]}))
    (submission,) = read_submissions(CampaignLayout(tmp_path))
    assert (submission.offset, submission.after, submission.cancelled_at) == (0, [], "")
