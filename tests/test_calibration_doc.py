"""docs/calibration.md against the code and its stored tables: the options, the constants, the files, the sampler
comparison and every sentence drawn from it, the choice and how it is declared, the costs, the zero-cost rung's
result, and what is not yet done. Each test fails when the page's claim stops being true: fix the page (or the code).

The comparison is measured by ``make calibration-samplers`` (GrainLearning in its own venv) into
``docs/calibration/samplers.csv``; the DEM smoke calibration's batches are tests/test_calibrate_dem.py's, stored as
``docs/calibration/dem-smoke-batches.csv``. The two generated blocks of the page (the table between
``<!-- samplers:start -->`` and ``<!-- samplers:end -->``, the line between ``<!-- dem-smoke -->`` and
``<!-- /dem-smoke -->``) are made from them; after replacing a CSV regenerate them with
CAMPAIGN_REGEN_GOLDEN=1 .venv/bin/python -m pytest tests/test_calibration_doc.py
and read what the other tests then say of the prose.

The tribometer calibrations (bench/calibration/tribometer.py) are stored in ``docs/calibration/tribometer-synthetic/``
and ``docs/calibration/tribometer-paper/``, one run of tests/test_calibrate_tribometer.py in
``docs/calibration/tribometer-small/``; the page's blocks ``<!-- tribo-target -->``, ``<!-- tribo-synthetic -->``,
``<!-- tribo-small -->`` and ``<!-- tribo-paper -->`` are made from them the same way.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import re
import sys
import time
import tomllib
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "calibration.md"
TABLE = ROOT / "docs" / "calibration" / "samplers.csv"
DEM_SMOKE = ROOT / "docs" / "calibration" / "dem-smoke-batches.csv"
BLOCK = re.compile(r"(<!-- samplers:start -->\n)(?P<body>.*?)(<!-- samplers:end -->)", re.S)
SMOKE = re.compile(r"(<!-- dem-smoke -->)(?P<body>.*?)(<!-- /dem-smoke -->)", re.S)
#: the tribometer calibrations' stored tables (bench/calibration/tribometer.py) and the page's blocks made from them
TRIBO = {name: ROOT / "docs" / "calibration" / f"tribometer-{name}" for name in ("synthetic", "paper")}
TRIBO_BLOCKS = {name: re.compile(rf"(<!-- {name} -->\n?)(?P<body>.*?)(<!-- /{name} -->)", re.S)
                for name in ("tribo-target", "tribo-synthetic", "tribo-small", "tribo-paper")}
SMALL = ROOT / "docs" / "calibration" / "tribometer-small"
REGEN = bool(os.environ.get("CAMPAIGN_REGEN_GOLDEN"))


def _compare():
    sys.path.insert(0, str(ROOT / "bench" / "calibration"))
    spec = importlib.util.spec_from_file_location("calibration_compare", ROOT / "bench" / "calibration" / "compare.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def compare():
    return _compare()


@pytest.fixture(scope="module")
def table() -> pd.DataFrame:
    return pd.read_csv(TABLE)


def page() -> str:
    """The page with its lines joined: a claim may break across lines."""
    return " ".join(PAGE.read_text(encoding="utf-8").split())


def section(heading: str) -> str:
    text = page()
    start = text.index(heading)
    end = text.find(" ## ", start + len(heading))
    return text[start:end if end > 0 else None]


def says(text: str, *claims: str) -> None:
    for claim in claims:
        assert " ".join(claim.split()) in text, f"docs/calibration.md no longer says: {claim!r}"


def smoke_line(batches: pd.DataFrame) -> str:
    """The DEM smoke calibration's costs in words, from its batches.csv."""
    per_batch = " and ".join(f"{h * 3600:.0f}" for h in batches["core_hours"])
    return (f"{len(batches)} batches, {int(batches['runs'].sum())} runs ({int(batches['new_runs'].sum())} run here), "
            f"{batches['cumulative_core_hours'].iloc[-1] * 3600:.0f} core-seconds in all ({per_batch} per batch), "
            f"about {batches['cumulative_core_hours'].iloc[-1] * 3600 / batches['runs'].sum():.0f} core-seconds a run")


def _bench():
    spec = importlib.util.spec_from_file_location("calibration_tribometer", ROOT / "bench" / "calibration" /
                                                  "tribometer.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _stored(name: str) -> dict:
    folder = TRIBO[name]
    return {"posterior": json.loads((folder / "posterior.json").read_text()),
            "summary": json.loads((folder / "summary.json").read_text()),
            "target": json.loads((folder / "target.json").read_text()),
            "batches": pd.read_csv(folder / "batches.csv"),
            "evaluations": pd.read_csv(folder / "evaluations.csv", keep_default_na=False),
            "run_cpu": pd.read_csv(folder / "run-cpu.csv")}


def target_table(runs: pd.DataFrame, grain_diameter_m: float = 300e-6) -> str:
    """The synthetic target's runs per height: the seeds' mean, sd and error of the mean, a run's bar and CPU."""
    lines = ["| H (d) | seeds | μ, seeds' mean | error of the mean | seeds' sd | a run's bar (rms) | CPU s a run |",
             "|---|---|---|---|---|---|---|"]
    for height, group in runs.groupby("layer_height_m"):
        mu = group["mu_eff"].astype(float)
        lines.append(f"| {height / grain_diameter_m:.3g} | {len(group)} | {mu.mean():.3f} | "
                     f"{mu.std(ddof=1) / math.sqrt(len(mu)):.3f} | {mu.std(ddof=1):.3f} | "
                     f"{math.sqrt((group['mu_eff_stderr'] ** 2).mean()):.3f} | {group['cpu_s'].mean():.1f} |")
    return "\n".join(lines) + "\n"


def cost_words(batches: pd.DataFrame, run_cpu: pd.DataFrame) -> str:
    """A calibration's cost: its batches.csv (the ledger's booking) and its run folders' CPU (state.json)."""
    per_batch = ", ".join(f"{h * 3600:.0f}" for h in batches["core_hours"])
    booked = batches["cumulative_core_hours"].iloc[-1] * 3600
    spent = float(run_cpu["cpu_s"].sum())
    text = (f"{len(batches)} batches ({', '.join(batches['kind'])}), {int(batches['runs'].sum())} runs "
            f"({int(batches['failed_runs'].sum())} failed), {spent:.0f} CPU seconds in all ({spent / 3600:.3f} "
            f"core-hours), about {spent / len(run_cpu):.1f} a run")
    if abs(spent - booked) > 1:
        text += (f"; batches.csv books {booked:.0f} ({per_batch} per batch): "
                 f"{int(batches['reused_runs'].sum())} runs of a batch resumed after a kill booked at 0, the bug "
                 f"79d474d fixes")
    else:
        text += f" ({per_batch} per batch)"
    return text


def posterior_words(posterior: dict, truth: dict | None = None) -> str:
    words = []
    for i, name in enumerate(posterior["names"]):
        low, _, high = posterior["quantiles_2sigma"][name]
        text = (f"{name} = {posterior['mean'][i]:.3f} ± {posterior['sd'][i]:.3f} (2σ {low:.3f}–{high:.3f}"
                f"{'' if posterior['identified'][i] else ', not identified'})")
        if truth is not None:
            inside = low <= truth[name] <= high
            text += f", truth {truth[name]:g}: {'inside' if inside else 'OUTSIDE'} the stated 2σ"
        words.append(text)
    corr = posterior["correlation"][0][1] if len(posterior["names"]) > 1 else math.nan
    return "; ".join(words) + (f"; correlation {corr:+.2f}" if math.isfinite(corr) else "") + \
        f"; χ²_min {posterior['chi2_min']:.2f} for {posterior['dof']} dof, {posterior['n_used']} evaluations used"


def synthetic_line(stored: dict, truth: dict) -> str:
    return posterior_words(stored["posterior"], truth) + ". Cost: " + cost_words(stored["batches"], stored["run_cpu"])


def best_evaluated(stored: dict) -> tuple[dict, list[float], float]:
    """The evaluated point closest to the target (chi-square with the target's sds over its conditions, one seed
    each): its parameters, its value per condition, its chi-square."""
    target = stored["target"]["conditions"]
    y = [c["value"] for c in target]
    sd = [c["sd"] for c in target]
    table = stored["evaluations"]
    names = [p["name"] for p in stored["summary"]["parameters"]]
    best = None
    for _, group in table.groupby(["batch", "point"]):
        means = group.groupby("condition")["value"].mean()
        values = [float(means.get(c["key"], math.nan)) for c in target]
        if not all(math.isfinite(v) for v in values):
            continue
        chi2 = sum(((v - t) / s) ** 2 for v, t, s in zip(values, y, sd))
        if best is None or chi2 < best[2]:
            best = ({n: float(group[n].iloc[0]) for n in names}, values, chi2)
    return best


def paper_line(stored: dict) -> str:
    target = stored["target"]["conditions"]
    theta, values, chi2 = best_evaluated(stored)
    heights = [c["layer"] for c in target]
    rows = "; ".join(f"H = {h:g} d: target {c['value']:.3f}, measured {v:.3f}"
                     for h, c, v in zip(heights, target, values))
    rms = math.sqrt(sum((v - c["value"]) ** 2 for v, c in zip(values, target)) / len(values))
    wanted, got = target[-1]["value"] - target[0]["value"], values[-1] - values[0]
    text = (f"of {stored['evaluations'].groupby(['batch', 'point']).ngroups} points evaluated (one seed each), the "
            f"closest is {', '.join(f'{n} = {v:.3f}' for n, v in theta.items())}: {rows}; rms residual {rms:.3f}, "
            f"χ² {chi2:.1f} for {len(values)} points at sd {target[0]['sd']:g}; from {heights[0]:g} to "
            f"{heights[-1]:g} d the target rises by {wanted:+.3f}, this point by {got:+.3f}")
    if stored["posterior"]:
        text += "; posterior: " + posterior_words(stored["posterior"])
    else:
        text += f"; no posterior ({stored['summary']['stop_reason']})"
    return text + ". Cost: " + cost_words(stored["batches"], stored["run_cpu"])


def small_line(posterior: dict, summary: dict) -> str:
    best = posterior["best"][0]
    return (posterior_words(posterior, {"rolling_friction": 0.05}) + f", the prior's sd {posterior['prior_sd'][0]:.3f}; "
            f"best point {best:.3f}, p = {posterior['p_value']:.2f}; {len(summary['batches'])} batches, "
            f"{sum(b['runs'] for b in summary['batches'])} runs, {summary['spent_core_hours'] * 3600:.0f} CPU seconds")


def _tribo_bodies() -> dict[str, str]:
    bench = _bench()
    bodies = {}
    if (TRIBO["synthetic"] / "summary.json").is_file():
        stored = _stored("synthetic")
        bodies["tribo-target"] = target_table(pd.read_csv(TRIBO["synthetic"] / "target-runs.csv"))
        bodies["tribo-synthetic"] = synthetic_line(stored, bench.TRUTH)
    if (TRIBO["paper"] / "summary.json").is_file():
        bodies["tribo-paper"] = paper_line(_stored("paper"))
    if (SMALL / "posterior.json").is_file():
        bodies["tribo-small"] = small_line(json.loads((SMALL / "posterior.json").read_text()),
                                           json.loads((SMALL / "summary.json").read_text()))
    return bodies


# --- the generated blocks ---------------------------------------------------------------------------------------

def test_the_pages_generated_blocks_are_the_stored_tables(compare, table):
    assert list(table.columns) == compare.COLUMNS
    batches = pd.read_csv(DEM_SMOKE)
    text = PAGE.read_text(encoding="utf-8")
    if REGEN:
        text = BLOCK.sub(lambda m: m.group(1) + compare.markdown_table(table) + m.group(3), text)
        text = SMOKE.sub(lambda m: m.group(1) + smoke_line(batches) + m.group(3), text)
        PAGE.write_text(text, encoding="utf-8")
    assert BLOCK.search(text)["body"] == compare.markdown_table(table)
    assert SMOKE.search(text)["body"] == smoke_line(batches)
    measured = {(c, n) for c, n, _ in compare.RUNS}
    assert set(zip(table["case"], table["batch"])) == measured, "every case of the bench is in the table"
    assert set(table["method"]) == {compare.GL_NATIVE, compare.GL_RS, compare.CMA_RS}


def test_the_tribometer_blocks_are_the_stored_calibrations():
    bodies = _tribo_bodies()
    text = PAGE.read_text(encoding="utf-8")
    if REGEN:
        for name, body in bodies.items():
            text = TRIBO_BLOCKS[name].sub(lambda m: m.group(1) + body + m.group(3), text)
        PAGE.write_text(text, encoding="utf-8")
    for name, pattern in TRIBO_BLOCKS.items():
        found = pattern.search(text)
        if name in bodies:
            assert found is not None, f"docs/calibration.md lacks the block <!-- {name} -->"
            assert found["body"] == bodies[name], f"the block {name} is not the stored table's"
        else:
            assert found is None, f"the block {name} quotes a calibration that is not stored"


# --- the command --------------------------------------------------------------------------------------------------

def _subparser() -> argparse.ArgumentParser:
    from cli.campaign import calibrate
    parser = argparse.ArgumentParser()
    calibrate.register(parser.add_subparsers())
    return parser._subparsers._group_actions[0].choices["calibrate"]


def _options_table() -> dict[str, tuple[str, str]]:
    text = PAGE.read_text(encoding="utf-8")
    start = text.index("| option | default | what |")
    rows = {}
    for line in text[start:].splitlines()[2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0].strip("`")] = (cells[1], cells[2])
    return rows


def test_the_options_table_is_the_command_line_with_its_defaults():
    parser = _subparser()
    rows = _options_table()
    options = {a.option_strings[0]: a for a in parser._actions if a.option_strings and a.option_strings[0] != "-h"}
    assert set(rows) == set(options) | {"SPEC.toml"}, (sorted(set(options) - set(rows)), sorted(set(rows) - set(options)))
    for name, action in options.items():
        default, _ = rows[name]
        if action.required:
            assert default == "", f"{name} is required: no default"
        elif isinstance(action.default, (int, float)) and not isinstance(action.default, bool):
            assert float(default) == action.default, (name, default, action.default)
    from studies.calibration_target import DEFAULT_HEIGHTS_D, DEFAULT_TARGET_SD
    assert rows["--heights"][0] == ",".join(f"{h:g}" for h in DEFAULT_HEIGHTS_D)
    assert float(rows["--target-sd"][0]) == DEFAULT_TARGET_SD == options["--target-sd"].default
    assert rows["--model"][0] == options["--model"].default
    assert set(re.findall(r"`(\w+)`", rows["--model"][1])) == set(options["--model"].choices)
    from studies.calibration_study import MAX_PARAMETERS, CalibrationWords
    assert rows["--param"][1].endswith(f"at most {MAX_PARAMETERS}")
    words = CalibrationWords(spec=Path("s"), target="paper", params=(), budget_core_hours=1, out=Path("o"))
    for name in ("seeds", "batch", "max_batches", "tolerance", "sampler_seed", "continuum_noise", "target_sd",
                 "model"):
        assert getattr(words, name) == options["--" + name.replace("_", "-")].default, name


def test_the_targets_conditions_and_refusals_are_the_codes():
    from physics.frictionlaws import MU_0, MU_P_CURVATURE, MU_P_PEAK, MU_P_PEAK_INERTIAL_NUMBER, N_GRAINS
    from postprocess.spreading import USABLE_FLAGS
    from studies.calibration_evaluators import LAW_PARAMETERS
    from studies.calibration_target import KINDS
    text = page()
    says(text, f"μ0 = {MU_0:g}, N = {N_GRAINS:g} and μ_P(I) = {MU_P_PEAK:g} − {MU_P_CURVATURE:g} "
               f"(I − {MU_P_PEAK_INERTIAL_NUMBER:g})²")
    says(text, "`" + "`, `".join(LAW_PARAMETERS) + "`", "a usable flag (`" + "`, `".join(USABLE_FLAGS) + "`)")
    assert all(f"`{kind}" in _options_table()["--target"][1] for kind in KINDS)
    source = (ROOT / "studies" / "calibration_evaluators.py").read_text()
    keys = re.search(r'if name in \(([^)]*)\):\s*raise SpecError\(f"--param \{name\}: the target\'s conditions', source)
    refused = set(re.findall(r'"(\w+)"', keys[1]))
    says(text, "never a key the target's conditions set (" + ", ".join(f"`{k}`" for k in
                                                                       ("amplitude_mm", "frequency_hz", "section_mm2",
                                                                        "layer_height_d")) + ")")
    assert refused == {"amplitude_mm", "frequency_hz", "section_mm2", "layer_height_d"}


def test_the_loop_and_the_checks_quote_the_codes_constants():
    from studies import calibration_posterior as posterior
    from studies.calibrate import MIN_SEARCH_BATCHES
    from studies.calibration_ledger import CHANGEABLE
    from studies.calibration_output import LACK_OF_FIT_RATIO
    from studies.calibration_sampler import INITIAL_SIGMA
    text = page()
    says(text, f"σ₀ = {INITIAL_SIGMA:g}", f"after at least {MIN_SEARCH_BATCHES} batches",
         f"χ² ≤ χ²_min + {posterior.SELECTION_DELTA_CHI2:g}",
         "three per coefficient and at least 12: " + ", ".join(
             f"{posterior.minimum_evaluations(p)} for {w}" for p, w in ((1, "one parameter"), (2, "two")))
         + f", {posterior.minimum_evaluations(3)} for three, {posterior.minimum_evaluations(4)} for four",
         f"above {LACK_OF_FIT_RATIO:g} times: lack of fit", f"posterior mass above {posterior.EDGE_MASS_FLAG:g}",
         "a posterior sd of at least half the prior's", "(its covariance doubled, inside the box)")
    assert posterior.GOODNESS_P_FLAG == 1e-3 and "p < 10⁻³" in text
    assert posterior.UNIDENTIFIED_SD_FRACTION == 0.5
    assert posterior.minimum_evaluations(1) == 12 and posterior.coefficients(1) * 3 < 12
    import inspect
    assert "widen: float = 2.0" in inspect.getsource(posterior.refinement_points)
    assert "0.1 * span" in inspect.getsource(posterior.response_surface_posterior), "+10% each side"
    stable = inspect.signature(posterior.is_stable).parameters["move_sd"].default
    says(text, f"`--tolerance` ({stable:g})", f"less than half of that ({stable / 2:.0%})")
    says(text, "only " + ", ".join(f"`--{n.replace('_core_hours', '').replace('_', '-')}`" for n in CHANGEABLE[:-1])
         + f" and `--{CHANGEABLE[-1]}` may change")
    from studies.calibration_ledger import Range
    assert Range("x", 0.0, 0.3, False).digits == 5 and Range("x", 0.0, 1.0, False).digits == 4, "10⁻⁴ of its range"


def test_the_files_table_is_the_calibration_folders_layout(tmp_path: Path):
    from campaign.layout import CampaignLayout
    paths = CampaignLayout(tmp_path).calibration
    text = PAGE.read_text(encoding="utf-8")
    table = text[text.index("| file | what |"):text.index("## Resumable")]
    named = set(re.findall(r"`(calibration/[^`]+)`", table))
    made = {paths.request, paths.evaluations, paths.sampler, paths.batches, paths.posterior, paths.summary,
            paths.fragment, paths.figure.with_suffix(".png"), paths.figure.with_suffix(".svg"), paths.lock}
    expected = {str(p.relative_to(tmp_path)) for p in made} | {"calibration/batches/<nnn>.json"}
    assert named == expected, (sorted(named - expected), sorted(expected - named))
    assert paths.batch(7).name == "007.json"


# --- the sampler comparison ---------------------------------------------------------------------------------------

def _row(table: pd.DataFrame, case: str, batch: int, method: str) -> pd.Series:
    rows = table[(table["case"] == case) & (table["batch"] == batch) & (table["method"] == method)]
    assert len(rows) == 1, (case, batch, method)
    return rows.iloc[0]


def test_the_surrogates_are_as_the_page_describes_them(compare):
    import numpy as np
    import surrogates
    text = page()
    says(text, f"rolling_friction ∈ [{surrogates.LO[0]:g}, {surrogates.HI[0]:g}], tray_friction ∈ "
               f"[{surrogates.LO[1]:g}, {surrogates.HI[1]:.1f}]",
         "μ(H) at H = " + ", ".join(f"{h:g}" for h in surrogates.H) + f" d with target noise {surrogates.S_OBS:g}",
         f"the exact posterior on a {surrogates._GR.size} × {surrogates._GT.size} grid",
         f"At most {compare.MAX_BATCHES} batches each")
    cases = surrogates.CASES
    assert list(cases["A_kink"].truth) == [0.1, 0.45] and "the truth (0.1, 0.45)" in text
    assert list(cases["D_slip_limited"].truth) == [0.2, 0.3] and "truth (0.2, 0.3)" in text
    assert cases["A_kink_noisy_sim"].s_sim == 0.01 and "a seed noise of 0.01" in text
    assert cases["C_out_of_reach"].truth is None and np.all(np.diff(cases["C_out_of_reach"].target_mean) > 0)
    grid = np.stack(np.meshgrid(np.linspace(0, 0.3, 31), np.linspace(0.2, 1, 81), indexing="ij"), -1).reshape(-1, 2)
    unident = surrogates.mu_unident(grid)
    assert np.allclose(unident, surrogates.mu_unident(grid * [1, 0] + [0, 0.6])), "B: mu independent of tray_friction"
    assert all(name in text for name in cases), "every case is named"


def test_the_sentences_drawn_from_the_comparison_hold(compare, table):
    gl, rs, cm = compare.GL_NATIVE, compare.GL_RS, compare.CMA_RS
    low, high = compare.SD_RATIO_RANGE
    text = section("## The sampler")
    a20, a10 = _row(table, "A_kink", 20, gl), _row(table, "A_kink", 10, gl)
    assert a20["sd_ratio_r"] < low and a20["sd_ratio_t"] < low and a10["sd_ratio_r"] < low, "overconfident"
    says(text, f"its sd is {a20.sd_ratio_r:.2f} and {a20.sd_ratio_t:.2f} of the exact sd and its 2σ coverage "
               f"{a20.coverage_2sigma:.2f} against the exact {a20.exact_coverage:.2f}",
         f"With batches of 10 it is {a10.sd_ratio_r:.2f} and {a10.sd_ratio_t:.2f}, coverage {a10.coverage_2sigma:.2f} "
         f"against {a10.exact_coverage:.2f}")
    b = {m: _row(table, "B_unident", 20, m)["t_sd_over_prior"] for m in (gl, rs, cm)}
    assert b[gl] < compare.UNIDENTIFIED_FRACTION <= min(b[rs], b[cm]), "GL invents a constraint, the surface does not"
    says(text, f"tray_friction's sd {b[gl]:.2f} of the prior's", f"says {b[rs]:.2f} on GrainLearning's runs and "
                                                                 f"{b[cm]:.2f} on CMA-ES's: not identified")
    d = _row(table, "D_slip_limited", 20, gl)
    says(text, f"coverage falls to {d.coverage_2sigma:.2f} (exact {d.exact_coverage:.2f}), sd {d.sd_ratio_r:.2f} and "
               f"{d.sd_ratio_t:.2f} of the exact")
    c = {m: _row(table, "C_out_of_reach", 20, m)["flagged_out_of_reach"] for m in (gl, rs, cm)}
    assert c[rs] == c[cm] and c[gl] == 0.0
    says(text, f"flags the target out of reach in {c[cm]:.2f} of the repetitions, on either sampler's runs")
    alarm = {m: _row(table, "A_kink", 20, m)["flagged_out_of_reach"] for m in (rs, cm)}
    assert alarm[rs] == alarm[cm] > 0
    says(text, f"a false alarm in {alarm[cm]:.2f} of A_kink's repetitions (batches of 20), on either sampler's runs")
    a_rs, a_cm = _row(table, "A_kink", 20, rs), _row(table, "A_kink", 20, cm)
    assert low <= min(a_rs.sd_ratio_r, a_rs.sd_ratio_t) and max(a_rs.sd_ratio_r, a_rs.sd_ratio_t) <= high
    says(text, f"(A_kink: sd ratios {a_rs.sd_ratio_r:.2f} and {a_rs.sd_ratio_t:.2f}, coverage {a_rs.coverage_2sigma:.2f})",
         f"sd ratios {a_cm.sd_ratio_r:.2f} and {a_cm.sd_ratio_t:.2f}, coverage {a_cm.coverage_2sigma:.2f}, for "
         f"{a_cm.evaluations:.0f} evaluations against GrainLearning's {a_rs.evaluations:.0f}")
    noisy = [_row(table, "A_kink_noisy_sim", 20, m) for m in (rs, cm)]
    ratios = [r[k] for r in noisy for k in ("sd_ratio_r", "sd_ratio_t")]
    assert min(ratios) > 1 and max(ratios) < math.sqrt(2), "wider than the noise-free reference, within sqrt 2"
    assert all(r.coverage_2sigma == 1.0 for r in noisy)
    says(text, f"state sds {min(ratios):.2f}–{max(ratios):.2f} times the exact ones", "coverage 1.00.")
    w10, wd = _row(table, "A_kink", 10, cm), _row(table, "D_slip_limited", 20, cm)
    says(text, f"its coverage is {w10.coverage_2sigma:.2f} against the exact {w10.exact_coverage:.2f}",
         f"its sd ratios {w10.sd_ratio_r:.2f} and {w10.sd_ratio_t:.2f}",
         f"on D_slip_limited {wd.coverage_2sigma:.2f} against {wd.exact_coverage:.2f}")
    assert round((w10.exact_coverage - w10.coverage_2sigma) * w10.repetitions) == 1, "one repetition in ten"
    gl_cpu = table[table["sampler"] == "grainlearning"]["sampler_cpu_s"]
    cma_cpu = table[table["sampler"] == "cma"]["sampler_cpu_s"]
    says(text, f"{gl_cpu.min():.2f}–{gl_cpu.max():.2f} s per calibration for GrainLearning, "
               f"{cma_cpu.min():.3f}–{cma_cpu.max():.3f} s for cma")
    assert (table["crashes"] == 0).all() and "No GrainLearning calibration crashed in this table" in text


def test_the_sampler_chosen_follows_the_stated_rule_and_is_the_one_declared(compare, table):
    text = page()
    says(text, f"within {compare.COVERAGE_SLACK:.2f} of the exact posterior's",
         f"within {compare.SD_RATIO_RANGE[0]:g}–{compare.SD_RATIO_RANGE[1]:g} of the exact sd",
         f"at least {compare.UNIDENTIFIED_FRACTION:g} of the prior's sd",
         f"in at least {compare.FLAGGED_FRACTION:g} of the repetitions")
    chosen = compare.choose(table)
    stated = re.search(r"<!-- choice -->(\w+)<!-- /choice -->", text)[1]
    assert chosen == stated == "cma"
    assert not compare.passes(table, compare.GL_NATIVE) and compare.passes(table, compare.CMA_RS)
    gl = table[table["method"] == compare.GL_NATIVE].set_index(["case", "batch"])
    a, b, c = gl.loc[("A_kink", 20)], gl.loc[("B_unident", 20)], gl.loc[("C_out_of_reach", 20)]
    assert not (compare.SD_RATIO_RANGE[0] <= a["sd_ratio_r"] and compare.SD_RATIO_RANGE[0] <= a["sd_ratio_t"])
    assert b["t_sd_over_prior"] < compare.UNIDENTIFIED_FRACTION and c["flagged_out_of_reach"] < compare.FLAGGED_FRACTION
    says(text, "GrainLearning's own posterior fails all three tests; `campaign calibrate`'s scheme passes them")
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    dependencies = project["dependencies"]
    assert "cma>=4.0,<5" in dependencies and "`cma>=4.0,<5`" in text
    assert not any("grainlearning" in d.lower() for d in dependencies), "GrainLearning pins numpy<2: never a dependency"
    optional = project.get("optional-dependencies", {})
    assert not any("grainlearning" in d.lower() for group in optional.values() for d in group)
    makefile = (ROOT / "Makefile").read_text()
    import importlib.metadata
    cma = importlib.metadata.metadata("cma")
    runtime = [r for r in importlib.metadata.requires("cma") if "extra ==" not in r]
    assert cma["License-Expression"] == "BSD-3-Clause" and runtime == ["numpy"]
    says(text, "(BSD-3-Clause, pure Python, numpy its only requirement;")
    assert "--no-deps grainlearning==2.0.5" in makefile and "GrainLearning (2.0.5)" in text
    assert "calibration-samplers:" in makefile and "bench/calibration/compare.py" in makefile
    assert "about 5 CPU-minutes" in " ".join(compare.__doc__.split()) and "about 5 CPU-minutes" in text
    assert 'os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")' in (ROOT / "cli" / "campaign" / "__init__.py").read_text()


# --- costs, the zero-cost rung, and what is not done ------------------------------------------------------------

def test_the_costs_are_the_tables(compare, table):
    text = section("## Costs")
    cm = table[table["method"] == compare.CMA_RS].set_index(["case", "batch"])
    a20, a10 = cm.loc[("A_kink", 20), "evaluations"], cm.loc[("A_kink", 10), "evaluations"]
    others = cm.drop(index=[("A_kink", 20), ("A_kink", 10)])["evaluations"]
    says(text, f"stopped after {a20:.0f} evaluations on A_kink (median; batches of 20: {a20 / 20 - 1:.0f} search "
               f"batches and the refinement), {a10:.0f} with batches of 10, {others.min():.0f}–{others.max():.0f} on "
               f"the others")
    says(text, f"about {100 * 3 * 2} runs at 100 points")
    batches = pd.read_csv(DEM_SMOKE)
    assert list(batches["batch"]) == [0, 1] and int(batches["runs"].sum()) == 4, "2 batches of 2 points, 1 seed"
    assert (batches["core_hours"] > 0).all()
    says(text, "batches of 2 points, 1 seed, 2 batches", "4 runs pin nothing")
    from studies.calibration_posterior import minimum_evaluations
    assert (batches["evaluations_used"] == 0).all() and int(batches["runs"].sum()) < minimum_evaluations(1) == 12
    says(text, "no posterior (4 evaluations, below the 12 the response surface needs for one parameter)")
    dem_test = (ROOT / "tests" / "test_calibrate_dem.py").read_text()
    assert '"--batch", "2", "--seeds", "1", "--max-batches", "2"' in dem_test
    assert '"rolling_friction=0.05:0.3"' in dem_test and "rolling_friction=0.1" in dem_test


def test_the_zero_cost_rungs_quoted_calibration_is_what_it_measures(tmp_path: Path):
    sys.path.insert(0, str(ROOT / "tests"))
    from test_calibrate import PARAMS, words
    from studies.calibration_study import run_calibration
    spec = tmp_path / "spec.toml"
    spec.write_text('preset = "smoke"\n[grid]\namplitude_mm = [0.39]\nfrequency_hz = [28]\nsection_mm2 = [10]\n')
    start = time.process_time()
    study = run_calibration(words(spec, tmp_path / "out", max_batches=12), say=lambda m: None)
    cpu = time.process_time() - start
    posterior = study.result.posterior
    text = section("## The zero-cost rung")
    assert PARAMS == ("mu_0=0.1:0.8", "n_grains=1:20") and "mu_0 ∈ [0.1, 0.8], n_grains ∈ [1, 20]" in text
    says(text, f"mu_0 = {posterior.mean[0]:.3f} ± {posterior.sd[0]:.3f}, n_grains = {posterior.mean[1]:.2f} ± "
               f"{posterior.sd[1]:.2f}, correlation {posterior.correlation[0, 1]:+.2f}, {len(study.result.batches)} "
               f"batches, the last the refinement")
    assert list(study.result.batches["kind"])[-1] == "refine"
    assert 0.2 < cpu < 3.0, f"'about 1 CPU-second': {cpu:.2f} s"
    says(section("## Costs"), "about 1 CPU-second for the calibration below")


def test_what_is_not_yet_done_is_still_not_done():
    from studies.calibration_posterior import minimum_evaluations
    bench = _bench()
    text = section("## What is not yet done")
    paper = _stored("paper")
    points = paper["evaluations"].groupby(["batch", "point"]).ngroups
    assert len(paper["batches"]) == bench.STUDIES["paper"]["max_batches"] == 2 and not paper["posterior"]
    assert points == 12 < minimum_evaluations(2) == 18
    says(text, "Only 2 batches of 6 points ran (12 points, one seed each, below the 18 a posterior of two parameters "
               "needs), at H = 2, 6, 12 d rather than every height of 2–12 d, in the smoke scene only")
    assert bench.PAPER_HEIGHTS == "2,6,12" and 'preset = "smoke"' in bench.SCENE
    assert not any((ROOT / "docs" / "calibration").glob("*demo*")), "a demo-scene calibration is stored: say so"
    synthetic = _stored("synthetic")
    missing = float(synthetic["run_cpu"]["cpu_s"].sum()) - synthetic["batches"]["cumulative_core_hours"].iloc[-1] * 3600
    says(text, f"books {missing:.0f} CPU seconds too few")
    assert 'resumed["core_s"] > 0' in (ROOT / "tests" / "test_calibrate_dem.py").read_text()


# --- measured in the tribometer scene ----------------------------------------------------------------------------

def test_the_tribometer_scene_and_the_studies_are_the_benchs():
    from campaign.planning.plan import build_runs
    from campaign.planning.spec import parse_spec
    bench = _bench()
    text = section("## Measured in the tribometer scene")
    says(text, '(`preset = "smoke"`, `scene = "tribometer"`, `tribometer_shake_periods = 24`:')
    assert bench.SCENE == 'preset = "smoke"\nscene = "tribometer"\ntribometer_shake_periods = 24\n'
    runs = build_runs(parse_spec({"preset": "smoke", "scene": "tribometer", "tribometer_shake_periods": 24,
                                  "grid": {"amplitude_mm": [0.39], "frequency_hz": [28.0],
                                           "layer_height_d": [2.0, 12.0]}}),
                      spec_sha="0" * 64, ligg_version="LIGGGHTS-PUBLIC 3.8.0")
    si = runs[0].si
    assert (si.tilt, si.tribometer_settle_periods, si.tribometer_length_m / si.grain_diameter_m,
            si.slice_width_m / si.grain_diameter_m) == (0.05, 3, 10.0, 3.0)
    says(text, "10 d × 3 d, tilt 0.05, settled 3 periods and shaken 24, at a = 0.39 mm, f = 28 Hz;",
         f"{runs[0].scene.n_particles} grains at H = 2 d to {runs[1].scene.n_particles} at 12 d")
    synthetic, paper = bench.STUDIES["synthetic"], bench.STUDIES["paper"]
    for study, name in ((synthetic, "### The synthetic target"), (paper, "### The paper's law as target")):
        says(section(name), f"batches of {study['batch']} points of one seed, at most {study['max_batches']} "
                            f"batches, budget {study['budget']:g} core-hours")
        assert study["seeds"] == 1
    params = " ".join(f"--param {p}" for p in bench.PARAMS)
    says(section("### The synthetic target"), f"`--target runs:WORK/target {params}`")
    says(section("### The paper's law as target"), f"`--target paper --heights {bench.PAPER_HEIGHTS}`")
    for name in ("synthetic", "paper"):
        if not (TRIBO[name] / "summary.json").is_file():
            continue
        stored = _stored(name)
        summary = stored["summary"]
        assert [f"{p['name']}={p['low']:g}:{p['high']:g}" for p in summary["parameters"]] == list(bench.PARAMS)
        assert summary["seeds"] == 1 and summary["batch_size"] == bench.STUDIES[name]["batch"]
        assert len(stored["batches"]) <= bench.STUDIES[name]["max_batches"]
        assert summary["scene"] == "tribometer" and summary["model"] == "dem"
        assert all(r.startswith("a0.39mm_f28Hz_H") for r in stored["evaluations"]["run_id"])
        assert set(stored["evaluations"]["run_id"]) == set(stored["run_cpu"]["run_id"]), \
            "every run of the folder is in the ledger, and its CPU in run-cpu.csv"


def test_the_synthetic_target_is_the_truths_runs():
    bench = _bench()
    runs = pd.read_csv(TRIBO["synthetic"] / "target-runs.csv")
    for key, value in bench.TRUTH.items():
        assert (runs[key] == value).all(), key
    says(section("### The synthetic target"), "rolling_friction 0.1 and tray_friction 0.45, at H = 3, 5, 8 d, seeds 0-3")
    assert bench.TRUTH == {"rolling_friction": 0.1, "tray_friction": 0.45}
    assert sorted(set(runs["layer_height_m"] / 300e-6)) == pytest.approx(list(bench.TARGET_HEIGHTS_D))
    assert sorted(set(runs["seed"])) == list(bench.TARGET_SEEDS) == [0, 1, 2, 3]
    from postprocess.spreading import USABLE_FLAGS
    assert runs["flag"].isin(USABLE_FLAGS).all() and runs["mu_eff"].notna().all()
    target = _stored("synthetic")["target"]["conditions"]
    for condition, (height, group) in zip(target, runs.groupby("layer_height_m")):
        mu = group["mu_eff"]
        assert condition["layer"] == pytest.approx(height / 300e-6)
        assert condition["value"] == pytest.approx(mu.mean(), abs=1e-5)
        assert condition["sd"] == pytest.approx(max(mu.std(ddof=1) / math.sqrt(len(mu)), 0.01), abs=1e-5)


def test_the_small_version_in_make_test_is_as_the_page_says():
    test = (ROOT / "tests" / "test_calibrate_tribometer.py").read_text()
    text = section("### The synthetic target")
    assert 'pytestmark = [pytest.mark.liggghts, pytest.mark.slow]' in test
    assert '"layer_height_d": [4.0], "seed": [0, 1, 2, 3]' in test and "TRUTH = 0.05\n" in test
    assert '"tray_friction": 0.45' in test and '"rolling_friction=0.02:0.2"' in test
    assert '"--batch", "4", "--seeds", "1", "--max-batches", "3"' in test
    says(text, "H = 4 d, 4 seeds, rolling_friction 0.05 and tray_friction 0.45, with rolling_friction alone free over "
               "0.02-0.2 (tray_friction held at its truth), batches of 4 points of one seed, at most 3 batches: 16 "
               "runs")
    assert "low <= TRUTH <= high" in test and 'summary["reproduced"] and posterior["p_value"] > 0.05' in test


def test_the_paper_targets_values_are_eq_10():
    from studies.calibration_target import paper_target
    bench = _bench()
    heights = [float(h) for h in bench.PAPER_HEIGHTS.split(",")]
    target = paper_target([(0.39, 28.0)], heights, 300.0)
    text = section("### The paper's law as target")
    says(text, "Eq. (10) gives " + ", ".join(f"{v:.3f}" for v in target.values) +
         f" at H = {', '.join(f'{h:g}' for h in heights)} d")
    if (TRIBO["paper"] / "target.json").is_file():
        stored = _stored("paper")["target"]["conditions"]
        assert [c["value"] for c in stored] == pytest.approx(list(target.values))


def _points(stored: dict) -> list[tuple[float, list[float]]]:
    keys = [c["key"] for c in stored["target"]["conditions"]]
    rows = []
    for _, group in stored["evaluations"].groupby(["batch", "point"]):
        means = group.groupby("condition")["value"].mean()
        rows.append((float(group["tray_friction"].iloc[0]), [float(means[k]) for k in keys]))
    return rows


def test_the_synthetic_calibrations_verdict_is_its_posteriors():
    bench = _bench()
    stored = _stored("synthetic")
    posterior = stored["posterior"]
    q = posterior["quantiles_2sigma"]
    rf, tf = posterior["names"].index("rolling_friction"), posterior["names"].index("tray_friction")
    assert q["tray_friction"][0] <= bench.TRUTH["tray_friction"] <= q["tray_friction"][2]
    assert not q["rolling_friction"][0] <= bench.TRUTH["rolling_friction"] <= q["rolling_friction"][2]
    assert posterior["identified"][tf] and not posterior["identified"][rf]
    text = section("### The synthetic target")
    says(text, "**tray_friction is recovered, rolling_friction is not.**",
         "yet its stated 2σ interval excludes the truth 0.1")
    low = [values for tray, values in _points(stored) if tray < 0.43]
    gap = max(abs(v - tray) for tray, values in _points(stored) if tray < 0.43 for v in values)
    assert gap < 0.015 and len(low) == 8
    says(text, "μ is within 0.015 of tray_friction at every height (the 8 points evaluated with tray_friction below "
               "0.43)")
    runs = pd.read_csv(TRIBO["synthetic"] / "target-runs.csv")
    sds = runs.groupby("layer_height_m")["mu_eff"].std(ddof=1)
    assert ((sds > 0.04) & (sds < 0.06)).all(), sds
    says(text, "an sd of about 0.05 a run")
    trend = stored["summary"]["trend"]
    target = stored["target"]["conditions"]
    best = stored["summary"]["conditions"]
    wanted, got = target[-1]["value"] - target[0]["value"], best[-1]["best"] - best[0]["best"]
    assert f"{wanted:+.3f}" == "+0.069" and f"{got:+.3f}" == "-0.020" and "NOT reproduced" in trend
    says(text, "(+0.069 from 3 to 8 d, within 2 of its errors)", "(−0.020; summary.json's trend)")
    assert max(values[-1] - values[0] for _, values in _points(stored)) < 0.001
    says(text, "no point evaluated rises from 3 to 8 d")
    cpu = pd.concat([pd.read_csv(TRIBO[n] / "run-cpu.csv") for n in TRIBO])["cpu_s"]
    assert 3 <= cpu.min() and cpu.max() <= 24
    says(section("## Costs"), "3 runs a point, 3-24 CPU seconds each in the smoke tribometer at H = 2-12 d")


def test_the_paper_targets_verdict_is_its_points():
    stored = _stored("paper")
    text = section("### The paper's law as target")
    theta, values, chi2 = best_evaluated(stored)
    target = stored["target"]["conditions"]
    rms = math.sqrt(sum((v - c["value"]) ** 2 for v, c in zip(values, target)) / len(values))
    assert f"{rms:.3f}" == "0.078" and chi2 > 3 * 10
    says(text, "**Out of the scene's reach, and the trend not reproduced.** The closest point is 0.078 rms from "
               "Eq. (10)")
    rise = max(v[-1] - v[0] for _, v in _points(stored))
    assert f"{target[-1]['value'] - target[0]['value']:.3f}" == "0.161" and rise <= 0.032
    says(text, "The paper's μ rises by 0.161 from 2 to 12 d", "no point evaluated rises by more than 0.032")
    low = [(tray, v) for tray, v in _points(stored) if tray < 0.43]
    assert len(low) == 7 and max(abs(x - tray) for tray, v in low for x in v) < 0.04
    says(text, "(within 0.04 of it at every height, the 7 such points)")
