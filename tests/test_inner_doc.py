"""docs/results.md's numbers on the layer's inner state and the closure come from stored tables.

The demo point (a = 0.39 mm, f = 28 Hz, S = 24 mm2, seeds 0 and 1) costs about 26 CPU s a run, measured once
(docs/inner/demo-point.csv is its results/runs.csv at analysis version 7); the table of the page between
``<!-- inner:demo-point:start -->`` and ``...:end -->`` is made from it. Regenerate the table after replacing the CSV:
CAMPAIGN_REGEN_GOLDEN=1 .venv/bin/python -m pytest tests/test_inner_doc.py
The CPU overhead of the deck's inner block (docs/inner/overhead.csv) and the inner state's seed replicates
(docs/inner/replicates.csv, tests/test_replicates.py) are checked the same way.
"""
from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from physics.theory import slope_from_mu
from postprocess.inner_row import CLOSURE_COLUMNS, INNER_COLUMNS

DOCS = Path(__file__).resolve().parents[1] / "docs"
RESULTS = DOCS / "results.md"
DEMO = DOCS / "inner" / "demo-point.csv"
BLOCK = re.compile(r"(<!-- inner:demo-point:start -->\n)(?P<body>.*?)(<!-- inner:demo-point:end -->)", re.S)
REPLICATES = DOCS / "inner" / "replicates.csv"
REPLICATE_BLOCK = re.compile(r"(<!-- inner:replicates:start -->\n)(?P<body>.*?)(<!-- inner:replicates:end -->)", re.S)


def _pm(row: pd.Series, name: str, digits: int = 3) -> str:
    err = row.get(f"{name}_stderr", math.nan)
    return f"{row[name]:.{digits}f}" + (f" ± {err:.{digits}f}" if isinstance(err, float) and math.isfinite(err) else "")


def demo_table(table: pd.DataFrame) -> str:
    """The page's table of the demo point: one column per seed."""
    rows = table.sort_values("seed")
    lines = ["| quantity | " + " | ".join(f"seed {int(s)}" for s in rows["seed"]) + " |",
             "|---|" + "---|" * len(rows)]

    def line(label, cell):
        lines.append(f"| {label} | " + " | ".join(cell(r) for _, r in rows.iterrows()) + " |")

    line("μ_eff (the spreading)", lambda r: _pm(r, "mu_eff"))
    line("μ_b (the floor's friction)", lambda r: _pm(r, "basal_friction"))
    line("periods in the window", lambda r: f"{int(r['inner_periods'])}")
    line("K_core", lambda r: _pm(r, "stress_ratio_core"))
    line("K_core(φ), 24 bins: min–max", lambda r: f"{r['stress_ratio_phase_min']:.2f}–{r['stress_ratio_phase_max']:.2f}")
    line("K_mid", lambda r: _pm(r, "stress_ratio_mid"))
    line("K(z) at 0-1, 1-2, 2-3, 3-4 d", lambda r: " / ".join(f"{r[f'stress_ratio_z{j}']:.2f}" for j in (1, 2, 3, 4)))
    line("R", lambda r: _pm(r, "response_factor"))
    line("R_φ", lambda r: _pm(r, "response_factor_phase"))
    line("f̄ (mid-plane force / half's weight); ΔV (aω)",
         lambda r: f"{r['mid_plane_force_ratio']:.4f}; {r['half_spreading_velocity']:.4f}")
    line("top velocity: contact slip / rolling / shear",
         lambda r: " / ".join(f"{r[k]:.3f}" for k in ("slip_share_contact", "slip_share_rolling", "slip_share_shear")))
    line("floor friction at 0.25 aω: accelerating / decelerating",
         lambda r: f"{_pm(r, 'floor_friction_accelerating')} / {_pm(r, 'floor_friction_decelerating')}")
    line("loop area ∮ μ dV/(aω)", lambda r: _pm(r, "floor_friction_loop_area"))
    line("dW³/dt measured (mm³/s)", lambda r: f"{r['w3_slope_m3_s'] * 1e9:.0f} ± {r['w3_slope_stderr'] * 1e9:.0f}")
    line("dW³/dt of the slider at μ_b, isotropic (mm³/s)", lambda r: f"{r['closure_basal_slope_m3_s'] * 1e9:.0f}")
    line("the closure's R K_mid × that (mm³/s)",
         lambda r: f"{r['closure_slope_m3_s'] * 1e9:.0f} ± {r['closure_slope_stderr'] * 1e9:.0f}")
    line("μ predicted from μ_b", lambda r: _pm(r, "closure_mu"))
    line("gap = measured / slider at μ_b", lambda r: f"{r['closure_gap']:.3f}")
    line("leftover = measured / predicted", lambda r: _pm(r, "closure_leftover"))
    line("share of ln(gap): K / R / leftover", lambda r: " / ".join(
        f"{r[k]:.0%}" for k in ("closure_share_stress", "closure_share_response", "closure_share_leftover")))
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def demo() -> pd.DataFrame:
    return pd.read_csv(DEMO)


def test_the_page_shows_the_stored_demo_point(demo):
    text = RESULTS.read_text(encoding="utf-8")
    if os.environ.get("CAMPAIGN_REGEN_GOLDEN"):
        text = BLOCK.sub(lambda m: m.group(1) + demo_table(demo) + m.group(3), text)
        RESULTS.write_text(text, encoding="utf-8")
    body = BLOCK.search(text)
    assert body and body["body"] == demo_table(demo), "docs/results.md's demo-point table is not demo-point.csv's"


def test_the_stored_demo_point_is_a_whole_current_analysis(demo):
    assert set(INNER_COLUMNS) | set(CLOSURE_COLUMNS) <= set(demo.columns)
    assert (demo["inner_flag"] == "ok").all() and sorted(demo["seed"]) == [0, 1]
    assert np.allclose(demo["amplitude_m"], 0.39e-3) and np.allclose(demo["frequency_hz"], 28.0)
    for _, r in demo.iterrows():  # the chain: measured = K R leftover x the slider at mu_b
        basal = float(slope_from_mu(r["basal_friction"], r["section_m2"], r["frequency_hz"], r["amplitude_m"]))
        assert r["closure_basal_slope_m3_s"] == pytest.approx(basal, rel=1e-6)
        assert r["w3_slope_m3_s"] == pytest.approx(r["stress_ratio_mid"] * r["response_factor"] * r["closure_leftover"]
                                                   * basal, rel=1e-6)
        shares = r["closure_share_stress"] + r["closure_share_response"] + r["closure_share_leftover"]
        assert shares == pytest.approx(1.0, abs=1e-6)


def test_on_the_demo_point_the_closure_predicts_the_slope_within_its_error_and_says_what_it_leaves_out(demo):
    """The issue's criterion: the closure predicts the measured W^3 slope from mu_b within its stated error (2 of
    its errors), or says in a number what it leaves out: here both, the leftover 1.05-1.08."""
    text = " ".join(RESULTS.read_text(encoding="utf-8").split())
    for _, r in demo.iterrows():
        assert abs(r["closure_leftover"] - 1.0) <= 2.0 * r["closure_leftover_stderr"]
    left = demo["closure_leftover"]
    sigmas = (left - 1.0).abs() / demo["closure_leftover_stderr"]
    assert (f"the measured slope is {left.min():.2f}-{left.max():.2f} of the prediction "
            f"({sigmas.min():.1f}-{sigmas.max():.1f} of its error)") in text
    assert f"What the closure leaves out is that {round(100 * (left.min() - 1))}-{round(100 * (left.max() - 1))}% of the slope" in text
    share = demo["closure_share_leftover"]
    assert f"{round(100 * share.max())} to {round(100 * share.min())}% of ln(gap)".replace("-", "−") in text
    k, rr = demo["closure_share_stress"], demo["closure_share_response"]
    assert f"closes {round(100 * k.min())}-{round(100 * k.max())}% of the gap's logarithm" in text
    assert f"R ({rr.size and demo['response_factor'].min():.2f}-{demo['response_factor'].max():.2f}) " \
           f"{round(100 * rr.min())}-{round(100 * rr.max())}%" in text
    assert f"μ_pred {demo['closure_mu'].mean():.2f} against μ_eff {demo['mu_eff'].mean():.2f}" in text


OVERHEAD = DOCS / "inner" / "overhead.csv"
SCENE = DOCS / "scene.md"


def test_the_inner_blocks_cpu_overhead_in_docs_scene_md_is_the_stored_measurement():
    table = pd.read_csv(OVERHEAD)
    text = " ".join(SCENE.read_text(encoding="utf-8").split())
    side = table[table["method"] == "side_by_side"]
    extra = 100 * (side["cpu_block_s"] / side["cpu_plain_s"] - 1)
    assert f"costs {extra.min():.1f}-{extra.max():.1f}% of a demo run's CPU time ({extra.mean():.1f}% on average over " \
           f"{len(side)} pairs of seed 0 run side by side" in text
    per = table[table["method"] == "per_sample"]
    sample_ms = 1e3 * (per["cpu_block_s"] - per["cpu_plain_s"]) / per["samples"]
    step_ms = 1e3 * (per["cpu_plain_s"] - per["cpu_settle_s"]) / per["steps"]
    every = 178 // 2  # inner_every_steps of the demo (4272 steps a period / 48)
    share = 100 * sample_ms / (every * step_ms)
    assert (f"a sample costs {sample_ms.min():.2f}-{sample_ms.max():.2f} ms against {step_ms.min():.2f}-"
            f"{step_ms.max():.2f} ms a step, {share.min():.1f}-{share.max():.1f}% at the demo's one sample per {every} "
            f"steps") in text
    serial = table[table["method"] == "one_after_the_other"]
    apart = sorted(round(100 * (b / a - 1)) for a, b in zip(serial["cpu_plain_s"], serial["cpu_block_s"]))
    assert f"the same pairs differed by {apart[0]}% and {apart[1]}%" in text
    assert "basal.txt identical" in " ".join(serial["note"]) and "byte for byte the same with and without it" in text
    assert (side["samples"] == 17 * 48).all()  # 17 periods of shaking, 48 samples each


def replicate_table(table: pd.DataFrame) -> str:
    """The page's table of the replicate test: per quantity the mean, the sd between seeds, the rms bar and r."""
    from test_replicates import INNER_BARS
    lines = ["| quantity | mean | sd between seeds | rms bar | r = sd / rms |", "|---|---|---|---|---|"]
    for name in (*INNER_BARS, "mu_eff"):
        values, bars = table[name].to_numpy(float), table[f"{name}_stderr"].to_numpy(float)
        sd, rms = values.std(ddof=1), math.sqrt(float(np.mean(bars ** 2)))
        lines.append(f"| `{name}` | {values.mean():.4f} | {sd:.4f} | {rms:.4f} | {sd / rms:.2f} |")
    return "\n".join(lines) + "\n"


def test_the_page_shows_the_stored_replicates_and_they_pass_the_replicate_tests_bounds():
    table = pd.read_csv(REPLICATES)
    text = RESULTS.read_text(encoding="utf-8")
    if os.environ.get("CAMPAIGN_REGEN_GOLDEN"):
        text = REPLICATE_BLOCK.sub(lambda m: m.group(1) + replicate_table(table) + m.group(3), text)
        RESULTS.write_text(text, encoding="utf-8")
    body = REPLICATE_BLOCK.search(text)
    assert body and body["body"] == replicate_table(table), "docs/results.md's replicate table is not replicates.csv's"
    import test_replicates
    assert len(table) == test_replicates.REPLICATES and (table["inner_flag"] == "ok").all()
    assert np.allclose(table["planned_section_m2"], test_replicates.GRID["section_mm2"][0] * 1e-6)
    for name in test_replicates.INNER_BARS:
        r = table[name].std(ddof=1) / math.sqrt(float(np.mean(table[f"{name}_stderr"] ** 2)))
        assert 0.3 < r <= 1.5, (name, r)
    from postprocess.inner import RUN_SCATTER
    flat = " ".join(text.split())
    assert (f"{RUN_SCATTER['stress_ratio_core']:.0%} for K_core, {RUN_SCATTER['stress_ratio_mid']:.0%} for K_mid, "
            f"{RUN_SCATTER['response_factor']:.0%} for R") in flat


def test_the_run_to_run_terms_share_is_the_stored_one():
    """What the page says the jackknife alone gave on the replicates (the bars with the run-to-run term taken out)."""
    from postprocess.inner import RUN_SCATTER
    table = pd.read_csv(REPLICATES)
    text = " ".join(RESULTS.read_text(encoding="utf-8").split())

    def r_periods(name):
        alone = np.sqrt(table[f"{name}_stderr"] ** 2 - (RUN_SCATTER[name] * table[name]) ** 2)
        return table[name].std(ddof=1) / math.sqrt(float(np.mean(alone ** 2)))

    core, mid, response = (r_periods(n) for n in ("stress_ratio_core", "stress_ratio_mid", "response_factor"))
    assert f"gave r = {core:.2f} (K_core), {mid:.2f} (K_mid) and {response:.2f} (R)" in text
    import test_replicates
    others = [table[n].std(ddof=1) / math.sqrt(float(np.mean(table[f"{n}_stderr"] ** 2)))
              for n in test_replicates.INNER_BARS if n not in RUN_SCATTER and n != "closure_leftover"]
    assert f"(the jackknife alone: r {min(others):.2f}-{max(others):.2f})" in text
    left = table["closure_leftover"].std(ddof=1) / math.sqrt(float(np.mean(table["closure_leftover_stderr"] ** 2)))
    assert f"r = {left:.2f} with the jackknife of the product alone" in text
    demo = pd.read_csv(DEMO).sort_values("seed").iloc[0]
    alone = math.sqrt(demo["stress_ratio_mid_stderr"] ** 2 - (RUN_SCATTER["stress_ratio_mid"] * demo["stress_ratio_mid"]) ** 2)
    assert f"(K_mid ± {alone:.3f} becomes ± {demo['stress_ratio_mid_stderr']:.2f})" in text


def test_the_demo_points_prose_is_its_table(demo):
    text = " ".join(RESULTS.read_text(encoding="utf-8").split())

    def span(name, scale=1.0, digits=2, unit=""):
        values = demo[name] * scale
        low, high = f"{values.min():.{digits}f}", f"{values.max():.{digits}f}"
        return low + unit if low == high else f"{low}-{high}{unit}"

    assert f"K ({span('stress_ratio_mid')}) closes" in text and f"R ({span('response_factor')})" in text
    assert (f"of the top's velocity {span('slip_share_contact', 100, 0)}% is contact slip at the floor, "
            f"{span('slip_share_rolling', 100, 0)}% the rolling of the grains touching it, "
            f"{span('slip_share_shear', 100, 0)}% shear through the bulk") in text
    ratio = demo["floor_friction_accelerating"] / demo["floor_friction_decelerating"]
    assert (f"accelerating branch ({span('floor_friction_accelerating')} at 0.25 aω) is {ratio.min():.1f}-"
            f"{ratio.max():.1f} times its decelerating one ({span('floor_friction_decelerating')})") in text
    above = demo[["stress_ratio_z2", "stress_ratio_z3", "stress_ratio_z4"]].to_numpy()
    assert (f"a first grain layer at K = {span('stress_ratio_z1')} with {above.min():.2f}-{above.max():.2f} above "
            f"it") in text
    assert (demo["stress_ratio_core"] - demo["stress_ratio_mid"]).abs().max() < 0.03
    assert "agrees with K_mid within 0.03 at the demo point" in text


def test_run_json_md_names_the_inner_files_columns_as_the_deck_writes_them_and_their_size():
    from postprocess.inner_series import DEPTH_COLUMNS, INNER_COLUMNS
    text = " ".join((DOCS / "run-json.md").read_text(encoding="utf-8").split())
    deck = (DOCS.parent / "tests" / "golden" / "decks" / "tray.liggghts").read_text()
    title = re.search(r'^fix inner all ave/time .* title2 "# ([^"]+)"$', deck, re.M)
    assert title and tuple(title.group(1).split()) == INNER_COLUMNS
    spatial = re.search(r"^fix inner_depth all ave/spatial \d+ \d+ \d+ z lower \S+ (.+?) norm all", deck, re.M)
    assert spatial and tuple(spatial.group(1).split()) == DEPTH_COLUMNS
    assert f"`{' '.join(INNER_COLUMNS)}`" in text and f"`Bin Coord Ncount {' '.join(DEPTH_COLUMNS)}`" in text
    sizes = pd.read_csv(OVERHEAD).dropna(subset=["inner_bytes"]).iloc[0]
    assert (f"A demo run writes about {sizes['inner_bytes'] / 1e6:.1f} MB of `inner.txt` and "
            f"{sizes['inner_depth_bytes'] / 1e6:.1f} MB of `inner_depth.txt`") in text
