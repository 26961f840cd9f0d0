"""The report's DEM-against-the-paper finding on the slider analogy at the base, from runs.csv's basal columns."""
from __future__ import annotations

import math

import pandas as pd

from postprocess.comparison import AGREES, CANNOT_TELL, DISAGREES, _basal


def runs(flags: list[str], basal: list[float]) -> pd.DataFrame:
    return pd.DataFrame({"flag": "ok", "mu_eff": [0.7] * len(flags), "basal_flag": flags, "basal_friction": basal})


def test_runs_without_a_basal_series_cannot_tell_instead_of_disagreeing():
    # runs planned before the floor's force was recorded: every basal number NaN (the finding said "disagrees")
    (finding,) = _basal(runs(["no_series", "no_series"], [math.nan, math.nan]))
    assert finding.verdict == CANNOT_TELL


def test_the_verdict_follows_each_run_s_own_judgement():
    (finding,) = _basal(runs(["ok", "disagrees", "no_series"], [0.68, 0.36, math.nan]))
    assert finding.verdict == DISAGREES and "1 of 2 runs disagree" in finding.why
    (finding,) = _basal(runs(["ok", "ok", "too_short"], [0.68, 0.71, math.nan]))
    assert finding.verdict == AGREES and "0 of 2 runs disagree" in finding.why
