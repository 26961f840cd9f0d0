"""Issue 23, items 1 and 4: a finished run's results are never lost, and no result file can lie.

Probes: a done run whose dumps were deleted (a cluster's scratch purge) vanished from runs.csv and points.csv,
with "skipped ... not done: no dumps (done)", and report.html and friction_law.json were left stale; under
``ulimit -f 30`` postprocess --force failed with "cannot use: File too large" naming no file, left
figures/fig2ab.png cut at 30,720 bytes, the next postprocess said "report.html is up to date", and the run's
row read "read_error: cannot read None".
"""
from __future__ import annotations

import errno
import os
import re
import shutil
import subprocess
import sys

import pytest

from campaign import atomic
from campaign.exits import exit_with
from cli.postprocess import main as postprocess
from postprocess.spreading import USABLE_FLAGS
from probes import results_bytes, rows, spread  # noqa: F401 (fixture)

liggghts = pytest.mark.liggghts


@liggghts
def test_a_done_run_whose_dumps_are_gone_keeps_its_row_and_is_not_analysed_again(spread, capsys):
    purged, other = spread.run_ids()
    before = rows(spread)
    summary = spread.results_for_run(purged).summary.read_bytes()
    report = spread.report.read_bytes()
    shutil.rmtree(spread.run(purged).dumps)  # what a scratch purge does; summary.json stays
    assert postprocess([str(spread.root), "--no-3d"]) == 0
    out = capsys.readouterr().out
    table = rows(spread)
    assert list(table.index) == [purged, other]
    assert table.loc[purged, "flag"] == before.loc[purged, "flag"] and table.loc[purged, "flag"] in USABLE_FLAGS
    assert table.loc[purged, "mu_eff"] == before.loc[purged, "mu_eff"]
    assert table.loc[purged, "dumps_gone"] and not table.loc[other, "dumps_gone"]
    assert re.search(rf"{purged}: \w+ mu_eff = [\d.]+ \+/- [\d.]+ kept: its dumps are gone \(dumps/ holds no frame\); "
                     rf"its last analysis \(analysis version \d+\) is kept and it cannot be analysed again: `campaign "
                     rf"run \S+ --rerun {purged}` runs it anew", out), out
    assert "not done" not in out and "skipped" not in out
    assert spread.results_for_run(purged).summary.read_bytes() == summary
    assert purged in spread.points_table.read_text()
    page = spread.report.read_text()
    assert spread.report.read_bytes() != report and "(dumps gone)" in page  # the report is made again, and says so
    assert purged in spread.law_windows.read_text(), "the law still counts the run's windows"
    assert postprocess([str(spread.root), "--no-3d", "--force"]) == 0  # --force cannot analyse it either
    assert rows(spread).loc[purged, "mu_eff"] == before.loc[purged, "mu_eff"]
    assert "cannot be analysed again" in capsys.readouterr().out


@liggghts
def test_with_every_run_purged_runs_csv_keeps_every_row(spread, capsys):
    for run_id in spread.run_ids():
        shutil.rmtree(spread.run(run_id).dumps)
    assert postprocess([str(spread.root), "--no-3d"]) == 0
    table = rows(spread)
    assert list(table.index) == spread.run_ids() and table["dumps_gone"].all()
    assert set(table["flag"]) <= set(USABLE_FLAGS) and table["mu_eff"].notna().all()
    assert "2 kept whose dumps are gone" in capsys.readouterr().out


@liggghts
def test_a_run_purged_before_it_was_analysed_is_flagged_not_dropped(spread):
    purged, other = spread.run_ids()
    shutil.rmtree(spread.run(purged).dumps)
    shutil.rmtree(spread.results_for_run(purged).root)
    assert postprocess([str(spread.root), "--no-3d"]) == 0
    table = rows(spread)
    assert list(table.index) == [purged, other]
    assert table.loc[purged, "flag"] == "no_dumps" and table.loc[purged, "dumps_gone"]
    assert re.search(rf"done, but \S+/dumps holds no frame \(deleted or purged\) and the run was never analysed: "
                     rf"nothing to measure; `campaign run \S+ --rerun {purged}` runs it again",
                     table.loc[purged, "reason"])
    assert table.loc[other, "flag"] in USABLE_FLAGS


def _postprocess_under_file_limit(root, blocks: int) -> subprocess.CompletedProcess:
    """``postprocess ROOT --no-3d --force`` in a shell whose files may hold ``blocks`` x 1024 bytes at most."""
    return subprocess.run(["bash", "-c", f"ulimit -f {blocks}; exec {sys.executable} -m cli.postprocess {root} "
                           f"--no-3d --force"], capture_output=True, text=True, timeout=600)


@liggghts
def test_a_write_that_fails_names_its_file_and_leaves_every_result_whole(spread):
    before = results_bytes(spread)
    done = _postprocess_under_file_limit(spread.root, 30)
    assert done.returncode == 1, done.stderr
    assert re.fullmatch(rf"postprocess: failed: cannot write {re.escape(str(spread.results_dir))}/\S+: File too "
                        rf"large; it holds what it held before \(every write is atomic\) and the files written before "
                        rf"it are kept: raise the file-size limit of this shell \(ulimit -f; it is 30,720 bytes\) or "
                        rf"free space, then run the command again\n", done.stderr), done.stderr
    assert results_bytes(spread) == before, "no result file was cut short or replaced"
    assert not [p for p in spread.results_dir.rglob(".*") if p.name not in (".report.fingerprint", ".made_from")], \
        "no temporary file is left"
    assert postprocess([str(spread.root), "--no-3d"]) == 0
    assert not rows(spread)["flag"].isin(["read_error"]).any()


@liggghts
def test_a_result_file_cut_short_is_made_again_not_taken_as_up_to_date(spread, capsys):
    figure = spread.figure("fig2ab").with_suffix(".png")
    whole = figure.read_bytes()
    figure.write_bytes(whole[:30_720])  # what a write stopped by the file-size limit left before
    assert postprocess([str(spread.root), "--no-3d"]) == 0
    out = capsys.readouterr().out
    assert "is up to date" not in out
    assert "making the report: results/figures/fig2ab.png is not the file the last report made" in out
    assert figure.read_bytes() == whole
    assert postprocess([str(spread.root), "--no-3d"]) == 0
    assert "report.html is up to date" in capsys.readouterr().out  # and once made, it is


@pytest.mark.parametrize("code, words", [(errno.ENOSPC, r"free space on its disk \(df -h \S+\)"),
                                         (errno.EFBIG, r"raise the file-size limit of this shell \(ulimit -f")])
def test_a_full_disk_keeps_the_old_file_and_says_which_file(tmp_path, capsys, monkeypatch, code, words):
    path = tmp_path / "results" / "runs.csv"
    atomic.write_text(path, "run_id\nr0\n")

    def full(fd: int) -> None:
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(atomic.os, "fsync", full)
    with pytest.raises(atomic.WriteError) as caught:
        atomic.write_text(path, "run_id\nr0\nr1\n")
    assert caught.value.filename == str(path) and caught.value.errno == code
    assert path.read_text() == "run_id\nr0\n" and [p.name for p in path.parent.iterdir()] == ["runs.csv"]
    assert exit_with("postprocess", caught.value) == 1
    assert re.fullmatch(rf"postprocess: failed: cannot write {re.escape(str(path))}: {os.strerror(code)}; it holds "
                        rf"what it held before \(every write is atomic\) and the files written before it are kept: "
                        rf"{words}.*, then run the command again\n", capsys.readouterr().err)


def test_a_library_that_writes_to_a_path_is_atomic_too(tmp_path):
    """Figures, Parquet and .vtu go through write_with: a failure half-way leaves the old file."""
    path = tmp_path / "fig.png"
    path.write_bytes(b"old picture")

    def half(tmp) -> None:
        tmp.write_bytes(b"new pic")
        raise OSError(errno.EFBIG, os.strerror(errno.EFBIG))

    with pytest.raises(atomic.WriteError, match="File too large") as caught:
        atomic.write_with(path, half)
    assert caught.value.filename == str(path)
    assert path.read_bytes() == b"old picture" and [p.name for p in tmp_path.iterdir()] == ["fig.png"]
