"""What docs/*.md say of the code, checked against the code: the column, flag and key lists, the module map, the
hooks and options they name, the constants and the probabilities they quote. No LIGGGHTS (planning only).

Each test fails when the doc and the code part: fix the doc (or the code) it names.
"""
from __future__ import annotations

import argparse
import fnmatch
import math
import re
import tomllib
from pathlib import Path

import pytest
from scipy import stats

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
TICKED = re.compile(r"`([^`]+)`")


def section(name: str, heading: str) -> str:
    """The text of ``docs/name`` under the heading that starts with ``heading``, to the next heading of its level."""
    text = (DOCS / name).read_text()
    level = heading.split(" ")[0]
    start = text.index(heading + "\n") if heading + "\n" in text else text.index(heading)
    rest = text[start + len(heading):]
    end = re.search(rf"^{level} ", rest, re.M)
    return rest[:end.start()] if end else rest


def first_cells(text: str) -> list[str]:
    """The first cell of every row of the markdown tables in ``text`` (header and rule lines left out)."""
    cells = []
    for line in text.splitlines():
        if line.startswith("|") and not re.match(r"^\|[-| ]+\|$", line):
            cells.append(line.split("|")[1].strip())
    return cells[1:] if cells else cells


def ticked_in_first_cells(text: str) -> set[str]:
    return {name for cell in first_cells(text) for name in TICKED.findall(cell)}


# --- docs/results.md ----------------------------------------------------------------------------------------------

def test_results_md_lists_every_runs_csv_column_and_no_other():
    from postprocess.pipeline import RUN_COLUMNS
    listed = ticked_in_first_cells(section("results.md", "## runs.csv"))
    assert listed == set(RUN_COLUMNS), (f"missing from docs/results.md: {sorted(set(RUN_COLUMNS) - listed)}; "
                                        f"not a column: {sorted(listed - set(RUN_COLUMNS))}")


def test_results_md_lists_every_points_csv_column():
    from postprocess.points import POINT_COLUMNS, SUMMARY_COLUMNS
    listed = ticked_in_first_cells(section("results.md", "## points.csv"))
    columns = POINT_COLUMNS + SUMMARY_COLUMNS
    assert all(any(fnmatch.fnmatchcase(c, pattern) for pattern in listed) for c in columns), columns
    assert all(any(fnmatch.fnmatchcase(c, pattern) for c in columns) for pattern in listed), listed


def test_results_md_lists_every_field_of_friction_law_json():
    """The top-level keys of friction_law.json (its golden copy) and the keys of its blocks that hold the comparison
    with the paper and the run-to-run offset, each ticked in docs/results.md's friction_law.json section."""
    import json
    document = json.loads((ROOT / "tests" / "golden" / "results" / "friction_law.json").read_text())
    text = section("results.md", "## friction_law.json")
    listed = set(TICKED.findall(text))
    wanted = set(document)
    for block in ("noise", "trend", "run_trend", "paper_law", "direction"):
        wanted |= set(document[block])
    wanted |= set(document["paper_law"]["runs"][0]) | set(document["paper_law"]["mu_inf"]) - {"note"}
    assert wanted <= listed, f"docs/results.md's friction_law.json section does not name {sorted(wanted - listed)}"


def test_results_md_lists_every_flag_in_order_of_precedence():
    from postprocess.spreading import FLAGS
    flags = [TICKED.findall(cell)[0] for cell in first_cells(section("results.md", "## Flags"))]
    assert set(flags) == set(FLAGS) and len(flags) == len(FLAGS)
    assert flags[-2:] == ["thin_layer", "ok"]


def test_results_md_names_the_analysis_version():
    from postprocess.pipeline import ANALYSIS_VERSION
    said = re.search(r"`ANALYSIS_VERSION` \(postprocess/pipeline.py\) is (\d+)", (DOCS / "results.md").read_text())
    assert said and int(said.group(1)) == ANALYSIS_VERSION


def test_results_md_probabilities_of_the_replicate_test_are_the_chi2s():
    """docs/results.md, 'Why these numbers': (n - 1) r^2 / r_true^2 is chi^2 with n - 1 degrees of freedom."""
    text = " ".join(section("results.md", "## The replicate test").split())

    def fails_above(r_max, n, r_true=1.0):  # P(r > r_max)
        return stats.chi2.sf((n - 1) * (r_max / r_true) ** 2, n - 1)

    def fails_below(r_min, n, r_true=1.0):  # P(r < r_min)
        return stats.chi2.cdf((n - 1) * (r_min / r_true) ** 2, n - 1)

    assert "uncertain by about 27% (for n = 6, 32%)" in text
    assert 1 / math.sqrt(2 * 7) == pytest.approx(0.27, abs=0.005) and 1 / math.sqrt(2 * 5) == pytest.approx(0.32, abs=0.005)
    assert "Honest bars would fail `r <= 1.5` with probability 2.8%" in text
    assert fails_above(1.5, 8) == pytest.approx(0.028, abs=0.0005)
    assert "the bars as measured on this scene (r = 0.85: 0.82 on 12 replicates, 0.87 on the first 8) with 0.3%" in text
    assert fails_above(1.5, 8, r_true=0.85) == pytest.approx(0.003, abs=0.0005)
    assert "`r > 0.3` (bars at most about 3 times too large) fails for them with 0.3%" in text
    assert fails_below(0.3, 8, r_true=0.85) == pytest.approx(0.003, abs=0.0005)
    assert "Bars 3 times too small (r = 2.5) pass with 7%" in text
    assert 1 - fails_above(1.5, 8, r_true=2.5) == pytest.approx(0.07, abs=0.005)
    assert "(n = 12: 1.0% and 3%)" in text
    assert fails_above(1.5, 12) == pytest.approx(0.010, abs=0.0005)
    assert 1 - fails_above(1.5, 12, r_true=2.5) == pytest.approx(0.03, abs=0.002)


def test_results_md_describes_the_replicate_test_it_names():
    import test_replicates
    text = " ".join(section("results.md", "## The replicate test").split())
    scene, grid = test_replicates.SCENE, test_replicates.GRID
    assert f"{test_replicates.REPLICATES} seed replicates" in text
    assert (f"smoke box 8 mm, S = {grid['section_mm2'][0]:g} mm², 744 grains, a = {grid['amplitude_mm'][0]:g} mm, "
            f"f = {grid['frequency_hz'][0]:g} Hz, {scene['shake_s']:g} s of shaking at "
            f"{scene['frames_per_period']} frames per period") in text
    source = (ROOT / "tests" / "test_replicates.py").read_text()
    assert "0.3 < sd / rms <= 1.5" in source and "<= 0.05" in source


# --- docs/run-json.md ---------------------------------------------------------------------------------------------

def planned_records():
    """run.json records of smoke runs in both frames, with the pre-compaction stage on (every key present)."""
    from campaign.planning.plan import build_runs
    from campaign.planning.spec import parse_spec
    spec = parse_spec({"preset": "smoke", "precompaction": "x",
                       "grid": {"amplitude_mm": [0.39], "frequency_hz": [28], "section_mm2": [10],
                                "frame": ["tray", "lab"]}})
    return [r.record for r in build_runs(spec, spec_sha="0" * 64, ligg_version="LIGGGHTS-PUBLIC 3.8.0")]


def bullet(text: str, key: str) -> str:
    """The text of the bullet ``- `key`: ...`` up to the next bullet or paragraph."""
    match = re.search(rf"^- `{key}`.*?(?=^- `|^\S|\Z)", text, re.M | re.S)
    assert match, key
    return match.group(0)


@pytest.mark.parametrize("block", ["si", "derived", "provenance", "choices"])
def test_run_json_md_lists_every_key_of_a_planned_run(block):
    text = (DOCS / "run-json.md").read_text()
    listed = set(TICKED.findall(bullet(text, block)))
    for record in planned_records():
        keys = set(record[block])
        if block == "choices":  # the bullet names the one key it explains; the others are sentences
            assert "expected_mu" in keys and "choices.expected_mu" in listed
            continue
        assert keys <= listed, f"docs/run-json.md `{block}` does not list {sorted(keys - listed)}"


def test_run_json_md_lists_every_top_level_key():
    text = (DOCS / "run-json.md").read_text()
    listed = {m.group(1) for m in re.finditer(r"^- `([a-z_]+)`", text, re.M)}
    for record in planned_records():
        assert set(record) <= listed, sorted(set(record) - listed)


def test_run_json_md_thermo_basal_and_dump_columns_are_the_decks():
    from postprocess.basal import SERIES_COLUMNS
    text = (DOCS / "run-json.md").read_text()
    deck = (ROOT / "tests" / "golden" / "decks" / "tray.liggghts").read_text()
    assert "Thermo lines are `Step Atoms KinEng`" in text and re.search(r"^thermo_style custom step atoms ke\b", deck,
                                                                        re.M)
    assert f"`{' '.join(SERIES_COLUMNS)}`" in text
    dump = re.search(r"^dump\s+\S+\s+all\s+custom\s+\S+\s+dumps/dump\.\*\.txt\s+(.+)$", deck, re.M)
    assert dump, "the tray deck dumps text to dumps/dump.<step>.txt"
    assert f"`{dump.group(1).strip()}`" in text


def test_run_json_md_lists_every_failure_cause():
    from campaign.running import state
    text = section("run-json.md", "## Run states")
    code = "".join(p.read_text() for p in (ROOT / "campaign").rglob("*.py"))
    causes = set(re.findall(r'Verdict\(FAILED, "([a-z_]+)"', code)) | set(re.findall(r'return 0, "([a-z_]+)"', code))
    causes |= {"error", state.MISSING_DECK, state.MISSING_PROGRAM, state.EDITED_DECK}
    listed = set(TICKED.findall(text))
    assert len(causes) > 8 and causes <= listed, f"docs/run-json.md does not list the causes {sorted(causes - listed)}"


# --- docs/architecture.md -----------------------------------------------------------------------------------------

def module_table() -> dict[str, str]:
    """folder -> the text of its rows in 'What lives where' (the second and third cells); a folder is the first
    cell of the row or of the row above (``campaign``, ``cli/campaign``)."""
    rows: dict[str, str] = {}
    package = ""
    for line in section("architecture.md", "## What lives where").splitlines():
        if not line.startswith("| ") or line.startswith("| package"):
            continue
        cells = [c.strip() for c in line.strip("|").split("|")]
        package = cells[0].strip("`/") or package
        rows[package] = rows.get(package, "") + " " + cells[1] + " " + cells[2]
    return rows


@pytest.mark.parametrize("package", ["physics", "campaign", "postprocess", "studies", "cli/campaign",
                                     "cli/postprocess"])
def test_architecture_md_places_every_module_and_names_no_missing_one(package):
    table = module_table()[package]
    files = {p.relative_to(ROOT / package).as_posix() for p in (ROOT / package).rglob("*.py")
             if (p.name != "__init__.py" or package.startswith("cli/")) and "templates" not in p.parts}
    named = set(re.findall(r"`([\w/]+\.py)`", table))
    for path in files:
        stem = path.removesuffix(".py")
        assert (path in named or f"`{Path(path).name}`" in table or f"`{Path(stem).name}`" in table), (
            f"{package}/{path} is not in docs/architecture.md's table")
    for path in named:
        assert (ROOT / package / path).is_file(), f"docs/architecture.md names {package}/{path}, which does not exist"


def test_architecture_md_errors_are_as_it_says():
    from campaign import errors as campaign_errors
    from physics.errors import ConvergenceError, DomainError, StepLimitError
    assert issubclass(DomainError, ValueError)
    assert issubclass(StepLimitError, ArithmeticError) and issubclass(ConvergenceError, ArithmeticError)
    for name in ("SpecError", "RunError", "LayoutError", "ReadError"):
        assert issubclass(getattr(campaign_errors, name), Exception), name


def test_architecture_md_scheduler_hooks_and_reader_protocol_exist():
    from campaign.scheduling.backends.base import Scheduler
    from campaign.scheduling.backends import register_backend
    from postprocess.readers import register_format
    from postprocess.readers.base import DumpReader
    text = section("architecture.md", "## Where does it go?")
    scheduler = text[text.index("**A new scheduler**"):text.index("**A new dump format**")]
    hooks = {"directives", "submit_command", "parse_job_id", "limits", "check", "views", "live_jobs", "queued_jobs",
             "cancel_command", "arrays", "name", "template", "programs"}
    assert hooks <= set(TICKED.findall(scheduler)) | {"name", "template", "programs", "arrays"}
    for hook in hooks:
        assert hasattr(Scheduler, hook) or hook in Scheduler.__annotations__, hook
    for member in ("FORMAT", "first_timestep", "iter_file", "index_frames", "read_frame"):
        assert f"`{member}`" in text and (hasattr(DumpReader, member) or member in DumpReader.__annotations__)
    assert "magic" in register_format.__code__.co_varnames and callable(register_backend)


# --- docs/cluster.md ----------------------------------------------------------------------------------------------

def test_cluster_md_profile_example_is_a_valid_profile_of_every_key():
    from campaign.scheduling.profile import ClusterProfile, parse_profile
    example = re.search(r"```toml\n(.*?)```", (DOCS / "cluster.md").read_text(), re.S).group(1)
    doc = tomllib.loads(example)
    profile = parse_profile(doc, "docs/cluster.md")
    fields = set(ClusterProfile.__dataclass_fields__) - {"source"}
    assert set(doc) == fields, f"the example shows {sorted(set(doc))}; a profile has {sorted(fields)}"
    assert profile.throttle == 50 and profile.modules == ["openmpi/4.1", "liggghts/3.8"]


def subcommand(name: str) -> argparse.ArgumentParser:
    from cli.campaign import _parser
    parser = _parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices[name]


def test_cluster_md_submit_options_table_is_the_command_line():
    table = section("cluster.md", "## 3. Look before you submit")
    listed = {re.match(r"--[\w-]+", t).group(0) for t in ticked_in_first_cells(table) if t.startswith("--")}
    options = {s for a in subcommand("submit")._actions for s in a.option_strings if s.startswith("--")} - {"--help"}
    assert listed == options, (sorted(options - listed), sorted(listed - options))


def test_cluster_md_waits_and_polls_as_it_says():
    from campaign.scheduling.backends.base import ROOM_POLL_S
    text = " ".join((DOCS / "cluster.md").read_text().split())
    wait = next(a for a in subcommand("cancel")._actions if "--wait" in a.option_strings)
    assert f"waits up to {wait.default:g} s (`--wait S`)" in text
    assert f"looks again every {ROOM_POLL_S:g} s" in text


# --- docs/reliability.md ------------------------------------------------------------------------------------------

def test_reliability_md_limits_are_the_planners_and_the_readers():
    from campaign.planning import estimate
    from postprocess import measured
    text = (DOCS / "reliability.md").read_text()
    for name, value in (("MAX_X_SPAN_M", 5), ("MIN_HEIGHT_D", 0.5), ("MAX_HEIGHT_D", 3000), ("MAX_SECTION_M2", 0.01)):
        assert f"`{name} = {value:g}`" in text and getattr(measured, name) == value, name
    assert f"| files | {estimate.MAX_FILES:,} |" in text
    assert f"| bytes | {estimate.MAX_BYTES / 1e9:g} GB," in text
    assert f"| core-hours | {estimate.MAX_CORE_HOURS:,.0f} |" in text
    assert (f"{estimate.DUMP_BYTES_PER_GRAIN} bytes a grain a frame plus a {estimate.DUMP_HEADER_BYTES}-byte header"
            in " ".join(text.split()))
    assert f"dump frames plus {estimate.RUN_FOLDER_FILES} files a run" in text
    assert f"and {estimate.RUN_FOLDER_BYTES // 1000} kB a run" in text
    assert f"(~{estimate.PLAN_BYTES_PER_RUN} bytes)" in text and f"more than {estimate.MEMORY_SHARE:.0%}" in text


def test_reliability_md_lock_poll_is_the_claims():
    from campaign.running.claims import LOCK_POLL_S
    assert f"every {LOCK_POLL_S:g} s, `campaign.running.claims.LOCK_POLL_S`" in (DOCS / "reliability.md").read_text()


def _defined_tests(path: Path) -> dict[str, list[str]]:
    """Test function name -> the ids of its ``pytest.mark.parametrize`` cases that are named functions (the
    first value of each case, when it is a bare name), of the test module ``path``."""
    import ast

    tree = ast.parse(path.read_text())
    found: dict[str, list[str]] = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name.startswith("test_"):
            cases = [element.elts[0].id for decorator in node.decorator_list if isinstance(decorator, ast.Call)
                     and ast.unparse(decorator.func).endswith("parametrize")
                     for element in getattr(decorator.args[1], "elts", [])
                     if isinstance(element, ast.Tuple) and isinstance(element.elts[0], ast.Name)]
            found[node.name] = cases
    return found


def test_reliability_md_names_tests_that_exist():
    """Every `file.py::test_name` of the page is a test of that file (in tests/reliability/ unless a path is
    given), and a case named after it in parentheses is one of its parametrized cases; every test file a heading
    names exists."""
    text = (DOCS / "reliability.md").read_text()
    named = re.findall(r"`((?:tests/)?\w+\.py)::(\w+)`(?: \(([`\w, ]+)\))?", text)
    assert len(named) >= 25, named
    for file, test, cases in named:
        path = ROOT / file if file.startswith("tests/") else ROOT / "tests" / "reliability" / file
        tests = _defined_tests(path)
        assert test in tests, f"{file}::{test}"
        for case in re.findall(r"`(\w+)`", cases or ""):
            assert case in tests[test], f"{file}::{test}[{case}]"
    for file in re.findall(r"^## .*\(`(test_\w+\.py)`\)$", text, re.M):
        assert (ROOT / "tests" / "reliability" / file).is_file(), file
    for number in range(1, 10):  # each of issue 23's nine failures names its tests
        row = re.search(rf"^\| {number} \|.*\|$", text, re.M)
        assert row and "::test_" in row.group(0).rsplit("|", 2)[1], number


def test_reliability_md_frame_checks_and_fuzzing_are_as_it_says():
    from postprocess.frame_checks import GRAIN_COUNT_TOLERANCE, SAME_PLACE_RADII
    text = " ".join((DOCS / "reliability.md").read_text().split())
    assert f"run.json's `n_particles` within {GRAIN_COUNT_TOLERANCE:.0%} (`GRAIN_COUNT_TOLERANCE`)" in text
    assert SAME_PLACE_RADII == 0.25 and "never overlap by three quarters of a grain" in text
    fuzz = (ROOT / "tests" / "reliability" / "test_fuzz.py").read_text()
    examples = re.search(r'os\.environ\.get\("CAMPAIGN_FUZZ_EXAMPLES", "(\d+)"\)', fuzz).group(1)
    assert f"The suite runs {examples} fixed examples per file kind" in text
    assert f"{examples} fixed examples and the six the issue names" in text
    damaged = fuzz[fuzz.index("def test_damaged_dumps_of_one_run"):]
    named = fuzz[:fuzz.index("def test_damaged_dumps_of_one_run")].rsplit("@FUZZ", 1)[1]
    assert named.count("@example(") == 6 and "process_campaign(" in damaged


def test_architecture_md_job_scripts_and_the_test_cluster_are_as_it_says():
    """A scheduler's script extends base.sh.j2 and overrides `directives` and `task_index`; SLURM is registered
    with the one line it shows; the test cluster (docs/cluster.md, Notes) caps arrays at 4 tasks."""
    text = " ".join((DOCS / "architecture.md").read_text().split())
    assert 'which `extends "base.sh.j2"` and overrides the blocks `directives` and `task_index`' in text
    slurm = (ROOT / "templates" / "jobs" / "slurm.sh.j2").read_text()
    assert slurm.startswith('{% extends "base.sh.j2" %}')
    assert "{% block directives %}" in slurm and "{% block task_index %}" in slurm
    registry = (ROOT / "campaign" / "scheduling" / "backends" / "__init__.py").read_text()
    assert 'register_backend("slurm", "campaign.scheduling.backends.slurm:SlurmBackend")' in registry
    assert "`register_backend(\"pbs\", \"campaign.scheduling.backends.pbs:PbsBackend\")`" in text
    assert "with `MaxArraySize = 4`, so that seven smoke runs make two arrays" in " ".join(
        (DOCS / "cluster.md").read_text().split())
    assert re.search(r"^MaxArraySize=4$", (ROOT / ".ci" / "slurm-up").read_text(), re.M)
    assert "def test_seven_runs_in_two_arrays" in (ROOT / "tests" / "test_slurm_chunks.py").read_text()


def _constants() -> list[str]:
    from physics import grains, linefit, measures
    from postprocess import basal, frames, overlaps, spreading
    return [
        f"h(x) in {grains.BIN_WIDTH_DIAMETERS:g} d bins",
        f"smoothed over {frames.PACKING_SMOOTHING_FRAMES} frames",
        f"over the central {measures.CENTRAL_FRACTION:.0%} of the width",
        f"its {spreading.TRANSIENT_WINDOW}-frame running median is within **{spreading.TRANSIENT_TOLERANCE:.0%}**",
        f"with at least {linefit.MIN_BLOCKS} blocks",
        f"the slopes of {linefit.WINDOWS} independent, non-overlapping windows, sd/√{linefit.WINDOWS}",
        f"| `too_few_frames` | fewer than {spreading.MIN_FRAMES} frames |",
        f"| `poor_fit` | R² below {spreading.MIN_R2:g} |",
        (f"slopes differ by more than {spreading.CURVATURE_SIGMAS:g} standard errors and "
         f"{spreading.MIN_SLOPE_CHANGE:.0%}"),
        f"the grains' volume changed by more than {spreading.MAX_SECTION_DRIFT:.0%}",
        f"the slope is not {spreading.SPREADING_SIGMAS:g} standard errors above 0",
        f"the layer is thinner than {spreading.THIN_LAYER_DIAMETERS:g} d where the fit starts",
        f"overlap by more than {overlaps.OVERLAP_LIMIT_D:.0%} of d (99th percentile)",
        f"over {overlaps.OVERLAP_FRAMES} frames spread over the shaking",
        (f"widened back to at least {basal.MIN_WINDOW_PERIODS} periods (never into the {basal.RELEASE_PERIODS} periods "
         "after the release)"),
        f"\\|V\\| > {basal.SLIDING_THRESHOLD:g} aω",
        f"μ_eff's seed scatter {basal.MU_SEED_SCATTER:g}",
        (f"mean F_z off M g by more than {basal.WEIGHT_TOLERANCE:.0%} or a balance residual above "
         f"{basal.BALANCE_TOLERANCE:.0%}"),
    ]


def test_results_md_quotes_the_analysis_constants():
    text = " ".join((DOCS / "results.md").read_text().split())
    missing = [phrase for phrase in _constants() if phrase not in text]
    assert not missing, f"docs/results.md does not say (or no longer matches the code): {missing}"
