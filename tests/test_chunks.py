"""Campaigns larger than one job array, without a scheduler: the arithmetic of campaign.scheduling.chunks, the scripts and
boundaries a dry run shows, a chunk's script run by hand, and the limits SLURM shows only with accounting.

The real one-node SLURM (MaxArraySize = 4) runs such campaigns in tests/test_slurm_chunks.py. What it cannot
show is an association's MaxSubmitJobs (it keeps no accounting): that text is faked here, in the format of
Slurm's ``scontrol -o show assoc_mgr`` (src/scontrol/info_assoc_mgr.c: ``MaxSubmitJobs=<limit>(<used>)``,
``MaxSubmitJobs=`` for none).
"""
from __future__ import annotations

import subprocess

import pytest

from campaign import shell
from campaign.scheduling.backends.base import JobArray
from campaign.scheduling.backends.slurm import (SlurmBackend, array_spec, config_number, max_array_tasks, parse_assoc_limits,
                                     parse_config)
from campaign.scheduling.chunks import ArrayLimits, Chunk, ThrottlePlan, index_ranges, split_into_chunks, split_throttle
from campaign.scheduling.profile import SubmitOptions
from campaign.errors import SpecError
from campaign.scheduling.jobscript import task_command
from campaign.layout import CampaignLayout

RUNS = {row: f"r{row}" for row in range(7)}


def chunks_of(tasks: dict[int, str], **limits: int) -> list[tuple[list[int], int]]:
    """(rows, offset) of each chunk."""
    return [(c.rows, c.offset) for c in split_into_chunks(tasks, ArrayLimits(**limits))]


# --- chunks and offsets -------------------------------------------------------------------------------

def test_seven_runs_under_max_array_size_4_are_rows_0_3_then_4_6_at_offset_4():
    chunks = split_into_chunks(RUNS, ArrayLimits(max_array_size=4))
    assert [(c.rows, c.offset, c.indices) for c in chunks] == [([0, 1, 2, 3], 0, [0, 1, 2, 3]),
                                                               ([4, 5, 6], 4, [0, 1, 2])]
    assert chunks[1].tasks == {4: "r4", 5: "r5", 6: "r6"}
    assert [array_spec(c.indices, 1) for c in chunks] == ["0-3%1", "0-2%1"]


def test_rows_below_the_limit_keep_their_row_as_index():
    assert chunks_of(RUNS) == [(list(range(7)), 0)]  # no limit: one array, as before
    assert chunks_of(RUNS, max_array_size=1001) == [(list(range(7)), 0)]
    assert chunks_of(RUNS, chunk_size=3, max_array_size=1001) == [([0, 1, 2], 0), ([3, 4, 5], 0), ([6], 0)]


def test_the_default_max_array_size_and_2500_runs():
    tasks = {row: f"r{row}" for row in range(2500)}
    chunks = split_into_chunks(tasks, ArrayLimits(max_array_size=1001))
    assert [(c.rows[0], c.rows[-1], c.offset, c.indices[-1]) for c in chunks] == \
        [(0, 1000, 0, 1000), (1001, 2001, 1001, 1000), (2002, 2499, 2002, 497)]


def test_an_offset_is_taken_only_when_the_rows_pass_the_limit():
    # rows 3-5 do not fit below 4: offset 3; rows 0-2 do
    assert chunks_of({r: f"r{r}" for r in range(9)}, max_array_size=4, chunk_size=3) == \
        [([0, 1, 2], 0), ([3, 4, 5], 3), ([6, 7, 8], 6)]


def test_sparse_rows_resubmitted_span_less_than_the_limit_per_array():
    failed = {1: "r1", 5: "r5", 6: "r6", 13: "r13"}
    assert chunks_of(failed, max_array_size=4) == [([1], 0), ([5, 6], 5), ([13], 13)]
    assert [index_ranges(c.indices) for c in split_into_chunks(failed, ArrayLimits(max_array_size=10))] == \
        ["1,5-6", "0"]  # rows 1-6 fit below 10; row 13 is index 0 at offset 13
    assert chunks_of({5: "r5"}, max_array_size=4) == [([5], 5)]  # one failed run of the second chunk


@pytest.mark.parametrize("limits, sizes", [
    ({"max_array_size": 1001, "max_array_tasks": 3}, [3, 3, 1]),
    ({"max_array_size": 1001, "max_submit_jobs": 2}, [2, 2, 2, 1]),
    ({"max_array_size": 4, "chunk_size": 10}, [4, 3]),     # a chunk size by hand cannot pass the site's limits
    ({"max_array_size": 6, "chunk_size": 2, "max_array_tasks": 5}, [2, 2, 2, 1]),
])
def test_the_lowest_limit_sets_the_tasks_per_array(limits, sizes):
    assert [len(c.tasks) for c in split_into_chunks(RUNS, ArrayLimits(**limits))] == sizes
    assert ArrayLimits(**limits).tasks_per_array() == min(limits.values())


def test_every_row_is_in_exactly_one_chunk_with_a_valid_index():
    tasks = {row: f"r{row}" for row in range(0, 300, 7)}
    for size in (1, 2, 5, 13, 64):
        for per_array in (None, 1, 3, 10):
            chunks = split_into_chunks(tasks, ArrayLimits(max_array_size=size, chunk_size=per_array))
            assert sorted(row for c in chunks for row in c.rows) == sorted(tasks)
            assert all(0 <= i < size for c in chunks for i in c.indices)
            assert all(per_array is None or len(c.tasks) <= per_array for c in chunks)


def test_impossible_limits_are_refused():
    with pytest.raises(SpecError, match=r"this cluster disables job arrays \(MaxArraySize = 0\)"):
        split_into_chunks(RUNS, ArrayLimits(max_array_size=0))
    with pytest.raises(SpecError, match="chunk_size = 0 must be a whole number >= 1"):
        split_into_chunks(RUNS, ArrayLimits(chunk_size=0))
    with pytest.raises(SpecError, match="negative"):
        split_into_chunks({-1: "r"}, ArrayLimits())
    with pytest.raises(SpecError, match="at least one task index"):
        index_ranges([])


# --- the throttle across the campaign ----------------------------------------------------------------

@pytest.mark.parametrize("throttle, sizes, plan", [
    (None, [4, 3], ThrottlePlan(None, 2)),   # no throttle: every array at once
    (1, [4, 3], ThrottlePlan(1, 1)),         # one after the other, one at a time
    (2, [4], ThrottlePlan(2, 1)),
    (50, [1001, 1001, 498], ThrottlePlan(50, 1)),
    (5, [2, 2, 2, 1], ThrottlePlan(2, 2)),   # small arrays: two side by side, 2 + 2 <= 5
    (6, [2, 2, 2, 1], ThrottlePlan(2, 3)),
    (3, [3, 3], ThrottlePlan(3, 1)),
])
def test_split_throttle(throttle, sizes, plan):
    assert split_throttle(throttle, sizes) == plan


def test_the_throttle_holds_at_every_moment():
    """Array j starts only after array j - lanes has ended, so at most ``lanes`` arrays run at once, each at
    most ``per_array`` (and its size) tasks: the sum is never above the throttle."""
    for throttle in range(1, 12):
        for size in range(1, 12):
            sizes = [size] * 5
            plan = split_throttle(throttle, sizes)
            assert plan.lanes * min(plan.per_array, size) <= throttle
            assert [plan.waits_for(k) for k in range(5)] == [k - plan.lanes if k >= plan.lanes else None
                                                             for k in range(5)]
    assert split_throttle(4, [4, 4]).waits_for(1) == 0 and split_throttle(None, [4, 4]).waits_for(1) is None
    with pytest.raises(SpecError, match="--throttle = 0 must be a whole number >= 1"):
        split_throttle(0, [1])


# --- scripts and the dry run's boundaries ---------------------------------------------------------------

def seven_run_campaign(root) -> CampaignLayout:
    root.mkdir()
    (root / "manifest.csv").write_text("run_id\n" + "".join(f"r{i}\n" for i in range(7)))
    return CampaignLayout(root)


def test_a_dry_run_prints_every_script_with_its_boundaries(tmp_path):
    layout = seven_run_campaign(tmp_path / "camp")
    backend = SlurmBackend(command=["/opt/venv/bin/campaign"])
    limits = ArrayLimits(max_array_size=4, notes=("MaxArraySize = 4: task indices 0-3",))
    text = backend.render(layout, [f"r{i}" for i in range(7)], SubmitOptions(throttle=1), limits=limits)
    assert text.count("#!/bin/bash\n") == 2
    assert "# campaign submit: 7 run(s) in 2 job arrays (MaxArraySize = 4: task indices 0-3)\n" in text
    assert "# job array 1 of 2 (jobs/submit-1.sh): manifest rows 0-3, 4 run(s), --array=0-3%1\n" in text
    assert ("# job array 2 of 2 (jobs/submit-2.sh): manifest rows 4-6, 3 run(s), --array=0-2%1; task index + 4 = "
            "manifest row; starts after job array 1 has ended (--throttle 1 holds across the campaign)\n") in text
    first, second = text.split("#!/bin/bash\n")[1:]
    assert "#SBATCH --array=0-3%1\n" in first and 'TASK_INDEX="${SLURM_ARRAY_TASK_ID:?' in first
    assert "#SBATCH --array=0-2%1\n" in second and "TASK_INDEX=$(( ${SLURM_ARRAY_TASK_ID:?" in second
    assert "+ 4 ))" in second and "  4) RUN_ID=r4 ;;" in second and "r3" not in second.split("case")[1]
    for script in (first, second):
        assert shell.run(["bash", "-n"], input_text="#!/bin/bash\n" + script).returncode == 0
    one = backend.render(layout, ["r0", "r1"], SubmitOptions(), limits=limits)
    assert one.startswith("#!/bin/bash\n") and "job array" not in one  # one array: the script alone, for sbatch


def test_an_offset_chunk_runs_its_own_rows(tmp_path):
    """The script of rows 4-6 (offset 4) run by hand as SLURM would, with SLURM_ARRAY_TASK_ID = 1: row 5, run r5."""
    layout = seven_run_campaign(tmp_path / "camp")
    recorder = tmp_path / "fake-campaign"
    recorder.write_text(f"#!/bin/bash\nprintf '%s\\n' \"$@\" > {tmp_path}/argv\n")
    recorder.chmod(0o755)
    backend = SlurmBackend(command=[str(recorder)])
    plan = backend.prepare(layout, [f"r{i}" for i in range(7)], SubmitOptions(), limits=ArrayLimits(max_array_size=4))
    script = tmp_path / "chunk2.sh"
    script.write_text(plan.arrays[1].script)
    done = subprocess.run(["bash", str(script)], env={"SLURM_ARRAY_TASK_ID": "1", "PATH": "/usr/bin:/bin"},
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "argv").read_text().splitlines() == [
        *task_command([str(recorder)], layout.root.absolute(), 1)[1:], "--task-index", "5", "--expect-run-id", "r5"]
    late = subprocess.run(["bash", str(script)], env={"SLURM_ARRAY_TASK_ID": "3", "PATH": "/usr/bin:/bin"},
                          capture_output=True, text=True)
    assert late.returncode == 2 and "task 7 is not part of this submission" in late.stderr


def test_submit_options_chunk_size_and_max_submit_jobs_from_profile_and_command_line():
    from campaign.scheduling.profile import parse_profile, resolve_options
    profile = parse_profile({"chunk_size": 500, "max_submit_jobs": 1000}, source="site.toml")
    assert (profile.chunk_size, profile.max_submit_jobs) == (500, 1000)
    options = resolve_options(profile, chunk_size=100)
    assert (options.chunk_size, options.max_submit_jobs) == (100, 1000)
    with pytest.raises(SpecError, match="--chunk-size = 0 is below 1"):
        resolve_options(profile, chunk_size=0)
    with pytest.raises(SpecError, match="max_submit_jobs = '9' must be a whole number"):
        parse_profile({"max_submit_jobs": "9"})


# --- the site's limits as SLURM prints them ---------------------------------------------------------

ASSOC_MGR = """\
Current Association Manager state

Association Records

ClusterName=hpc Account=proj-granular UserName= Partition= ID=3 SharesRaw/Norm/Level/Factor=1/0.50/2/0.00 UsageRaw/Norm/Efctv=0.00/0.00/0.00 ParentAccount=root(1) Lft=2 DefAssoc=No GrpJobs=N(0) GrpSubmitJobs=N(12) GrpWall=N(0.00) GrpTRES= MaxJobs= MaxSubmitJobs= MaxWallPJ= MaxTRESPJ= MaxTRESPN= MaxTRESMinsPJ=
ClusterName=hpc Account=proj-granular UserName=sand(1000) Partition= ID=5 SharesRaw/Norm/Level/Factor=1/0.50/2/0.00 UsageRaw/Norm/Efctv=0.00/0.00/0.00 ParentAccount= Lft=3 DefAssoc=Yes GrpJobs=N(2) GrpSubmitJobs=N(12) GrpWall=N(0.00) GrpTRES= MaxJobs=10(2) MaxSubmitJobs=100(12) MaxWallPJ= MaxTRESPJ= MaxTRESPN= MaxTRESMinsPJ=
ClusterName=hpc Account=other UserName=sand(1000) Partition= ID=9 SharesRaw/Norm/Level/Factor=1/0.50/2/0.00 UsageRaw/Norm/Efctv=0.00/0.00/0.00 ParentAccount= Lft=5 DefAssoc=No GrpJobs=N(0) GrpSubmitJobs=N(0) GrpWall=N(0.00) GrpTRES= MaxJobs= MaxSubmitJobs=40(0) MaxWallPJ= MaxTRESPJ= MaxTRESPN= MaxTRESMinsPJ=
ClusterName=hpc Account=free UserName=sand(1000) Partition= ID=11 SharesRaw/Norm/Level/Factor=1/0.50/2/0.00 UsageRaw/Norm/Efctv=0.00/0.00/0.00 ParentAccount= Lft=7 DefAssoc=No GrpJobs=N(0) GrpSubmitJobs=N(0) GrpWall=N(0.00) GrpTRES= MaxJobs= MaxSubmitJobs= MaxWallPJ= MaxTRESPJ= MaxTRESPN= MaxTRESMinsPJ=
"""


def test_parse_assoc_limits():
    assert parse_assoc_limits(ASSOC_MGR, "sand") == 100            # the default association
    assert parse_assoc_limits(ASSOC_MGR, "sand", "other") == 40
    assert parse_assoc_limits(ASSOC_MGR, "sand", "free") is None    # MaxSubmitJobs= : no limit
    assert parse_assoc_limits(ASSOC_MGR, "nobody") is None
    assert parse_assoc_limits("Current Association Manager state\n\nNo associations currently cached in Slurm.\n",
                              "sand") is None                       # what the test cluster prints


def test_config_limits():
    config = parse_config("MaxArraySize            = 4\nSchedulerParameters     = bf_continue,max_array_tasks=1000\n"
                          "MinJobAge               = 600 sec\n")
    assert config_number(config, "MaxArraySize") == 4 and config_number(config, "MinJobAge") == 600
    assert max_array_tasks(config) == 1000 and config_number(config, "Absent") is None
    assert max_array_tasks(parse_config("SchedulerParameters     = (null)\n")) is None


ACCOUNTING_CONFIG = """\
AccountingStorageEnforce = associations,limits,qos
AccountingStorageType   = accounting_storage/slurmdbd
MaxArraySize            = 1001
SchedulerParameters     = max_array_tasks=50
"""


@pytest.fixture
def site_with_accounting(tmp_path, monkeypatch):
    """A SLURM that shows its association limits: the test cluster keeps no accounting, so a fake answers."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for name in ("sbatch", "squeue", "scontrol", "scancel"):
        (bin_dir / name).write_text("#!/bin/sh\nexit 99\n")
        (bin_dir / name).chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}:{__import__('os').environ['PATH']}")
    monkeypatch.setattr("campaign.scheduling.backends.slurm.user_name", lambda: "sand")
    calls: list[list[str]] = []

    def answer(argv, **_kwargs):
        calls.append(list(argv))
        if argv[:3] == ["scontrol", "show", "config"]:
            return subprocess.CompletedProcess(argv, 0, ACCOUNTING_CONFIG, "")
        if argv[:4] == ["scontrol", "-o", "show", "assoc_mgr"]:
            return subprocess.CompletedProcess(argv, 0, ASSOC_MGR, "")
        raise AssertionError(f"unexpected command {argv}")
    monkeypatch.setattr(shell, "RUNNER", answer)
    return calls


def test_limits_of_a_site_with_accounting(site_with_accounting):
    limits = SlurmBackend(command=["c"]).limits(SubmitOptions())
    assert (limits.max_array_size, limits.max_array_tasks, limits.max_submit_jobs) == (1001, 50, 100)
    assert "MaxSubmitJobs = 100 (scontrol show assoc_mgr)" in limits.notes
    assert ["scontrol", "-o", "show", "assoc_mgr", "users=sand", "flags=assoc"] in site_with_accounting
    assert SlurmBackend(command=["c"]).limits(SubmitOptions(account="other")).max_submit_jobs == 40
    lower = SlurmBackend(command=["c"]).limits(SubmitOptions(max_submit_jobs=30, chunk_size=20))
    assert (lower.max_submit_jobs, lower.tasks_per_array()) == (30, 20)  # the lower of the site's and the options'


def test_limits_of_the_test_cluster_say_what_is_not_visible(tmp_path, monkeypatch):
    """Without accounting there is no MaxSubmitJobs to read: the notes say so and name the option."""
    config = "AccountingStorageType   = accounting_storage/none\nMaxArraySize            = 4\n"
    monkeypatch.setattr(SlurmBackend, "config", lambda self: parse_config(config))
    limits = SlurmBackend(command=["c"]).limits(SubmitOptions())
    assert limits == ArrayLimits(max_array_size=4, notes=(
        "MaxArraySize = 4: task indices 0-3",
        "MaxSubmitJobs not visible: this cluster keeps no accounting (AccountingStorageType = "
        "accounting_storage/none); set --max-submit-jobs N if the site caps your queued jobs"))
    assert SlurmBackend(command=["c"]).limits(SubmitOptions(max_submit_jobs=3)).max_submit_jobs == 3


def test_a_dry_run_without_a_controller_splits_by_the_options(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))  # no scontrol at all
    limits = SlurmBackend(command=["c"]).limits(SubmitOptions(dry_run=True, chunk_size=3))
    assert limits.chunk_size == 3 and "the cluster's limits were not read" in limits.notes[0]


def test_job_array_indices_with_an_offset():
    array = JobArray({5: "r5", 4: "r4", 7: "r7"}, SubmitOptions(throttle=2), offset=4)
    assert array.indices == [0, 1, 3]
    assert SlurmBackend(command=["c"]).array_words(array) == "--array=0-1,3%2"
    assert Chunk({4: "r4"}, 4).indices == [0]


def test_association_limits_are_not_read_where_they_are_not_enforced(monkeypatch):
    config = ("AccountingStorageEnforce = none\nAccountingStorageType   = accounting_storage/slurmdbd\n"
              "MaxArraySize            = 1001\n")
    monkeypatch.setattr(SlurmBackend, "config", lambda self: parse_config(config))
    limits = SlurmBackend(command=["c"]).limits(SubmitOptions())
    assert limits.max_submit_jobs is None
    assert "association limits are not enforced here (AccountingStorageEnforce = none)" in limits.notes[1]


def test_an_array_waiting_for_room_looks_again_every_30_s():
    """docs/cluster.md says so."""
    from campaign.scheduling.backends.base import ROOM_POLL_S
    assert ROOM_POLL_S == 30.0
