"""postprocess.tribometer on made-up series: mu from a known drift, the transient cut, the flags, the files read."""
from __future__ import annotations

import math

import numpy as np
import pytest

from campaign.errors import ReadError
from physics.tribometer import drift_from_mu
from postprocess.tribometer import analyse_drift, exact_slider_mu, read_drift_series

A, F, S = 0.39e-3, 28.0, 0.05


def series(mu: float = 0.57, periods: int = 40, noise: float = 0.5e-3, seed: int = 0, compaction: float = 0.06):
    """Per-period drifts about the linear drift of ``mu`` (a kick first, faster while compacting), and heights."""
    rng = np.random.default_rng(seed)
    k = np.arange(periods)
    v = float(drift_from_mu(mu, A, F, S))
    drifts = v * (1 + 0.3 * np.exp(-k / 3.0)) + rng.normal(0.0, noise, periods)
    drifts[0] = -15e-3
    heights = 1.8e-3 * (1 + compaction * np.exp(-k / 4.0)) + rng.normal(0.0, 2e-6, periods)
    return drifts, heights


def test_a_known_drift_gives_its_mu_after_the_transient():
    drifts, heights = series()
    result = analyse_drift(drifts, heights, A, F, S, source="strobe")
    assert result.flag in ("ok", "not_linear") and result.transient_periods == 5  # 6% e^(-k/4) under 2% at k = 5
    assert result.drift.n == 35
    assert result.mu == pytest.approx(0.57, abs=3 * result.mu_stderr + 0.01)
    assert 0 < result.mu_stat_stderr <= result.mu_stderr
    assert abs(result.mu_sys_slider) < 0.01  # s/mu = 0.09: the exact slider's mu differs by a fraction of a percent


def test_the_error_covers_the_scatter_of_made_up_replicates():
    mus = []
    bars = []
    for seed in range(40):
        drifts, heights = series(seed=seed, compaction=0.0)
        r = analyse_drift(drifts, heights, A, F, S, source="strobe", seed_scatter=0.0)
        mus.append(r.mu)
        bars.append(r.mu_stat_stderr)
    ratio = float(np.std(mus, ddof=1) / np.sqrt(np.mean(np.square(bars))))
    assert 0.7 < ratio < 1.4, ratio


@pytest.mark.parametrize("case, flag, words", [
    ("still", "no_drift", "not 2 standard errors above 0: mu >= "),
    ("no_tilt", "no_tilt", "tilt = 0"),
    ("compacting", "transient_only", "still compacts"),
    ("lost", "grains_lost", "grains were lost"),
    ("slowing", "not_linear", "not linear in time"),
    ("creeping", "compacting", "still compacts while it drifts"),
])
def test_flags(case, flag, words):
    drifts, heights = series()
    tilt, mass_change = S, 0.0
    if case == "still":
        drifts = np.random.default_rng(4).normal(0.0, 0.5e-3, 40)
    elif case == "no_tilt":
        tilt = 0.0
    elif case == "compacting":
        heights = 1.8e-3 * (2 - np.arange(40) / 40)  # compacts steadily to the end: within 2% of its late value
        # only from period 33 on, 7 periods before the end
    elif case == "lost":
        mass_change = 0.01
    elif case == "slowing":
        drifts = np.linspace(12e-3, 5e-3, 40)
    elif case == "creeping":
        heights = 1.8e-3 * (1 + 0.08 * np.linspace(1, 0, 40))  # 8% over the run: still 3% over the kept periods
    result = analyse_drift(drifts, heights, A, F, tilt, source="strobe", mass_change=mass_change)
    assert result.flag == flag and words in result.reason, result.reason
    assert math.isfinite(result.mu) == (flag in ("not_linear", "compacting"))


def test_the_exact_slider_s_mu_is_lower_at_larger_tilts():
    v = float(drift_from_mu(0.55, A, F, 0.15))
    assert 0.52 < exact_slider_mu(v, A, F, 0.15) < 0.55  # the slider drifts slower than linear: the same drift needs
    # less friction
    assert math.isnan(exact_slider_mu(-1e-3, A, F, 0.05))


def test_read_drift_series(tmp_path):
    path = tmp_path / "drift.txt"
    path.write_text("# Time-averaged data for fix drift\n# TimeStep v_layer_xc v_layer_zc v_layer_vx\n"
                    "100 0.001 0.0005 0.0\n200 0.0012 0.0005 0.01\n300 0.00")
    drift = read_drift_series(path)
    assert drift.step.tolist() == [100, 200] and drift.xcm_m.tolist() == [0.001, 0.0012]  # the cut line left out
    path.write_text("# TimeStep v_basal_fx v_basal_fz v_layer_vx v_layer_mass\n1 2 3 4 5\n")
    with pytest.raises(ReadError, match="not the file of a tribometer deck"):
        read_drift_series(path)
    path.write_text("# TimeStep v_layer_xc v_layer_zc v_layer_vx\n1 nan 3 4\n2 1 1 1\n")
    with pytest.raises(ReadError, match="line 2"):
        read_drift_series(path)
