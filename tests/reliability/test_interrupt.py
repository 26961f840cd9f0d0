"""Issue 23, item 7: Ctrl-C ends postprocess and predict in one line, as it ends campaign run.

Probe: Ctrl-C during `postprocess` or `campaign predict` printed a traceback of 30-66 lines.
"""
from __future__ import annotations

import re
import signal
import subprocess
import sys
import time

import pytest

from conftest import plan_smoke
from probes import results_bytes, spread  # noqa: F401 (fixture)


def started(module: str, argv: list[str]) -> subprocess.Popen:
    """``python -m module argv`` with its imports done before it says ``ready`` (a Ctrl-C during the interpreter's
    own start is Python's, not the command's)."""
    code = (f"import sys; from {module} import main; print('ready', flush=True); sys.exit(main({argv!r}))")
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def interrupt(process: subprocess.Popen, wait_for: str) -> tuple[str, str]:
    """Send SIGINT once a stdout line holds ``wait_for``; return what it printed."""
    lines = []
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        assert line, f"it ended before {wait_for!r}: {''.join(lines)} {process.stderr.read()}"
        lines.append(line)
        if wait_for in line:
            break
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=120)
    return "".join(lines) + out, err


@pytest.mark.liggghts
def test_ctrl_c_in_postprocess_ends_in_one_line_and_keeps_the_results(spread):
    before = results_bytes(spread)
    process = started("cli.postprocess", [str(spread.root), "--no-3d", "--force"])
    out, err = interrupt(process, ": frame ")
    assert process.returncode == 130, (out, err)
    assert "Traceback" not in err
    assert re.fullmatch(r"postprocess: stopped \(Ctrl-C\): every result file written so far is whole \(each write is "
                        r"atomic\) and runs\.csv is as the last finished postprocess left it; run the command again "
                        r"to finish\n", err), err
    after = results_bytes(spread)
    assert after["runs.csv"] == before["runs.csv"]
    assert set(after) == set(before), "no file half-written, none removed"


def test_ctrl_c_in_predict_ends_in_one_line(tmp_path):
    # five runs of 3 s: about 3.5 s of prediction on this loaded machine with one BLAS thread (the three runs of 1 s
    # this test had were done within the 1 s it waits); predict prints its runs only when all are computed
    layout = plan_smoke(tmp_path, [0.39, 0.45, 0.5, 0.55, 0.6], shake_s=3.0)
    process = started("cli.campaign", ["predict", str(layout.root), "--budget-s", "60"])
    assert process.stdout.readline() == "ready\n"
    time.sleep(1.0)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=120)
    assert process.returncode == 130, (out, err)
    assert "Traceback" not in err
    assert re.fullmatch(r"campaign predict: stopped \(Ctrl-C\): every file written so far is whole \(each write is "
                        r"atomic\); run the command again to finish\n", err), err
    assert not layout.prediction.exists()
