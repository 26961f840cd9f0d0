"""The report's verdicts on synthetic campaigns with a known truth (tests/lawsynth.py: windows and runs drawn from a
known law with slow, correlated width noise and seed offsets), through friction_law.json and the comparison with the
paper, as `postprocess` makes them: the paper's own law, a flat law, a law the other way round, a single run.

Each truth must give the verdict it deserves (agrees / disagrees / cannot tell), a 'cannot tell' must say so and why,
and the stated errors of what the verdicts rest on must cover the truth as normal errors do. Seeds fix the draws, so
the outcomes are deterministic; the seeds are not chosen (the first few of each case).
"""
from __future__ import annotations

import numpy as np
import pytest

from lawsynth import D, Truth, campaign, conditions_of, frames, law_and_findings
from postprocess.comparison import AGREES, CANNOT_TELL, DISAGREES
from postprocess.law.campaign_law import law_of_runs
from postprocess.law.height import DEFAULT_SEED_SCATTER, RunWindows, independent_windows

PAPER = Truth()
#: mu = mu_P(I) at every height: N so small that exp(-H/(N d)) vanishes.
FLAT = Truth(n_grains=0.01)
#: mu_0 above mu_inf: thin layers have more friction (what the DEM shows, docs/results.md).
INVERTED = Truth(mu_0=0.9, n_grains=4.0)
#: The findings built on the friction law (the others need runs.csv's profile, level and floor columns).
LAW_TOPICS = ("μ at the runs' own H and I", "thin layers", "μ₀", "N", "μ∞ per driving condition", "peak of μ_P(I)")


def rich(truth: Truth, seed: int):
    """4 amplitudes x 2 start heights (6 and 16 d) x 2 seeds, seed offsets of 0.01."""
    return campaign(truth, np.random.default_rng(seed), replicates=2, run_scatter=0.01)


def demo_sized(truth: Truth, seed: int, starts_d=(4.0, 6.0)):
    """The demo's grid: 2 amplitudes x 2 sections, one seed each (no replicates), seed offsets of 0.015."""
    return campaign(truth, np.random.default_rng(seed), amplitudes_mm=(0.3, 0.5), starts_d=starts_d,
                    run_scatter=0.015)


def law_verdicts(findings) -> dict[str, str]:
    """The verdicts of the law's findings; every 'cannot tell' among all the findings says so first."""
    for finding in findings.values():
        assert finding.verdict != CANNOT_TELL or finding.why.startswith("cannot tell"), finding
    return {topic: findings[topic].verdict for topic in LAW_TOPICS if topic in findings}


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_paper_s_law_is_agreed_with_where_the_runs_resolve_it(seed):
    document, findings = law_and_findings(rich(PAPER, seed))
    assert findings["thin layers"].verdict == AGREES and "μ rises with H" in findings["thin layers"].dem
    assert findings["μ at the runs' own H and I"].verdict == AGREES
    assert findings["μ₀"].verdict == AGREES
    assert DISAGREES not in law_verdicts(findings).values(), law_verdicts(findings)
    assert document["direction"]["value"] == "paper"
    assert document["noise"]["run_scatter_source"] == "seed_replicates"


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_demo_sized_campaign_of_the_paper_s_law_cannot_tell_its_trend_and_says_so(seed):
    """Two sections 1.5 d apart and the seeds' scatter: the paper's rise (about 0.02 per d) is 1-2 standard errors."""
    document, findings = law_and_findings(demo_sized(PAPER, seed))
    thin = findings["thin layers"]
    assert thin.verdict == CANNOT_TELL and thin.why.startswith("cannot tell: the trend across runs is")
    assert "do not resolve it" in thin.why and "no seed replicates" in thin.why
    assert findings["μ at the runs' own H and I"].verdict == AGREES
    assert DISAGREES not in law_verdicts(findings).values(), law_verdicts(findings)
    assert document["noise"]["run_scatter_source"] == "seed_scatter_given"
    assert document["noise"]["seed_scatter"] == DEFAULT_SEED_SCATTER


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_flat_law_is_no_rise_where_the_paper_s_would_show_one(seed):
    _, findings = law_and_findings(rich(FLAT, seed))
    thin = findings["thin layers"]
    assert thin.verdict == DISAGREES and "no rise with H" in thin.dem and "the paper's Eq. (10)" in thin.why
    assert findings["μ at the runs' own H and I"].verdict == DISAGREES
    assert findings["μ₀"].verdict == DISAGREES  # a flat law's deep-layer mu is mu_P(I): mu_inf may rightly agree


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_an_inverted_law_is_the_opposite_trend_never_an_agreement(seed):
    document, findings = law_and_findings(demo_sized(INVERTED, seed, starts_d=(4.0, 8.0)))
    assert document["direction"]["value"] == "inverted"
    thin = findings["thin layers"]
    assert thin.verdict == DISAGREES and "thin layers have MORE friction" in thin.dem
    assert "the opposite of the paper's trend" in thin.why
    mu_0 = findings["μ₀"]
    assert mu_0.verdict == DISAGREES and "the other way round" in mu_0.why
    for topic in ("μ∞ per driving condition", "peak of μ_P(I)"):
        assert findings[topic].verdict == CANNOT_TELL and "the other way round" in findings[topic].why
    assert AGREES not in law_verdicts(findings).values(), law_verdicts(findings)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_single_run_cannot_tell_its_trend_and_says_so(seed):
    """One run: no other height to compare with (its drift in time is not a height law), no replicate to measure the
    seeds' scatter (the documented default is used, and said)."""
    document, findings = law_and_findings(campaign(PAPER, np.random.default_rng(seed), amplitudes_mm=(0.39,),
                                                   starts_d=(5.0,)))
    thin = findings["thin layers"]
    assert thin.verdict == CANNOT_TELL and thin.why.startswith("cannot tell: 1 run(s), none of them at another height")
    assert "drift in time" in thin.why and "the windows' trend" in thin.dem
    assert findings["N"].verdict == CANNOT_TELL and findings["N"].why.startswith("cannot tell")
    assert DISAGREES not in law_verdicts(findings).values(), law_verdicts(findings)
    assert "no seed replicates" in document["noise"]["run_scatter_basis"]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_single_run_of_a_law_the_other_way_round_never_agrees(seed):
    """The issue's one-run campaign: a held-N fit with mu_0 = 0.78 above mu_inf said 'mu_inf agrees'."""
    _, findings = law_and_findings(campaign(Truth(mu_0=0.78), np.random.default_rng(seed), amplitudes_mm=(0.39,),
                                            starts_d=(6.0,)))
    for topic in ("thin layers", "μ₀", "μ∞ per driving condition", "peak of μ_P(I)"):
        assert findings[topic].verdict != AGREES, (topic, findings[topic])
    assert findings["μ∞ per driving condition"].verdict == CANNOT_TELL
    assert findings["μ at the runs' own H and I"].verdict == DISAGREES


def _sections_apart(seed: int, replicates: int, bias: float = 0.15, seed_offset: float = 0.005):
    """2 amplitudes x 2 sections, the thinner section's mu raised by ``bias`` beyond Eq. (9) (a height signal that
    is not Eq. (9)'s shape), seeds differing by ``seed_offset``."""
    rng = np.random.default_rng(seed)
    runs = []
    for a_mm in (0.3, 0.5):
        a = a_mm * 1e-3
        for start, extra in ((4.0, bias), (8.0, 0.0)):
            section = 24e-6 * (start / 5.0) ** 2
            for rep in range(replicates):
                t, w, h = frames(a, 28.0, section, start, PAPER.mu_inf(a, 28.0), PAPER, rng,
                                 run_offset=extra + seed_offset * rng.standard_normal())
                runs.append(RunWindows(f"a{a_mm}_H{start}_r{rep}", f"a{a_mm}", D,
                                       independent_windows(t, w, h, section, a, 28.0), f"a{a_mm}_H{start}"))
    return runs


@pytest.mark.parametrize("seed", [1, 2])
def test_the_run_to_run_offset_is_the_seeds_and_does_not_absorb_the_difference_between_sections(seed):
    """The issue's demo: an offset fitted to the runs took the sections' difference (the height signal) for run
    scatter (0.054, three times the seeds' 0.018). Measured on seed replicates it is the seeds' (0.005 here); with
    none it is the seeds' documented scatter: never the 0.15 between sections, which the trend then resolves."""
    document, findings = law_and_findings(_sections_apart(seed, replicates=2))
    noise = document["noise"]
    assert noise["run_scatter_source"] == "seed_replicates" and noise["replicate_points"] == 4
    assert noise["run_scatter"] < 0.012, noise["run_scatter"]
    assert findings["thin layers"].verdict == DISAGREES and "MORE friction" in findings["thin layers"].dem
    document, _ = law_and_findings(_sections_apart(seed, replicates=1))
    noise = document["noise"]
    assert noise["run_scatter_source"] == "seed_scatter_given" and noise["run_scatter"] <= DEFAULT_SEED_SCATTER
    assert document["run_trend"]["d_mu_d_height_d"]["value"] < 0


def _trend_and_gap_z(runs) -> tuple[list[float], list[float]]:
    result = law_of_runs(runs, conditions_of(runs), {}, {})
    trend = result.run_trend
    z_trend = [(trend.slope.value - trend.paper) / trend.slope.stderr]
    z_trend += [(e.value - trend.paper_by_condition[c]) / e.stderr for c, e in trend.by_condition.items()]
    return z_trend, [r.z for r in result.paper.runs]


@pytest.mark.slow
def test_the_errors_the_verdicts_rest_on_cover_the_truth_as_normal_errors_do():
    """24 campaigns of the paper's law (2 amplitudes x 2 sections x 2 seeds, seed offsets 0.015): the trend across runs
    against the paper's at the same runs (its exact expectation: the fit is linear) and each run's gap to Eq. (10),
    in their stated errors. Measured: sd 0.91 and 0.76, 94% and 98% within 2 sigma (the gaps' errors hold the
    uncertainty of an offset measured on 4 pairs of seeds). Without replicates the documented seeds' scatter (0.018,
    above the truth's 0.015 here) gives errors that are larger, never smaller: sd 0.75."""
    z_trend, z_gap, z_given = [], [], []
    for seed in range(24):
        rng = np.random.default_rng(500 + seed)
        runs = campaign(PAPER, rng, amplitudes_mm=(0.3, 0.5), starts_d=(4.0, 8.0), replicates=2, run_scatter=0.015)
        trend, gap = _trend_and_gap_z(runs)
        z_trend += trend
        z_gap += gap
        z_given += _trend_and_gap_z(demo_sized(PAPER, 700 + seed, starts_d=(4.0, 8.0)))[0]
    z_trend, z_gap, z_given = np.array(z_trend), np.array(z_gap), np.array(z_given)
    assert 0.75 < np.std(z_trend) < 1.3 and np.mean(np.abs(z_trend) < 2) > 0.88, np.std(z_trend)
    assert 0.6 < np.std(z_gap) < 1.3 and np.mean(np.abs(z_gap) < 2) > 0.88, np.std(z_gap)
    assert abs(np.mean(z_trend)) < 0.45 and abs(np.mean(z_gap)) < 0.45
    assert np.std(z_given) < 1.3
