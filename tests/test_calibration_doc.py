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
"""
from __future__ import annotations

import argparse
import importlib.util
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
    from campaign.planning.parameters import BY_KEY
    from studies.calibration_target import FRICTION, OBSERVABLES
    text = section("## What is not yet done")
    assert "scene" not in BY_KEY and "layer_height_d" not in BY_KEY, \
        "the tribometer scene is merged: run the DEM calibrations and rewrite docs/calibration.md's last section"
    says(text, "None of them has been run, and this page reports no result of them")
    assert text.count("**Pending the tribometer scene.**") == 2
    says(section("- **The scene is the spec's.**"), "This version has no `scene` key and no tribometer")
    tribometer = OBSERVABLES[FRICTION]
    says(text, f"runs.csv's `{tribometer.value_column}` (its drift's μ), its `{tribometer.flag_column}`, and "
               f"`{tribometer.layer_column}` over the grain diameter (H in d)")
    assert tribometer.scene == "tribometer" and tribometer.layer_scale is None
