"""The demo scene end to end, as `make demo` runs it: plan, predict, run in LIGGGHTS, postprocess.

One demo run (891 grains, a = 0.39 mm, f = 28 Hz, about 40 s on one core) must come out with a
mu_eff, an error bar and the flag ok. Measured when this test was written: mu_eff = 0.697 +/- 0.007
(rolling friction 0.2 lifts it above tray_friction = 0.6; with 0.05 it was 0.566 +/- 0.005).
"""
from __future__ import annotations

import csv
import math

import pytest

from campaign.cli import main as campaign
from campaign.layout import CampaignLayout
from postprocess.cli import main as postprocess
from specs import write_spec

pytestmark = [pytest.mark.liggghts, pytest.mark.slow]


def test_demo_run_gives_mu_eff_with_an_error_bar(tmp_path):
    spec = write_spec(tmp_path, {"amplitude_mm": [0.39], "frequency_hz": [28], "section_mm2": [24]}, preset="demo")
    out = tmp_path / "demo"
    assert campaign(["plan", str(spec), "--out", str(out)]) == 0
    assert campaign(["predict", str(out)]) == 0
    assert campaign(["run", str(out)]) == 0
    assert postprocess([str(out)]) == 0
    layout = CampaignLayout(out)
    with layout.results_table.open(newline="") as handle:
        (row,) = list(csv.DictReader(handle))
    assert row["flag"] == "ok", row
    mu, err = float(row["mu_eff"]), float(row["mu_eff_stderr"])
    gamma = float(row["gamma"])
    assert 0 < err < 0.05 * mu, "an honest, finite error bar of a few percent"
    assert 0.45 < mu < 0.85 < gamma, "the DEM friction of this scene: near the tray's 0.6, below Gamma = 1.23"
    assert float(row["fit_r2"]) > 0.99
    predicted = float(next(csv.DictReader(layout.prediction.open()))["w3_slope_m3_s"])
    measured = float(row["w3_slope_m3_s"])
    # the continuum model at mu_d = 0.6 and the DEM slope agree within a factor of 2 (mu_eff = 0.70 > 0.6)
    assert 0.5 < measured / predicted < 1.5 and math.isfinite(measured)
