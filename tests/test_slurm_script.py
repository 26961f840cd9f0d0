"""Job scripts: the pure functions behind them, golden copies, and what a task runs (no scheduler needed).

Regenerate the golden scripts in tests/golden/jobs/ after an intended template change with:
    CAMPAIGN_REGEN_GOLDEN=1 .venv/bin/python -m pytest tests/test_slurm_script.py
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

from campaign import __version__, shell
from campaign.scheduling.backends.slurm import SlurmBackend, array_spec, expand_array_indices, job_name, sbatch_directives
from campaign.scheduling.chunks import ArrayLimits
from cli.campaign import main
from campaign.scheduling.profile import SubmitOptions, parse_profile, resolve_options
from campaign.errors import LayoutError, SpecError
from campaign.scheduling.jobscript import JobScript, campaign_command, render_job_script, task_command
from campaign.layout import CampaignLayout
from campaign.planning.render import shell_join, shell_quote
from campaign.scheduling.submit import select_runs

GOLDEN = Path(__file__).parent / "golden" / "jobs"
SCRATCH = "/scratch/sand/camp"
RUN_IDS = ["a0.30mm_r0", "a0.39mm_r0", "a0.50mm_r0", "a0.60mm_r0"]


def fake_campaign(root: Path, run_ids: list[str] = RUN_IDS) -> CampaignLayout:
    """A campaign folder with just a manifest: enough for job scripts."""
    root.mkdir(parents=True, exist_ok=True)
    (root / "manifest.csv").write_text("run_id,amplitude_m\n" + "".join(f"{r},0.0003\n" for r in run_ids))
    return CampaignLayout(root)


def check_golden(name: str, text: str) -> None:
    path = GOLDEN / name
    if os.environ.get("CAMPAIGN_REGEN_GOLDEN"):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    assert path.read_text() == text, f"{name} differs from its golden copy (see this module's docstring)"


def one_script(backend: SlurmBackend, layout: CampaignLayout, run_ids: list[str], options: SubmitOptions,
               number: int | None = None) -> str:
    """The one job script a submission of ``run_ids`` writes, with no site limit (no SLURM needed)."""
    (prepared,) = backend.prepare(layout, run_ids, options, number, limits=ArrayLimits()).arrays
    return prepared.script


def portable(text: str, root: Path) -> str:
    """A rendered script with this test's folder and the package version made machine-independent."""
    return text.replace(str(root), SCRATCH).replace(f"campaign {__version__}:", "campaign VERSION:")


@pytest.mark.parametrize("indices, throttle, spec", [
    ([3], None, "3"), ([0, 1, 2, 3], None, "0-3"), ([0, 1, 2, 5, 7, 8], 2, "0-2,5,7-8%2"),
    ([9, 4, 5, 4], 1, "4-5,9%1"), ([0, 2, 4], None, "0,2,4"),
])
def test_array_spec(indices, throttle, spec):
    assert array_spec(indices, throttle) == spec
    assert expand_array_indices(spec) == sorted(set(indices))


def test_array_spec_refuses_empty_and_negative():
    with pytest.raises(SpecError, match="at least one task index"):
        array_spec([])
    with pytest.raises(SpecError, match="negative"):
        array_spec([-1, 0])


def test_expand_array_indices_reads_scontrol_ranges():
    assert expand_array_indices("1-5%1") == [1, 2, 3, 4, 5]
    assert expand_array_indices("0,3,7-11:2") == [0, 3, 7, 9, 11]


def test_shell_words_are_quoted_and_line_breaks_refused():
    assert shell_quote("/tmp/a b/camp") == "'/tmp/a b/camp'"
    assert shell_quote("plain/path") == "plain/path"
    assert shell_join(["echo", "$(rm -rf /)", 3]) == "echo '$(rm -rf /)' 3"
    for bad in ["a\nb", None, 2.5, True]:
        with pytest.raises(SpecError, match="job script word"):
            shell_quote(bad)


def test_directives_are_one_word_each_and_quoted():
    words = sbatch_directives(name="campaign-x", array="0-3%2", ranks=4, workdir=Path("/tmp/a b"),
                              logs=Path("/tmp/a b/jobs/logs"), time_limit="01:00:00", partition="short",
                              account="p1", extra_args=["--qos=high"])
    assert words == ["--job-name=campaign-x", "--array=0-3%2", "--nodes=1", "--ntasks=4", "--cpus-per-task=1",
                     "--time=01:00:00", "--partition=short", "--account=p1", "'--chdir=/tmp/a b'",
                     "'--output=/tmp/a b/jobs/logs/%A_%a.out'", "'--error=/tmp/a b/jobs/logs/%A_%a.err'",
                     "--qos=high"]


def test_job_name_keeps_only_safe_characters(tmp_path):
    assert job_name(CampaignLayout(tmp_path / "my camp;1")) == "campaign-my_camp_1"


def test_campaign_command_is_this_environment(monkeypatch, tmp_path):
    command = campaign_command()
    assert Path(command[0]).is_absolute()
    assert command == [str(Path(sys.executable).parent / "campaign")] or command[1:] == ["-m", "cli.campaign"]
    monkeypatch.setattr(sys, "executable", str(tmp_path / "bin" / "python"))
    assert campaign_command() == [str(tmp_path / "bin" / "python"), "-m", "cli.campaign"]


def test_golden_slurm_script_plain(tmp_path):
    layout = fake_campaign(tmp_path / "camp")
    backend = SlurmBackend(command=["/opt/venv/bin/campaign"])
    text = one_script(backend, layout, [RUN_IDS[0], RUN_IDS[1], RUN_IDS[3]], SubmitOptions())
    check_golden("slurm-plain.sh", portable(text, layout.root))


def test_golden_slurm_script_with_profile_and_overrides(tmp_path):
    layout = fake_campaign(tmp_path / "camp")
    profile = parse_profile({"partition": "compute", "account": "proj-granular", "time": "04:00:00",
                             "ranks": 4, "cpus_per_node": 48, "throttle": 10,
                             "modules": ["openmpi/4.1", "liggghts/3.8"], "sbatch_args": ["--qos=normal"]})
    options = resolve_options(profile, time_limit="1-00:00:00", throttle=2, extra_args=["--mem-per-cpu=2G"])
    backend = SlurmBackend(profile=profile, command=["/opt/venv/bin/python", "-m", "cli.campaign"])
    text = one_script(backend, layout, RUN_IDS[1:], options, number=3)
    check_golden("slurm-profile.sh", portable(text, layout.root))
    assert "#SBATCH --ntasks=4" in text and "--ranks 4" in text and "#SBATCH --array=1-3%2" in text


def test_golden_base_script():
    script = JobScript(campaign_dir=SCRATCH, number=1, tasks={0: RUN_IDS[0], 2: RUN_IDS[2]},
                       run_command=task_command(["/opt/venv/bin/campaign"], Path(SCRATCH), 1), version="VERSION")
    check_golden("base.sh", render_job_script("base.sh.j2", script))


def test_rendered_scripts_are_valid_bash():
    for name in ("slurm-plain.sh", "slurm-profile.sh", "base.sh"):
        done = shell.run(["bash", "-n", str(GOLDEN / name)])
        assert done.returncode == 0, done.stderr


def test_missing_template_variable_is_an_error():
    import jinja2

    from campaign.planning.render import environment
    template = environment().get_template("slurm.sh.j2")
    with pytest.raises(jinja2.UndefinedError, match="directives"):
        template.render(campaign_dir="/x", number=1, tasks={0: "r"}, run_command=["c"], modules=[], version="v")
    with pytest.raises(SpecError, match="template 'pbs.sh.j2' is not in"):
        render_job_script("pbs.sh.j2", JobScript(campaign_dir="/x", number=1, tasks={0: "r"}, run_command=["c"]))


def test_base_script_runs_the_task_command_with_the_index(tmp_path):
    """The base script is runnable by hand (``bash submit.sh 2``): its task runs the given command."""
    recorder = tmp_path / "fake-campaign"
    recorder.write_text(f"#!/bin/bash\nprintf '%s\\n' \"$@\" > {tmp_path}/argv\n")
    recorder.chmod(0o755)
    folder = tmp_path / "a b"
    script = tmp_path / "job.sh"
    script.write_text(render_job_script("base.sh.j2", JobScript(
        campaign_dir=str(folder), number=1, tasks={2: "r2"}, run_command=task_command([str(recorder)], folder, 3))))
    done = shell.run(["bash", str(script), "2"])
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "argv").read_text().splitlines() == ["run", str(folder), "--ranks", "3", "--retry-failed",
                                                            "--task-index", "2", "--expect-run-id", "r2"]
    assert shell.run(["bash", str(script)]).returncode != 0  # no index: refused
    assert shell.run(["bash", str(script), "5"]).returncode == 2  # an index this submission does not hold


def test_task_indices_refuse_runs_outside_the_manifest(tmp_path):
    layout = fake_campaign(tmp_path / "camp")
    with pytest.raises(LayoutError, match="not in .*manifest.csv; plan the campaign again"):
        SlurmBackend(command=["c"]).render(layout, ["not-a-run"], SubmitOptions(), limits=ArrayLimits())


@pytest.mark.parametrize("only_failed, picked", [(False, ["p1", "fi", "fm", "p2"]),
                                                 (True, ["f", "fi", "fm", "c", "t", "ci"])])
def test_select_runs(only_failed, picked):
    """A plain submit takes the planned runs and, as a local `campaign run` does, the failed runs that were
    interrupted or lacked their deck (not at fault); never one the scheduler shows cancelled or timed out."""
    states = {"d": "done", "p1": "planned", "r": "running", "q": "queued", "f": "failed", "fi": "failed",
              "fm": "failed", "c": "cancelled", "t": "timeout", "ci": "cancelled", "qi": "queued", "p2": "planned"}
    causes = {"f": "error", "fi": "interrupted", "fm": "missing_deck", "ci": "interrupted", "qi": "interrupted"}
    assert select_runs(list(states), states, only_failed, causes) == picked
    assert select_runs(list(states), states, only_failed) == [r for r in picked if only_failed or r[0] == "p"]


def test_select_runs_a_plain_submit_takes_interrupted_runs_again(tmp_path, capsys, monkeypatch):
    from campaign.running.state import RunState, write_state
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    layout = fake_campaign(tmp_path / "camp")
    for run_id, state in zip(RUN_IDS[:3], [RunState(RUN_IDS[0], "done"),
                                           RunState(RUN_IDS[1], "failed", cause="interrupted", reason="SIGTERM"),
                                           RunState(RUN_IDS[2], "failed", cause="error", reason="bad deck")]):
        layout.run(run_id).root.mkdir(parents=True)
        write_state(layout.run(run_id), state)
    assert main(["submit", str(layout.root), "--dry-run"]) == 0
    out, err = capsys.readouterr()
    assert "#SBATCH --array=1,3\n" in out and "dry run: 2 run(s) would be submitted" in err


def test_dry_run_prints_the_script_and_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    layout = fake_campaign(tmp_path / "camp")
    (layout.root / "cluster.toml").write_text('partition = "short"\nmodules = ["liggghts/3.8"]\n')
    before = sorted(p.name for p in layout.root.rglob("*"))
    assert main(["submit", str(layout.root), "--dry-run", "--throttle", "2", "--sbatch-arg=--qos=high"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("#!/bin/bash\n#SBATCH --job-name=campaign-camp\n#SBATCH --array=0-3%2\n")
    assert "#SBATCH --partition=short" in out and "#SBATCH --qos=high" in out and "module load liggghts/3.8" in out
    assert "dry run: 4 run(s) would be submitted" in err
    assert sorted(p.name for p in layout.root.rglob("*")) == before


def test_submit_refuses_bad_options_with_exit_2(tmp_path, capsys):
    layout = fake_campaign(tmp_path / "camp")
    assert main(["submit", str(layout.root), "--dry-run", "--time", "2h"]) == 2
    assert "--time = '2h' is not a time limit" in capsys.readouterr().err
    (layout.root / "cluster.toml").write_text("partion = 'x'\n")
    assert main(["submit", str(layout.root), "--dry-run"]) == 2
    assert "did you mean 'partition'?" in capsys.readouterr().err
    assert main(["submit", str(tmp_path / "nowhere"), "--dry-run"]) == 2
    assert main(["submit", str(layout.root), "--dry-run", "--profile", str(tmp_path / "none.toml")]) == 2


def test_scheduler_json_records_are_read_back(tmp_path):
    from campaign.scheduling.submissions import Submission, read_submissions, record_submission
    layout = fake_campaign(tmp_path / "camp")
    first = Submission("slurm", "12", 1, "jobs/submit-1.sh", "2024-01-01T00:00:00+00:00", {0: "a", 3: "d"},
                       {"ranks": 1})
    record_submission(layout, first)
    record_submission(layout, Submission("slurm", "15", 2, "jobs/submit-2.sh", "", {3: "d"}, {}))
    assert [s.job_id for s in read_submissions(layout)] == ["12", "15"]
    assert read_submissions(layout)[0] == first
    assert json.loads(layout.scheduler.read_text())["submissions"][0]["tasks"] == {"0": "a", "3": "d"}
    layout.scheduler.write_text("{not json")
    with pytest.raises(LayoutError, match="is not a record of submissions"):
        read_submissions(layout)
