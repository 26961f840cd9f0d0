"""Behaviour shared by both command lines."""
from __future__ import annotations

import subprocess
import sys

import pytest

from campaign.cli import main as campaign_main
from specs import write_spec

CLOSED_STDOUT = ("import os, sys; r, w = os.pipe(); os.close(r); os.dup2(w, 1); "
                 "from {module} import main; sys.exit(main(sys.argv[1:]))")


@pytest.mark.parametrize("module, words", [("campaign.cli", ["status"]), ("campaign.cli", ["status", "--json"]),
                                           ("postprocess.cli", [])])
def test_a_closed_pipe_ends_quietly(tmp_path, module, words):
    """`campaign status DIR | head -1`: the reader went away; no traceback, exit 0."""
    campaign_main(["plan", str(write_spec(tmp_path)), "--out", str(tmp_path / "c")])
    done = subprocess.run([sys.executable, "-c", CLOSED_STDOUT.format(module=module), *words[:1],
                           str(tmp_path / "c"), *words[1:]], capture_output=True, text=True)
    assert "Traceback" not in done.stderr and "BrokenPipeError" not in done.stderr, done.stderr
    assert done.returncode == 0
