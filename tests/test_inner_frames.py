"""The inner state is measured in both frames, and the two agree (the six smoke runs of ``frames_campaign``: a = 0.39
mm, f = 28 Hz, S = 10 mm2, seeds 0-2 in the tray and in the lab frame, shaken 0.25 s; no postprocess needed).

In the lab frame the deck's block is the tray frame's without the pseudo-force (the tray moves), velocities are taken
relative to the tray's -a w sin(w t) and the floor fix holds the end walls too: what can be measured there is
everything, and these checks say it is the same thing. Each run is measured from 2 periods after the release (its
floor friction over the same window).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from campaign.record import RunRecord
from postprocess.basal import basal_row
from postprocess.inner import analyse_inner
from postprocess.inner_row import read_inner_data

pytestmark = pytest.mark.liggghts

COMPARED = ("stress_ratio_core", "stress_ratio_mid", "response_factor", "floor_friction_accelerating",
            "floor_friction_decelerating")


@pytest.fixture(scope="module")
def measured(frames_campaign):
    out = {"tray": [], "lab": []}
    for run_id in frames_campaign.run_ids():
        paths = frames_campaign.run(run_id)
        record = RunRecord.read(paths)
        si, derived = record.parameters, record.derived
        basal = basal_row(paths, si, derived, {"transient_end_s": math.nan})
        data = read_inner_data(paths, derived)
        result = analyse_inner(data, si.amplitude_m, si.frequency_hz, si.grain_diameter_m, basal["basal_friction"],
                               2.0 * derived["period_s"], derived["inner_samples_per_period"])
        out[si.frame].append(result)
    return out


def test_both_frames_record_a_balanced_inner_state(measured):
    for frame, runs in measured.items():
        assert len(runs) == 3
        for result in runs:
            v = result.values
            assert result.n_periods >= 4, frame
            assert v["check_fz_over_weight"] == pytest.approx(1.0, abs=0.02), frame
            assert v["check_szz_over_overburden"] == pytest.approx(1.0, abs=0.1), frame  # hydrostatic core
            assert v["check_mid_force_balance"] < 1e-3, frame  # one half's push is the other's, reversed
            assert all(math.isfinite(v[name]) for name in COMPARED), (frame, v)


def test_the_two_frames_measure_the_same_inner_state(measured):
    print()
    for name in COMPARED:
        means, errors = {}, {}
        for frame, runs in measured.items():
            values = np.array([r.values[name] for r in runs])
            bars = np.array([r.values[f"{name}_stderr"] for r in runs])
            means[frame] = values.mean()
            # the error of a 3-seed mean: the seeds' scatter, or the runs' own bars if larger
            errors[frame] = max(values.std(ddof=1), math.sqrt(np.mean(bars ** 2))) / math.sqrt(values.size)
        both = math.hypot(errors["tray"], errors["lab"])
        print(f"{name}: tray {means['tray']:.3f} +/- {errors['tray']:.3f}, lab {means['lab']:.3f} +/- "
              f"{errors['lab']:.3f}")
        assert abs(means["tray"] - means["lab"]) < 3.0 * both, (name, means, errors)
