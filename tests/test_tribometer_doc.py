"""docs/dem-vs-paper.md's tribometer section and docs/fidelity.md's tribometer rows must not drift from the stored
studies.

The studies are the specs of ``docs/tribometer/*.toml``, run on the real binary, postprocessed and stored as study
tables (``docs/tribometer/<spec>.csv``, :func:`studies.tables.write_study_table`; the droplet's local windows as
``droplet-demo-windows.csv``, a copy of that campaign's ``results/law_windows.csv``). The pages' tables between
``<!-- tribometer:<name>:start -->`` and ``...:end -->`` are made from them by :mod:`studies.tables`, the figure
``docs/tribometer/mu-h.png`` is drawn from them, and every number the prose quotes is recomputed here from them, with
the claim it supports. Regenerate the tables and the figure after replacing a CSV:
CAMPAIGN_REGEN_GOLDEN=1 .venv/bin/python -m pytest tests/test_tribometer_doc.py
"""
from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from campaign.planning.spec import load_spec
from physics.frictionlaws import MU_0, N_GRAINS
from physics.tribometer import droplet_mu_with_stress_ratio
from studies.tables import (cost_markdown, draw_study_figure, height_trend, locality, locality_markdown, point_cost,
                            point_summary, points_markdown, read_study_tables, tribometer_at)

DOCS = Path(__file__).resolve().parents[1] / "docs"
PAGE = DOCS / "dem-vs-paper.md"
FIDELITY = DOCS / "fidelity.md"
STUDIES = DOCS / "tribometer"
SPECS = ["locality", "shapes-tribometer", "shapes-tribometer-clump4", "droplet-demo", "shapes-droplet"]
WINDOWS = STUDIES / "droplet-demo-windows.csv"
FIGURE = STUDIES / "mu-h"
NOTE = ("a = 0.39 mm, f = 28 Hz; tribometer: demo preset, 10 d x 3 d, tilt 0.05, 40 periods; droplets (open markers): "
        "demo preset S = 24 mm2 (its windows: circles), smoke box S = 10 mm2 with spheres and 2-clumps; "
        "docs/tribometer/*.csv")
BLOCK = re.compile(r"(<!-- tribometer:(?P<name>[\w-]+):start -->\n)(?P<body>.*?)(<!-- tribometer:(?P=name):end -->)",
                   re.S)
REGEN = bool(os.environ.get("CAMPAIGN_REGEN_GOLDEN"))


def _present() -> list[Path]:
    return [STUDIES / f"{name}.csv" for name in SPECS if (STUDIES / f"{name}.csv").is_file()]


@pytest.fixture(scope="module")
def points() -> pd.DataFrame:
    return point_summary(read_study_tables(_present()))


def _point(points: pd.DataFrame, scene: str, shape: str, height_d: float) -> pd.Series:
    part = points[(points["scene"] == scene) & (points["grain_shape"] == shape)
                  & np.isclose(points["layer_height_d"], height_d, rtol=1e-3)]
    assert len(part) == 1, (scene, shape, height_d, len(part))
    return part.iloc[0]


def _droplet_demo(points: pd.DataFrame) -> pd.Series:
    return _point(points, "droplet", "sphere", 5.0)  # S = 24 mm2 over the 16 mm box, 5 d before release


def _demo_locality(points: pd.DataFrame) -> pd.Series:
    """The demo droplet's row of :func:`studies.tables.locality`."""
    table = locality(points)
    (index,) = np.flatnonzero(np.isclose(table["height_d"], _droplet_demo(points)["height_d"]))
    return table.iloc[index]


def _blocks(points: pd.DataFrame) -> dict[str, str]:
    trib = points[points["scene"] == "tribometer"]
    return {"points": points_markdown(points),
            "locality": locality_markdown(locality(points)),
            "cost": cost_markdown(pd.concat([trib[trib["grain_shape"] == "sphere"].sort_values("layer_height_d"),
                                             _droplet_demo(points).to_frame().T]), _droplet_demo(points))}


def _text(path: Path, points: pd.DataFrame) -> str:
    text = path.read_text(encoding="utf-8")
    if REGEN:
        made = _blocks(points)
        text = BLOCK.sub(lambda m: m.group(1) + made[m["name"]] + m.group(4), text)
        path.write_text(text, encoding="utf-8")
    return text


def _flat(path: Path, points: pd.DataFrame) -> str:
    return " ".join(_text(path, points).split())


def test_every_study_spec_has_its_stored_table_and_the_table_is_its_runs():
    for name in SPECS:
        table = pd.read_csv(STUDIES / f"{name}.csv")
        runs = list(load_spec(STUDIES / f"{name}.toml").grid_runs())
        assert len(table) == len(runs), name
        assert sorted(table["seed"]) == sorted(r["seed"] for r in runs), name
        assert set(table["scene"]) == {r["scene"] for r in runs} and set(table["grain_shape"]) == {
            r["grain_shape"] for r in runs}, name
        assert table["cpu_s"].gt(0).all() and table["flag"].notna().all(), name


def test_the_tables_of_the_pages_are_made_from_the_stored_studies(points):
    made = _blocks(points)
    for path, names in ((PAGE, {"points", "locality"}), (FIDELITY, {"cost"})):
        blocks = {m["name"]: m["body"] for m in BLOCK.finditer(_text(path, points))}
        assert set(blocks) == names, path
        for name in names:
            assert blocks[name] == made[name], f"{path.name}'s table {name} is not the stored studies'"


def test_the_figure_is_drawn_from_the_stored_studies(points):
    if REGEN:
        draw_study_figure(_present(), FIGURE, NOTE, [WINDOWS])
    assert FIGURE.with_suffix(".png").stat().st_size > 20_000
    assert "tribometer/mu-h.png" in PAGE.read_text(encoding="utf-8")


def test_the_page_gives_what_the_studies_cost(points):
    table = read_study_tables(_present())
    assert f"The {len(table)} runs took {table['cpu_s'].sum() / 60:.1f} CPU-minutes" in _flat(PAGE, points)


def test_the_paper_s_constants_are_the_pages(points):
    text = _flat(PAGE, points)
    assert f"μ₀ = {MU_0:g}" in text and f"N = {N_GRAINS:g}" in text


# --- the findings of docs/dem-vs-paper.md, each recomputed from the stored studies ---------------------------------

#: The stress ratio K = sigma_xx / sigma_zz measured in the demo droplet's core before the tribometer (the floor's force
#: on a half layer against the overburden's moment, and compute stress/atom over depth; main eb3bef2), the range the
#: page quotes.
MEASURED_K = (0.47, 0.56)


def _spheres(points: pd.DataFrame) -> pd.DataFrame:
    return points[(points["scene"] == "tribometer") & (points["grain_shape"] == "sphere")].sort_values("height_d")


def test_the_tribometer_does_not_follow_the_paper_s_rise_with_h(points):
    text = _flat(PAGE, points)
    spheres = _spheres(points)
    assert list(spheres["layer_height_d"]) == [3.0, 6.0, 8.0, 12.0] and (spheres["n"] == 4).all()
    quoted = [f"{p.mu_mean:.3f} ± {p.mu_error:.3f} at {p.height_d:.1f} d" for p in spheres.itertuples()]
    assert "μ = " + ", ".join(quoted[:-1]) + " and " + quoted[-1] in text
    trend = height_trend(points, "sphere")
    assert f"rises by {trend.slope_per_d:.4f} ± {trend.slope_stderr:.4f} per d" in text
    assert abs(trend.slope_per_d) < 2 * trend.slope_stderr  # "not resolved"
    assert f"({trend.slope_per_d / trend.slope_stderr:.1f} standard errors)" in text
    low, high = spheres.iloc[0], spheres.iloc[-1]
    assert f"μ∞ = μ_P(I) = {trend.paper_mu_inf:.3f}" in text
    assert f"from {trend.paper_mu_low:.3f} at {low.height_d:.1f} d to {trend.paper_mu_high:.3f} at " \
           f"{high.height_d:.1f} d, by {trend.paper_mu_high - trend.paper_mu_low:.3f}" in text
    rise, rise_error = high.mu_mean - low.mu_mean, math.hypot(high.mu_error, low.mu_error)
    paper_rise = trend.paper_mu_high - trend.paper_mu_low
    shortfall = (paper_rise - rise) / rise_error
    assert f"by {rise:.3f} ± {rise_error:.3f}, {shortfall:.1f} standard errors short of it" in text
    assert shortfall > 3  # the paper's rise is excluded
    gap = low.mu_mean - trend.paper_mu_low
    assert f"is {gap:.3f} below the tribometer ({gap / low.mu_error:.1f} standard errors)" in text and gap > 3 * \
        low.mu_error
    assert f"they agree ({trend.paper_mu_high:.3f} against {high.mu_mean:.3f} ± {high.mu_error:.3f})" in text
    assert abs(trend.paper_mu_high - high.mu_mean) < 2 * high.mu_error


def test_the_paper_s_mu_0_does_not_fit_the_tribometer(points):
    text = _flat(PAGE, points)
    trend = height_trend(points, "sphere")
    assert f"μ∞ free fits the tribometer's spheres with μ∞ = {trend.eq9_mu_inf:.3f} and residuals of " \
           f"{trend.eq9_rms_pull:.2f} errors rms" in text
    assert trend.eq9_rms_pull > 1.5 and trend.line_chi2_dof < 1.5  # a flat line fits, the paper's law does not


def test_mu_is_not_the_floor_s_friction(points):
    text = _flat(PAGE, points)
    spheres = _spheres(points)
    low, high = spheres["basal_friction"].min(), spheres["basal_friction"].max()
    assert f"{low:.3f}–{high:.3f} in every tribometer point, below its drift's μ " \
           f"({spheres['mu_mean'].min():.3f}–{spheres['mu_mean'].max():.3f}) by 0.14 or more" in text
    assert (spheres["mu_mean"] - spheres["basal_friction"]).min() >= 0.14


def test_the_seeds_scatter_more_than_the_tribometer_s_bars(points):
    from scipy import stats
    text = _flat(PAGE, points)
    spheres = _spheres(points)
    chi2 = float(((spheres["n"] - 1) * spheres["mu_sd"] ** 2 / spheres["bar_rms"] ** 2).sum())
    dof = int((spheres["n"] - 1).sum())
    ratio, p = math.sqrt(chi2 / dof), float(stats.chi2.sf(chi2, dof))
    assert f"over the {int(spheres['n'].sum())} sphere runs the pooled ratio of the seeds' sd to the rms bar is " \
           f"{ratio:.2f} ({dof} degrees of freedom; honest bars would give that or more with probability {p:.3f})" in text
    assert ratio > 1.3 and p < 0.05


def test_locality_fails_by_the_droplet_s_margin(points):
    text = _flat(PAGE, points)
    row = _demo_locality(points)
    droplet = _droplet_demo(points)
    assert f"μ_eff is {droplet.mu_mean:.3f} ± {droplet.mu_error:.3f} at its mean height over the fitted frames, " \
           f"{droplet.height_d:.2f} d" in text
    assert f"is {row.tribometer_mu:.3f} ± {row.tribometer_error:.3f}. The droplet reads {row.difference:.3f} ± " \
           f"{row.difference_error:.3f} higher, {row.sigmas:.1f} standard errors" in text
    assert row.sigmas > 3 and f"by {100 * row.difference / row.tribometer_mu:.0f}%" in text
    windows = pd.read_csv(WINDOWS)
    above = [w.mu - tribometer_at(points, "sphere", w.height_d)[0] for w in windows.itertuples()]
    assert f"Its {len(windows)} windows (local μ at {windows['height_d'].min():.2f}–{windows['height_d'].max():.2f} d) " \
           f"all read {math.floor(min(above) * 100) / 100:.2f} or more above the tribometer" in text
    slope, error = _windows_slope(windows)
    assert f"(a weighted line: {slope:.3f} ± {error:.3f} per d)" in text.replace("−", "-") and abs(slope) < 2 * error


def _windows_slope(windows: pd.DataFrame) -> tuple[float, float]:
    w = 1.0 / windows["mu_stderr"].to_numpy(float) ** 2
    design = np.column_stack([np.ones(len(windows)), windows["height_d"].to_numpy(float)])
    covariance = np.linalg.inv(design.T @ (design * w[:, None]))
    slope = (covariance @ (design.T @ (w * windows["mu"].to_numpy(float))))[1]
    return float(slope), float(math.sqrt(covariance[1, 1]))


def test_the_stress_ratio_has_the_difference_s_sign_and_more_than_its_size(points):
    text = _flat(PAGE, points)
    row = _demo_locality(points)
    gamma = float(_droplet_demo(points)["gamma"])
    assert f"From the tribometer's {row.tribometer_mu:.3f}, the droplet's μ_eff needs K = {row.stress_ratio:.2f}" in text
    read = [droplet_mu_with_stress_ratio(row.tribometer_mu, gamma, k) for k in reversed(MEASURED_K)]
    assert f"({MEASURED_K[0]:.2f}–{MEASURED_K[1]:.2f}:" in text
    assert f"would read μ_eff {read[0]:.2f}–{read[1]:.2f}, {read[0] - row.droplet_mu:.2f}–" \
           f"{read[1] - row.droplet_mu:.2f} above the droplet's {row.droplet_mu:.3f}" in text
    # K < 1 raises mu_eff, as measured; the K it takes is nearer 1 than the measured: that K over-explains the difference
    assert 0 < row.stress_ratio < 1 and row.stress_ratio > MEASURED_K[1] and read[0] > row.droplet_mu


def test_the_droplet_s_windows_do_not_rise_as_the_paper_s_law(points):
    text = _flat(PAGE, points)
    windows = pd.read_csv(WINDOWS)
    trend = height_trend(points, "sphere")
    mean_h = float(windows["height_d"].mean())
    paper_slope = (trend.paper_mu_inf - MU_0) / N_GRAINS * math.exp(-mean_h / N_GRAINS)
    slope, error = _windows_slope(windows)
    assert f"({windows['height_d'].min():.1f}–{windows['height_d'].max():.1f} d) the paper's Eq. (9) at μ_P(I) " \
           f"rises by {paper_slope:.3f} per d; the windows' line is {(paper_slope - slope) / error:.1f} standard " \
           f"errors below that" in text
    assert (paper_slope - slope) / error > 3


def test_fidelity_md_gives_the_tribometer_s_cost_per_mu_point_against_the_droplet_s(points):
    text = _flat(FIDELITY, points)
    spheres = _spheres(points).set_index("layer_height_d")
    droplet = _droplet_demo(points)
    cost = {h: point_cost(p) for h, p in spheres.iterrows()}
    base = point_cost(droplet)
    cheaper = [h for h, p in spheres.iterrows() if p.cpu_s < droplet.cpu_s]
    assert cheaper == [3.0, 6.0, 8.0]  # "cheaper per run up to 8 d"
    assert f"cheaper scene up to 8 d ({spheres.loc[3.0, 'cpu_s']:.3g} CPU s at 3 d and {spheres.loc[6.0, 'cpu_s']:.3g} " \
           f"at 6 d, against the droplet's {droplet.cpu_s:.3g})" in text
    scatter = spheres.loc[6.0, "mu_sd"] / droplet.mu_sd
    assert f"scatter {scatter:.1f} times as much (sd {spheres.loc[6.0, 'mu_sd']:.3f} at 6 d against " \
           f"{droplet.mu_sd:.3f})" in text
    assert f"takes {cost[6.0]['seeds']} seeds at 6 d and {base['seeds']} of the droplet: " \
           f"{cost[6.0]['cpu_s_point']:.3g} CPU s against {base['cpu_s_point']:.3g}, " \
           f"{cost[6.0]['cpu_s_point'] / base['cpu_s_point']:.2f} times the droplet's " \
           f"({cost[3.0]['cpu_s_point'] / base['cpu_s_point']:.2f} times at 3 d, " \
           f"{cost[12.0]['cpu_s_point'] / base['cpu_s_point']:.2f} at 12 d)" in text
    assert all(c["cpu_s_point"] > base["cpu_s_point"] for c in cost.values())  # "not the cheaper way to a mu"
    assert f"(10 d × 3 d: {spheres['n_grains'].min():.0f}–{spheres['n_grains'].max():.0f} grains)" in text
    windows = pd.read_csv(WINDOWS)
    assert f"({windows['height_d'].min():.1f}–{windows['height_d'].max():.1f} d here)" in text
    row = _demo_locality(points)
    assert f"the two differ by {100 * row.difference / row.tribometer_mu:.0f}%" in text
    n = int(spheres.loc[6.0, "n"])
    relative = 1 / math.sqrt(2 * (n - 1))  # the sample sd's relative uncertainty
    assert f"With {n} seeds a point's sd is itself uncertain by about {round(100 * relative, -1):.0f}%" in text
    assert f"the seeds it needs by a factor of about {round((1 + relative) ** 2):.0f}" in text


def test_seeds_for_a_tolerance_is_two_standard_errors_within_it():
    from studies.tables import seeds_for_tolerance
    assert seeds_for_tolerance(0.56, 0.038) == 8  # (2 0.038 / 0.028)^2 = 7.37
    assert seeds_for_tolerance(0.67, 0.0085) == 1
    sd = 0.05 * 0.6 / 2 * math.sqrt(3)  # exactly 3 seeds
    assert seeds_for_tolerance(0.6, sd * (1 - 1e-9)) == 3 and seeds_for_tolerance(0.6, sd * 1.01) == 4
    with pytest.raises(ValueError, match=r"sd = nan.*at least 2 seeds"):
        seeds_for_tolerance(0.6, math.nan)


def test_the_page_describes_the_specs_that_were_run(points):
    text = _flat(PAGE, points)
    (tribometer, *_), (droplet, *_), (smoke, *_) = (list(load_spec(STUDIES / f"{n}.toml").grid_runs()) for n in
                                                   ("locality", "droplet-demo", "shapes-droplet"))
    assert (tribometer["amplitude_mm"], tribometer["frequency_hz"]) == (0.39, 28.0) and "a = 0.39 mm, f = 28 Hz" in text
    assert f"(Γ = {float(_droplet_demo(points)['gamma']):.2f})" in text
    assert (f"d = {tribometer['grain_diameter_um']:g} µm, {tribometer['size_bins']} sizes, E = "
            f"{tribometer['youngs_modulus_pa']:.0e} Pa".replace("e+06", "e6")) in text
    assert (f"friction {tribometer['grain_friction']:g} grain–grain and {tribometer['tray_friction']:g} on the floor, "
            f"rolling friction {tribometer['rolling_friction']:g}") in text
    assert (f"a box {tribometer['tribometer_length_d']:g} d × {tribometer['slice_width_d']:g} d, tilt "
            f"{tribometer['tilt']:g}, settled {tribometer['tribometer_settle_periods']} periods and shaken "
            f"{tribometer['tribometer_shake_periods']}") in text
    heights = sorted({r["layer_height_d"] for r in load_spec(STUDIES / "locality.toml").grid_runs()})
    assert "H = " + ", ".join(f"{h:g}" for h in heights[:-1]) + f" and {heights[-1]:g} d, 4 seeds a height" in text
    assert (f"S = {droplet['section_mm2']:g} mm² released from a {droplet['box_width_mm']:g} mm box, "
            f"{droplet['section_mm2'] / droplet['box_width_mm'] / droplet['grain_diameter_um'] * 1e3:g} d high") in text
    assert (f"S = {smoke['section_mm2']:g} mm² from an {smoke['box_width_mm']:g} mm box, {smoke['size_bins']} sizes, "
            f"{smoke['shake_s']:g} s of shaking") in text


# --- grain shape ------------------------------------------------------------------------------------------------------

def _tribometer_clumps(points: pd.DataFrame) -> pd.DataFrame:
    part = points[(points["scene"] == "tribometer") & (points["grain_shape"] != "sphere")]
    return part.sort_values(["grain_shape", "layer_height_d"])


def _clump_quote(p: pd.Series) -> str:
    return f"{p.mu_mean:.3f} ± {p.mu_error:.3f} at {p.layer_height_d:g} d"


def _clump_error(p: pd.Series) -> float:
    """A clump point's error of the mean, conservatively: its seeds' sd (1 degree of freedom for 2 seeds) or its runs'
    rms bar read :data:`BAR_FACTOR` times larger, whichever is larger, over sqrt(n)."""
    sd = p.mu_sd if p.n > 1 else 0.0
    return max(sd, BAR_FACTOR * p.bar_rms) / math.sqrt(p.n)


def test_clumps_do_not_move_the_tribometer_s_mu(points):
    text = _flat(PAGE, points)
    clumps = _tribometer_clumps(points)
    assert set(clumps["grain_shape"]) == {"clump2", "clump4"} and set(clumps["layer_height_d"]) == {3.0, 12.0}
    for shape, words in (("clump2", "2-clumps read"), ("clump4", "4-clumps")):
        part = clumps[clumps["grain_shape"] == shape]
        assert f"{words} " + " and ".join(_clump_quote(p) for _, p in part.iterrows()) in text, shape
    gaps = []
    for _, c in clumps.iterrows():
        s = _point(points, "tribometer", "sphere", c.layer_height_d)
        gaps.append((c.mu_mean - s.mu_mean) / math.hypot(_clump_error(c), s.mu_error))
    assert max(map(abs, gaps)) < 2  # every clump point within 2 standard errors of the spheres' at its H
    assert f"every clump point is within {max(map(abs, gaps)):.1f} standard errors of the spheres' at its H" in text


def test_clumps_do_not_rise_with_h(points):
    text = _flat(PAGE, points)
    clumps = _tribometer_clumps(points)
    for shape in ("clump2", "clump4"):
        part = clumps[clumps["grain_shape"] == shape].set_index("layer_height_d")
        low, high = part.loc[3.0], part.loc[12.0]
        change = high.mu_mean - low.mu_mean
        error = math.hypot(_clump_error(low), _clump_error(high))
        trend = height_trend(points, shape)
        paper_rise = trend.paper_mu_high - trend.paper_mu_low
        assert f"the {shape[-1]}-clumps change by {change:+.3f} ± {error:.3f}".replace("+", "+") in text.replace(
            "−", "-"), shape
        assert change < 2 * error and (paper_rise - change) / error > 3, shape  # no rise; the paper's excluded
        assert f"{shape[-1]}-clumps' heights, {(paper_rise - change) / error:.0f} standard errors" in text, shape
    c2 = clumps[clumps["grain_shape"] == "clump2"].set_index("layer_height_d")
    seeds_error = math.hypot(c2.loc[3.0, "mu_error"], c2.loc[12.0, "mu_error"])
    assert (c2["n"] == 2).all() and f"± {seeds_error:.3f} by their two seeds' scatter" in text
    trend = height_trend(points, "clump2")
    assert f"Eq. (9) rises by {trend.paper_mu_high - trend.paper_mu_low:.3f} between the 2-clumps' heights" in text


#: A single run's bar read this many times larger (the seeds' sd over the rms bar, pooled over the 16 sphere runs:
#: test_the_seeds_scatter_more_than_the_tribometer_s_bars)
BAR_FACTOR = 1.5


def test_clumps_raise_the_floor_s_friction_and_not_the_layer_s_mu(points):
    text = _flat(PAGE, points)
    clumps, spheres = _tribometer_clumps(points), _spheres(points)
    assert f"μ_b {clumps['basal_friction'].min():.3f}–{clumps['basal_friction'].max():.3f} under clumps against " \
           f"{spheres['basal_friction'].min():.3f}–{spheres['basal_friction'].max():.3f} under spheres" in text
    rise = [c.basal_friction - _point(points, "tribometer", "sphere", c.layer_height_d).basal_friction
            for _, c in clumps.iterrows()]
    assert min(rise) > 0.05 and f"higher by {min(rise):.2f} to {max(rise):.2f} at the same H" in text
    assert (clumps["basal_friction"] < 0.6).all()  # "toward the contact's 0.6" (tray_friction)


def test_clumps_raise_the_droplet_s_mu_eff_and_locality_fails_further(points):
    text = _flat(PAGE, points)
    sphere, clump = (_point(points, "droplet", shape, 10.0 / 8.0 / 0.3) for shape in ("sphere", "clump2"))
    assert f"spheres read μ_eff = {sphere.mu_mean:.3f} ± {sphere.mu_error:.3f} ({sphere['flags'].split(':')[0]}) and " \
           f"2-clumps {clump.mu_mean:.3f} ± {clump.mu_error:.3f}" in text
    table = locality(points).set_index("grain_shape")
    row = table.loc["clump2"]
    assert f"{row.difference:.3f} ± {row.difference_error:.3f} ({100 * row.difference / row.tribometer_mu:.0f}%) above " \
           f"the tribometer's 2-clumps" in text and row.sigmas > 3
    ks = locality(points).sort_values("stress_ratio")["stress_ratio"]
    assert f"K = {ks.min():.2f}–{ks.max():.2f} over the three droplets" in text and ks.max() - ks.min() > 0.1
    assert _demo_locality(points).stress_ratio > MEASURED_K[1] and row.stress_ratio < MEASURED_K[0]
    gap = clump.mu_mean - sphere.mu_mean
    assert f"{gap:.3f} higher than its spheres" in text and abs(gap) < 2 * math.hypot(clump.mu_error, sphere.mu_error)
    smoke_sphere = locality(points)
    smoke_sphere = smoke_sphere[(smoke_sphere["grain_shape"] == "sphere")
                                & ~np.isclose(smoke_sphere["height_d"], _droplet_demo(points)["height_d"])].iloc[0]
    assert MEASURED_K[0] <= smoke_sphere.stress_ratio <= MEASURED_K[1]
    assert f"the smoke spheres' {smoke_sphere.stress_ratio:.2f} is inside the measured range" in text
    assert f"(the two smoke droplets below need K = {row.stress_ratio:.2f} and {smoke_sphere.stress_ratio:.2f})" in text


def test_what_clumps_cost(points):
    text = _flat(PAGE, points)
    for _, c in _tribometer_clumps(points).iterrows():
        s = _point(points, "tribometer", "sphere", c.layer_height_d)
        assert f"{c.cpu_s / s.cpu_s:.1f} times at {c.layer_height_d:g} d" in text, (c.grain_shape, c.layer_height_d)
    sphere, clump = (_point(points, "droplet", shape, 10.0 / 8.0 / 0.3) for shape in ("sphere", "clump2"))
    assert f"a 2-clump droplet {clump.cpu_s / sphere.cpu_s:.1f} times a sphere one ({clump.cpu_s:.3g} against " \
           f"{sphere.cpu_s:.3g} CPU s)" in text
