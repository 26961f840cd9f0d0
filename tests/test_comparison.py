"""The report's DEM-against-the-paper findings from runs.csv's columns: the slider at the floor's own friction, the
closure to the spreading, and numbers against the paper's cut-offs (within errors of a cut-off is 'cannot tell')."""
from __future__ import annotations

import math

import pandas as pd

from physics.slider import sliding_fraction
from postprocess.basal import SLIDING_THRESHOLD
from postprocess.comparison import AGREES, CANNOT_TELL, DISAGREES, _basal, _friction_level, _profiles

GAMMA = 1.578  # a = 0.5 mm, f = 28 Hz


def runs(flags: list[str], basal: list[float], sliding: list[float] | None = None, mu_eff: float = 0.7,
         gamma: list[float] | None = None) -> pd.DataFrame:
    gamma = gamma or [GAMMA] * len(flags)
    sliding = sliding if sliding is not None else [sliding_fraction(g, b, SLIDING_THRESHOLD)
                                                   if math.isfinite(b) else math.nan for g, b in zip(gamma, basal)]
    return pd.DataFrame({"run_id": [f"r{k}" for k in range(len(flags))], "flag": "ok", "mu_eff": mu_eff,
                         "gamma": gamma, "basal_flag": flags, "basal_friction": basal,
                         "basal_friction_stderr": 0.003, "sliding_fraction": sliding})


def test_runs_without_a_basal_series_cannot_tell_instead_of_disagreeing():
    # runs planned before the floor's force was recorded: every basal number NaN (the finding said "disagrees")
    slider, closure = _basal(runs(["no_series", "no_series"], [math.nan, math.nan]))
    assert slider.verdict == closure.verdict == CANNOT_TELL


def test_the_closure_follows_each_run_s_own_judgement():
    _, closure = _basal(runs(["ok", "disagrees", "no_series"], [0.68, 0.36, math.nan]))
    assert closure.verdict == DISAGREES and "1 of 2 runs" in closure.why
    _, closure = _basal(runs(["ok", "ok", "too_short"], [0.68, 0.71, math.nan]))
    assert closure.verdict == AGREES and "0 of 2 runs" in closure.why


def test_a_layer_sliding_as_the_slider_at_the_floor_s_friction_agrees_and_the_closure_is_what_fails():
    """The demo's finding: the layer slides as the slider at Gamma/mu_b (not at Gamma/mu_eff), while mu_eff is about
    twice mu_b: the slider holds, the closure from mu_b to the spreading does not. At a = 0.3 mm (Gamma = 0.947)
    the slider at mu_eff stops and starts (56% of the period), at a = 0.5 mm it slides 94%, as the layer nearly does:
    only the first tells the two sliders apart."""
    table = runs(["disagrees", "disagrees"], [0.37, 0.38], gamma=[0.947, GAMMA])
    slider, closure = _basal(table)
    assert slider.verdict == AGREES and "0 of 2 runs differ from the slider at μ_b" in slider.why
    assert "1 of 2 are told from the slider at μ_eff" in slider.why
    assert closure.verdict == DISAGREES and "what fails is the closure from μ_b to the spreading" in closure.why
    assert "not the slider" in closure.why


def test_a_layer_that_does_not_slide_as_the_slider_at_mu_b_disagrees():
    at_mu_b = sliding_fraction(GAMMA, 0.37, SLIDING_THRESHOLD)
    slider, _ = _basal(runs(["disagrees"], [0.37], sliding=[at_mu_b - 0.1]))
    assert slider.verdict == DISAGREES and "1 of 1 runs differ" in slider.why


def profile_runs(centre: list[float], centre_err: list[float]) -> pd.DataFrame:
    return pd.DataFrame({"run_id": [f"r{k}" for k in range(len(centre))], "flag": "ok", "residual_centre": centre,
                         "residual_centre_stderr": centre_err, "residual_edge": 0.08, "residual_edge_stderr": 0.005})


def test_a_residual_within_errors_of_its_cut_off_cannot_tell():
    """The issue's case: 6.2% against the 6% cut-off (1.5 x the paper's 4%) is not a disagreement when its error is
    0.4%; 7% +/- 0.3% is; 5% +/- 0.3% agrees."""
    near = _profiles(profile_runs([0.062, 0.05], [0.004, 0.003]))
    assert near.verdict == CANNOT_TELL and "1 of 2 runs within 2 standard errors" in near.why and "r0" in near.why
    assert _profiles(profile_runs([0.07, 0.05], [0.003, 0.003])).verdict == DISAGREES
    assert _profiles(profile_runs([0.05, 0.045], [0.003, 0.003])).verdict == AGREES


def test_mu_within_errors_of_30_percent_of_the_contact_friction_cannot_tell():
    table = pd.DataFrame({"run_id": ["r0", "r1"], "flag": "ok", "mu_eff": [0.65, 0.78], "mu_eff_stderr": [0.01, 0.02]})
    near = _friction_level(table, 0.6)  # 0.78 is 30% +/- 3.3% above 0.6
    assert near.verdict == CANNOT_TELL and "r1" in near.why
    table["mu_eff"] = [0.65, 0.85]
    assert _friction_level(table, 0.6).verdict == DISAGREES
    table["mu_eff"] = [0.65, 0.7]
    assert _friction_level(table, 0.6).verdict == AGREES


def test_a_campaign_without_a_law_or_numbers_ends_every_finding_in_words(tmp_path):
    """friction_law.json of runs without an independent window (level none, its NaN written as null), and one whose
    errors are null: every finding is made, none raises (the fuzz test of the reliability suite found a null
    height span that the text formatted)."""
    import json

    import numpy as np

    from lawsynth import D, conditions_of
    from postprocess.comparison import compare
    from postprocess.law.campaign_law import law_document, law_of_runs
    from postprocess.law.height import RunWindows, independent_windows

    empty = independent_windows(np.arange(4.0), np.ones(4), np.ones(4), 1e-5, 3e-4, 28.0)
    runs = [RunWindows("r", "a0.3", D, empty)]
    document = json.loads(json.dumps(law_document(law_of_runs(runs, conditions_of(runs), {}, {}))))
    assert document["level"] == "none" and document["height_span_d"] == [None, None]
    table = pd.DataFrame({"run_id": ["r"], "flag": ["too_few_frames"], "mu_eff": [math.nan]})
    findings = compare(table, document, 0.6)
    assert findings and all(f.verdict == CANNOT_TELL and f.why.startswith("cannot tell") for f in findings)
    document.update(level="paper_n", mu_0={"status": "fitted", "value": 0.4, "stderr": None},
                    direction={"value": "paper", "meaning": "", "mu_inf_minus_mu_0": {}})
    assert compare(table, document, 0.6)
    from postprocess.report import _law_section
    document["noise"].update(within_scale=None, scale=None, run_scatter=None)
    assert "run-to-run offset nan" in _law_section(document)
