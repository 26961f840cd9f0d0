"""Issue 23, items 5 and 6: a submit is never fooled by the clock, and a queued job is never lost from the record.

Probes, on the real one-node SLURM: `campaign cancel` then `campaign submit --only-failed` within the same second
queued only the first array (with arrays of 2, 2 of 5 runs), said "campaign cancel cancelled this campaign
meanwhile" and advised `campaign submit DIR`, which answered "nothing to submit" (timestamps kept to whole
seconds compared with >=); a site's sbatch wrapper printing a line before the job id queued a job that was not
recorded (the next submit queued it again, and cancel could not reach it).
"""
from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest

from campaign import shell
from campaign.errors import RunError
from campaign.layout import CampaignLayout
from campaign.scheduling.backends import base
from campaign.scheduling.backends.slurm import SlurmBackend, job_name, parse_sbatch_job_id
from campaign.scheduling.cancel import cancel_campaign
from campaign.scheduling.profile import SubmitOptions
from campaign.scheduling.submissions import read_submissions
from cli.campaign import main as campaign

RUNS = [f"r{i}" for i in range(5)]


def campaign_of_five(tmp_path: Path) -> CampaignLayout:
    """Five runs whose array tasks only sleep (a fake `campaign`): the scheduler's side alone is under test."""
    root = tmp_path / "camp"
    root.mkdir()
    (root / "manifest.csv").write_text("run_id\n" + "".join(f"{r}\n" for r in RUNS))
    return CampaignLayout(root)


def sleeper(tmp_path: Path) -> str:
    fake = tmp_path / "fake-campaign"
    fake.write_text("#!/bin/bash\nsleep 120\n")
    fake.chmod(0o755)
    return str(fake)


@pytest.mark.slurm
def test_a_submit_in_the_second_of_a_cancel_queues_every_array(slurm_cluster, tmp_path, capsys, monkeypatch):
    layout = campaign_of_five(tmp_path)
    monkeypatch.setattr(base, "campaign_command", lambda: [sleeper(tmp_path)])
    monkeypatch.setattr(base, "utc_now", lambda: "2026-12-19T12:00:00+00:00")  # every command within one second
    try:
        assert campaign(["submit", str(layout.root), "--chunk-size", "2"]) == 0
        assert len(read_submissions(layout)) == 3
        assert campaign(["cancel", str(layout.root), "--wait", "30"]) == 0
        capsys.readouterr()
        assert campaign(["submit", str(layout.root), "--only-failed", "--chunk-size", "2"]) == 0
        captured = capsys.readouterr()
        assert "meanwhile" not in captured.out + captured.err
        assert re.search(r"submitted 5 run\(s\) as 3 slurm array jobs", captured.out + captured.err), captured
        again = read_submissions(layout)[3:]
        assert sorted(r for s in again for r in s.tasks.values()) == RUNS
        assert not any(s.cancelled_at for s in again)
    finally:
        cancel_campaign(layout.root, wait_s=30)


@pytest.mark.slurm
def test_a_cancel_while_a_submit_queues_still_stops_it(slurm_cluster, tmp_path):
    """The sequence tells a cancel made meanwhile from one made before, whatever the clock says."""
    layout = campaign_of_five(tmp_path)
    lines: list[str] = []

    def report(line: str) -> None:
        lines.append(line)
        if len(lines) == 1:  # the first array is queued: a cancel comes in before the second
            cancel_campaign(layout.root, wait_s=30)

    backend = SlurmBackend(command=[sleeper(tmp_path)])
    try:
        queued = backend.submit(layout, RUNS, SubmitOptions(chunk_size=2), report=report)
    finally:
        cancel_campaign(layout.root, wait_s=30)
    assert len(queued) == 1
    assert lines[-1] == "job array 2 of 3 and after are not queued: campaign cancel cancelled this campaign meanwhile"


def wrapper(tmp_path: Path, body: str) -> str:
    """A PATH whose `sbatch` is a site's wrapper around the real one (``$SBATCH`` in ``body``)."""
    folder = tmp_path / "site-bin"
    folder.mkdir(exist_ok=True)
    script = folder / "sbatch"
    script.write_text(f"#!/bin/bash\nSBATCH={shutil.which('sbatch')}\n{body}\n")
    script.chmod(0o755)
    return f"{folder}:{shell_path()}"


def shell_path() -> str:
    return os.environ["PATH"]


@pytest.mark.slurm
@pytest.mark.parametrize("body", [
    'echo "Welcome to the cluster. Jobs over 24 h need a reservation."\nexec "$SBATCH" "$@"',
    # a wrapper that drops --parsable: sbatch then says "Submitted batch job N"
    'args=(); for a in "$@"; do [ "$a" = --parsable ] || args+=("$a"); done\necho "note: quota 80% used" >&1\n'
    'exec "$SBATCH" "${args[@]}"',
])
def test_a_job_id_among_a_wrappers_lines_is_recorded_and_cancel_reaches_it(slurm_cluster, tmp_path, monkeypatch,
                                                                           body):
    layout = campaign_of_five(tmp_path)
    monkeypatch.setenv("PATH", wrapper(tmp_path, body))
    backend = SlurmBackend(command=[sleeper(tmp_path)])
    try:
        (queued,) = backend.submit(layout, RUNS[:3], SubmitOptions())  # one array (the cluster's MaxArraySize is 4)
        assert queued.job_id.isdigit()
        assert [s.job_id for s in read_submissions(layout)] == [queued.job_id]
        shown = shell.run(["scontrol", "-o", "show", "job", queued.job_id], check=True).stdout
        assert f"JobName={job_name(layout)}" in shown
    finally:
        result = cancel_campaign(layout.root, wait_s=30)
    assert [s.job_id for s in result.cancelled] == [queued.job_id], "campaign cancel reaches the job"


@pytest.mark.slurm
def test_a_wrapper_that_hides_the_id_says_a_job_may_be_queued_and_how_to_find_it(slurm_cluster, tmp_path,
                                                                                 monkeypatch):
    layout = campaign_of_five(tmp_path)
    monkeypatch.setenv("PATH", wrapper(tmp_path, '"$SBATCH" "$@" > /dev/null && echo "your job is in"'))
    backend = SlurmBackend(command=[sleeper(tmp_path)])
    name = job_name(layout)
    try:
        with pytest.raises(RunError) as caught:
            backend.submit(layout, RUNS[:3], SubmitOptions())
    finally:
        shell.run(["scancel", f"--name={name}"], check=False)
    assert re.fullmatch(rf"sbatch exited with 0 but printed 'your job is in', which holds no job id \(neither a line "
                        rf"of digits, as sbatch --parsable prints, nor 'Submitted batch job N'\); a job may be queued "
                        rf"all the same for jobs/submit-1\.sh, and it is not recorded in \S+scheduler\.json \(so "
                        rf"campaign cancel cannot reach it, and its runs stay planned\): find it with `squeue "
                        rf"--user=\$USER --name={name}` and cancel it with `scancel --user=\$USER --name={name}` "
                        rf"before you submit again", str(caught.value)), str(caught.value)
    assert read_submissions(layout) == []


@pytest.mark.parametrize("answer, job_id", [
    ("12\n", "12"), ("12;cluster\n", "12"), ("Submitted batch job 12\n", "12"),
    ("Welcome to the cluster!\nToday: maintenance at 18:00\n12\n", "12"),
    ("sbatch: warning: memory not set, using 2G\nSubmitted batch job 4711 on cluster main\n", "4711"),
    ("2024 allocation: 80% used\n12;cluster\n", "12"),
])
def test_the_job_id_is_found_wherever_sbatch_prints_it(answer, job_id):
    assert parse_sbatch_job_id(answer) == job_id


def test_no_job_id_is_a_clear_error():
    with pytest.raises(RunError, match=r"^sbatch exited with 0 but printed 'queued!', which holds no job id"):
        parse_sbatch_job_id("queued!\n")
