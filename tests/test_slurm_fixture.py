"""The SLURM fixture's rule: a SLURM that cannot start fails the tests in CI (CI=true) and skips them elsewhere."""
from __future__ import annotations

import pytest

from slurm_fixture import _unavailable


def test_unavailable_slurm_fails_in_ci_and_skips_elsewhere(monkeypatch):
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="SLURM must run in CI but cannot: slurmd is missing"):
        _unavailable("slurmd is missing")
    monkeypatch.delenv("CI")
    with pytest.raises(pytest.skip.Exception, match="no one-node SLURM here: slurmd is missing"):
        _unavailable("slurmd is missing")
