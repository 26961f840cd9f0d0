"""Atomic writes: whole files only, and the permissions an ordinary write would give."""
from __future__ import annotations

import os
import stat

import pytest

from campaign import atomic


def test_written_files_follow_the_umask_not_mkstemps_0600(tmp_path):
    old = os.umask(0o022)
    try:
        mask = os.umask(0o022)
        path = tmp_path / "sub" / "manifest.csv"
        atomic.write_text(path, "run_id\n")
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask
        assert stat.S_IMODE(path.stat().st_mode) & stat.S_IRGRP, "group members can read a shared campaign"
    finally:
        os.umask(old)


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    path = tmp_path / "state.json"
    atomic.write_json(path, {"state": "done"})

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(atomic.os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        atomic.write_json(path, {"state": "running"})
    assert path.read_text() == '{\n  "state": "done"\n}\n'
    assert [p.name for p in tmp_path.iterdir()] == ["state.json"]


def test_write_if_changed_leaves_identical_files_alone(tmp_path):
    path = tmp_path / "deck"
    assert atomic.write_if_changed(path, "run 10\n") is True
    mtime = path.stat().st_mtime_ns
    assert atomic.write_if_changed(path, "run 10\n") is False
    assert path.stat().st_mtime_ns == mtime
