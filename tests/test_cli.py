"""Behaviour shared by both command lines."""
from __future__ import annotations

import subprocess
import sys

import pytest

from cli.campaign import main as campaign_main
from specs import write_spec

CLOSED_STDOUT = ("import os, sys; r, w = os.pipe(); os.close(r); os.dup2(w, 1); "
                 "from {module} import main; sys.exit(main(sys.argv[1:]))")


@pytest.mark.parametrize("module, words", [("cli.campaign", ["status"]), ("cli.campaign", ["status", "--json"]),
                                           ("cli.postprocess", [])])
def test_a_closed_pipe_ends_quietly(tmp_path, module, words):
    """`campaign status DIR | head -1`: the reader went away; no traceback, exit 0."""
    campaign_main(["plan", str(write_spec(tmp_path)), "--out", str(tmp_path / "c")])
    done = subprocess.run([sys.executable, "-c", CLOSED_STDOUT.format(module=module), *words[:1],
                           str(tmp_path / "c"), *words[1:]], capture_output=True, text=True)
    assert "Traceback" not in done.stderr and "BrokenPipeError" not in done.stderr, done.stderr
    assert done.returncode == 0


@pytest.mark.parametrize("words, message", [
    (["plan", "{d}", "--out", "{tmp}/o"], r"spec file .* cannot be read \(Is a directory\); give the path of a TOML"),
    (["plan", "{spec}", "--out", "{spec}"], r"--out .* is a file, not a campaign folder"),
    (["init", "--out", "{d}", "--force"], r"cannot use .*: Is a directory"),
    (["submit", "{camp}", "--dry-run", "--profile", "{d}"], r"cluster profile .* cannot be read"),
    (["submit", "{camp}", "--dry-run", "--sbatch-arg=--array=0-999"], r"sets what campaign submit decides itself"),
    (["submit", "{camp}", "--dry-run", "--sbatch-arg=-o/tmp/x"], r"sets what campaign submit decides itself"),
])
def test_bad_paths_and_options_exit_2_with_a_message(tmp_path, capsys, words, message):
    spec = write_spec(tmp_path)
    (tmp_path / "d").mkdir()
    campaign_main(["plan", str(spec), "--out", str(tmp_path / "camp")])
    capsys.readouterr()
    argv = [w.format(d=tmp_path / "d", tmp=tmp_path, spec=spec, camp=tmp_path / "camp") for w in words]
    assert campaign_main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and __import__("re").search(message, err), err


def test_sbatch_options_that_do_not_collide_are_kept():
    from campaign.scheduling.profile import check_sbatch_arg
    assert check_sbatch_arg("--qos=high") == "--qos=high"
    assert check_sbatch_arg("--exclusive") == "--exclusive"
    assert check_sbatch_arg("--account=x") == "--account=x"
