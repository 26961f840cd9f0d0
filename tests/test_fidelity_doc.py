"""docs/fidelity.md's ladders, the defaults chosen from them and the cost it states must not drift.

The measured ladders are stored as their ``ladder.csv`` in ``docs/fidelity/<name>.csv`` (with the chart,
``<name>.png``); every table of the page between ``<!-- ladder:<name>:start -->`` and ``...:end -->`` is
made from one of them by :func:`studies.rungs.markdown_table`. Regenerate the tables after replacing a CSV:
CAMPAIGN_REGEN_GOLDEN=1 .venv/bin/python -m pytest tests/test_fidelity_doc.py
"""
from __future__ import annotations

import math
import os
import re
from pathlib import Path

import pandas as pd
import pytest

from campaign.planning.parameters import BY_KEY, PRESETS
from campaign.planning.spec import load_spec
from postprocess.spreading import FLAGS
from campaign.planning.throughput import MEASURED_CURVE
from studies.cost import (EXPERIMENT_DEPTH_M, FIG2_POINT, OLD_DEFAULTS, markdown_cost_block, point_cost,
                          resolved_parameters)
from studies.throughput import markdown_curve_table
from studies.knobs import KNOBS
from studies.rungs import LADDER_COLUMNS, SIGNIFICANCE_SIGMAS, markdown_table

DOCS = Path(__file__).resolve().parents[1] / "docs"
FIDELITY = DOCS / "fidelity.md"
LADDERS = DOCS / "fidelity"
TABLES = LADDERS / "tables"
BLOCK = re.compile(r"(<!-- ladder:(?P<name>[\w-]+):start -->\n)(?P<body>.*?)(<!-- ladder:(?P=name):end -->)", re.S)
DEFAULTS = re.compile(r"<!-- defaults:start -->\n(?P<body>.*?)<!-- defaults:end -->", re.S)
COST = re.compile(r"<!-- cost:start -->(?P<body>.*?)<!-- cost:end -->", re.S)


def _ladders() -> dict[str, pd.DataFrame]:
    return {path.stem: pd.read_csv(path) for path in sorted(LADDERS.glob("*.csv"))}


def test_every_ladder_table_of_the_page_is_made_from_its_stored_ladder():
    text = FIDELITY.read_text(encoding="utf-8")
    if os.environ.get("CAMPAIGN_REGEN_GOLDEN"):
        text = BLOCK.sub(lambda m: m.group(1) + markdown_table(pd.read_csv(LADDERS / f"{m['name']}.csv"))
                         + m.group(4), text)
        FIDELITY.write_text(text, encoding="utf-8")
    blocks = {m["name"]: m["body"] for m in BLOCK.finditer(text)}
    ladders = _ladders()
    assert set(blocks) == set(ladders), "every stored ladder is shown, and every table has its ladder"
    for name, table in ladders.items():
        assert blocks[name] == markdown_table(table), f"docs/fidelity.md's table {name} is not {name}.csv's"
        assert (LADDERS / f"{name}.png").stat().st_size > 10_000, f"the chart of {name} is missing"
        assert f"fidelity/{name}.png" in text


def _troubled(flags: object) -> int:
    """Runs of a rung that failed or ended with an unstable bed (the words of ladder.csv's flags that are no
    spreading flag: grains_lost, not_at_rest, ...)."""
    words = str(flags).split() if isinstance(flags, str) else []
    return sum(int(count) for word, _, count in (w.rpartition(":") for w in words) if word not in FLAGS)


@pytest.mark.parametrize("name", sorted(p.stem for p in LADDERS.glob("*.csv")))
def test_a_stored_ladder_follows_the_ladders_rules(name):
    # what campaign ladder writes (studies/rungs.py): errors against each knob's most faithful rung, significant
    # beyond twice their standard error, the chosen rung the cheapest within the tolerance reached from the
    # reference without a failed or unstable run
    table = pd.read_csv(LADDERS / f"{name}.csv")
    assert list(table.columns) == LADDER_COLUMNS
    for knob, rows in table.groupby("knob", sort=False):
        values = list(rows["value"])
        order = KNOBS[knob].fidelity_order([_typed(knob, v) for v in values])
        by_value = {_typed(knob, v): row for v, (_, row) in zip(values, rows.iterrows())}
        reference = by_value[order[0]]
        assert bool(reference["faithful"]) and rows["faithful"].sum() == 1
        for value, row in by_value.items():
            if math.isfinite(row["mu_eff"]):
                assert row["mu_error"] == pytest.approx(row["mu_eff"] - reference["mu_eff"], abs=2e-6)
                assert row["relative_error"] == pytest.approx(row["mu_error"] / reference["mu_eff"], abs=2e-6)
            sd = row["mu_error_sd"]
            assert bool(row["significant"]) == bool(math.isfinite(sd) and math.isfinite(row["mu_error"])
                                                    and abs(row["mu_error"]) > SIGNIFICANCE_SIGMAS * sd + 1e-9)
        reached = []
        for value in order:
            row = by_value[value]
            if not (math.isfinite(row["relative_error"]) and abs(row["relative_error"]) <= 0.05
                    and _troubled(row["flags"]) == 0):
                break
            if value != "continuum":
                reached.append(value)
        chosen = [v for v, row in by_value.items() if bool(row["chosen"])]
        assert chosen == ([min(reached, key=lambda v: by_value[v]["core_s"])] if reached else [])


def _typed(knob: str, value: object) -> object:
    if knob in BY_KEY and BY_KEY[knob].kind is str or knob == "model":
        return str(value)
    return float(value)  # type: ignore[arg-type]


def _defaults_table() -> list[tuple[str, str, str, str]]:
    """(key, production, demo, evidence) of the page's table of defaults."""
    body = DEFAULTS.search(FIDELITY.read_text(encoding="utf-8"))["body"]
    rows = []
    for line in body.strip().splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        rows.append((cells[0].strip("`"), cells[1], cells[2], cells[3]))
    return rows


def _preset_value(preset: str, key: str) -> object:
    return PRESETS[preset].get(key, BY_KEY[key].default)


def test_the_presets_have_the_defaults_the_page_names():
    rows = _defaults_table()
    assert {key for key, *_ in rows} >= {"youngs_modulus_pa", "timestep_rayleigh_fraction", "slice_width_d",
                                         "size_bins", "frames_per_period", "shake_s", "frame"}
    for key, production, demo, _evidence in rows:
        for preset, shown in (("production", production), ("demo", demo)):
            value = _preset_value(preset, key)
            if BY_KEY[key].kind is str:
                assert shown == value, f"{preset} {key}: the page says {shown}, the preset has {value}"
            else:
                assert float(shown) == pytest.approx(float(value)), f"{preset} {key}: the page says {shown}"


def _throughput_of_the_demo_ladder() -> float:
    """Particle-steps per CPU second of the demo ladder's base rung: the planner's grains x steps of its spec
    (docs/fidelity/demo.toml) over the rung's measured CPU seconds a run (demo.csv)."""
    table = pd.read_csv(LADDERS / "demo.csv")
    base = table[(table["knob"] == "model") & (table["value"] == "dem")].iloc[0]
    spec = load_spec(LADDERS / "demo.toml")
    (params,) = list(spec.grid_runs())
    return point_cost(params, 1.0).particle_steps / float(base["core_s"])


def test_the_cost_of_a_production_point_at_the_experiments_scale_is_the_pages():
    """The page's cost block is what studies.cost prints from the measured curve, each cost at its own size."""
    body = COST.search(FIDELITY.read_text(encoding="utf-8"))["body"]
    assert body.strip() == markdown_cost_block().strip()
    full = point_cost(resolved_parameters(FIG2_POINT), MEASURED_CURVE, EXPERIMENT_DEPTH_M)
    in_slice = point_cost(resolved_parameters(FIG2_POINT), MEASURED_CURVE)
    assert full.throughput == MEASURED_CURVE.at(10_035) and in_slice.throughput == MEASURED_CURVE.at(3_345)
    assert full.core_s == pytest.approx(full.particle_steps / MEASURED_CURVE.at(full.n_particles))


THROUGHPUT = re.compile(r"<!-- throughput:start -->\n(?P<body>.*?)<!-- throughput:end -->", re.S)


def test_the_throughput_table_and_the_ratios_the_page_draws_from_it():
    text = FIDELITY.read_text(encoding="utf-8")
    curve = pd.read_csv(TABLES / "throughput-curve.csv")
    assert THROUGHPUT.search(text)["body"] == markdown_curve_table(curve)
    two = curve[curve["at_once"] == 2].set_index("size")["particle_steps_per_cpu_s"]
    section = text[text.index("### Throughput against the grain count"):text.index("### What a production point")]
    section = " ".join(section.split())
    assert f"the rate falls by a factor of {two['smoke'] / two['large']:.1f}" in section
    assert f"(a factor of {two['demo'] / two['production']:.1f})" in section
    ratios = curve["ratio_to_alone"]
    assert f"at every size ({ratios.min():.2f}–{ratios.max():.2f})" in section
    quiet = pd.read_csv(TABLES / "quiet-throughput.csv")
    quiet_rate = float((quiet["n_particles"] * quiet["n_steps"] / quiet["cpu_s"]).mean())
    demo_quiet = _throughput_of_the_demo_ladder()
    spread = f"{quiet['cpu_s'].min():.0f}–{quiet['cpu_s'].max():.0f} CPU s"
    assert f"on a quiet one (issue 24's two runs, {spread}" in section
    assert f"ran at {quiet_rate / 1e6:.1f}e6 particle-steps" in section
    assert f"the demo at {demo_quiet / 1e6:.2f}e6" in section
    assert f"production scene ({quiet_rate / demo_quiet:.2f}) as this table's ({two['production'] / two['demo']:.2f})" \
        in section
    after = " ".join(text[text.index("<!-- cost:end -->"):text.index("## Stability maps")].split())
    assert f"divide them by about {quiet_rate / two['production']:.1f}" in after
    assert f"{quiet['cpu_s'].min() / 60:.1f}–{quiet['cpu_s'].max() / 60:.1f} core-minutes a run in the slice" in after




def test_the_ladders_base_specs_are_the_scenes_the_page_names():
    for name, preset in (("demo", "demo"), ("smoke", "smoke")):
        spec = load_spec(LADDERS / f"{name}.toml")
        assert spec.preset == preset
        assert {k: spec.fixed[k] for k in OLD_DEFAULTS} == OLD_DEFAULTS
    chosen = load_spec(LADDERS / "demo-defaults.toml")
    assert chosen.fixed["youngs_modulus_pa"] == BY_KEY["youngs_modulus_pa"].default
    assert chosen.fixed["timestep_rayleigh_fraction"] == BY_KEY["timestep_rayleigh_fraction"].default


def test_scene_md_gives_the_defaults_and_the_cost_the_page_does():
    scene = (DOCS / "scene.md").read_text(encoding="utf-8")
    sentence = scene[scene.index("- Soft grains ("):]
    sentence = " ".join(sentence[:sentence.index("\n\n")].split())
    e_mpa = BY_KEY["youngs_modulus_pa"].default / 1e6
    assert f"Soft grains ({e_mpa:g} MPa" in sentence
    assert f"a slice {BY_KEY['slice_width_d'].default:g} d wide" in sentence
    assert f"a timestep of {BY_KEY['timestep_rayleigh_fraction'].default:g} t_R" in sentence
    full = point_cost(resolved_parameters(FIG2_POINT), MEASURED_CURVE, EXPERIMENT_DEPTH_M)
    in_slice = point_cost(resolved_parameters(FIG2_POINT), MEASURED_CURVE)
    quiet = pd.read_csv(TABLES / "quiet-throughput.csv")
    assert (f"A production run ({in_slice.n_particles:,} grains) then costs {in_slice.core_minutes:.1f} core-minutes "
            f"in its slice") in sentence
    assert f"({quiet['cpu_s'].min() / 60:.1f}–{quiet['cpu_s'].max() / 60:.1f} on a quiet one)" in sentence
    assert (f"at least {full.core_minutes / 60:.1f} core-hours at the experiment's full 150 mm depth "
            f"({full.n_particles:,} grains)") in sentence


def _hand_table(header_start: str) -> list[list[str]]:
    """The rows of the page's table whose header begins with ``header_start`` (cells stripped)."""
    lines = FIDELITY.read_text(encoding="utf-8").splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(header_start))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return rows


@pytest.mark.parametrize("header, name, mu_column, cost_column", [
    ("| dt / t_R |", "smoke-timestep", 5, 6), ("| E (Pa) |", "smoke-youngs", 4, 6)])
def test_the_stability_maps_mu_eff_and_cost_are_their_ladders(header, name, mu_column, cost_column):
    table = pd.read_csv(LADDERS / f"{name}.csv")
    rows = table[table["knob"] != "model"]
    by_value = {float(v): row for v, (_, row) in zip(rows["value"], rows.iterrows())}
    checked = 0
    for cells in _hand_table(header):
        if "," in cells[0]:  # "1.2, 1.5, 2, 3": the runs that lost every grain
            assert all(by_value[float(v)]["replicates"] == 0 for v in cells[0].split(","))
            continue
        row = by_value[float(cells[0])]
        mu, _, sd = cells[mu_column].split(" (")[0].partition(" ± ")
        assert float(mu) == pytest.approx(row["mu_eff"], abs=6e-4) and float(sd) == pytest.approx(row["mu_eff_sd"],
                                                                                                  abs=6e-4)
        assert float(cells[cost_column].split(" (")[0]) == pytest.approx(row["core_s"], rel=0.03)
        if name == "smoke-youngs" and cells[5] != "reference":  # "−9.0% (significant)"
            error = float(cells[5].split("%")[0].replace("\u2212", "-")) / 100
            assert error == pytest.approx(row["relative_error"], abs=6e-4)
            assert ("significant" in cells[5]) == bool(row["significant"])
        checked += 1
    assert checked >= 7


def _block(name: str) -> str:
    match = re.search(rf"<!-- {name}:start -->\n(?P<body>.*?)<!-- {name}:end -->", FIDELITY.read_text(encoding="utf-8"),
                      re.S)
    assert match, f"docs/fidelity.md has no {name} block"
    return match["body"]


def _section(title: str) -> str:
    text = FIDELITY.read_text(encoding="utf-8")
    start = text.index(title)
    return " ".join(text[start:text.index("\n### ", start + 1)].split())


def test_the_production_ladders_table_is_its_stored_runs():
    """The partial production ladder: the page's table is rungs_table of the stored runs, its runs' cost is the
    planner's particle-steps at the quiet machine's measured rate, and what the page concludes holds in the table."""
    from studies.partial_ladder import markdown_rungs, rungs_table

    runs = pd.read_csv(TABLES / "production-runs.csv")
    table = rungs_table(runs, "youngs_modulus_pa=5e+07")
    assert _block("production") == markdown_rungs(table, "youngs_modulus_pa=5e+07", 4)
    manifest = pd.read_csv(TABLES / "production-manifest.csv")
    assert set(runs["run_id"]) <= set(manifest["run_id"]) and len(manifest) == 28
    quiet = pd.read_csv(TABLES / "quiet-throughput.csv")
    rate = float((quiet["n_particles"] * quiet["n_steps"] / quiet["cpu_s"]).mean())
    core_hours = float((manifest["n_particles"] * manifest["n_steps"]).sum()) / rate / 3600
    section = _section("### The production scene: 3,345 grains")
    assert f"Its 28 runs cost about {core_hours:.1f} core-hours on a quiet machine" in section
    loaded = float((manifest["n_particles"] * manifest["n_steps"]).sum()) / MEASURED_CURVE.at(3345) / 3600
    assert 1.8 < loaded / core_hours < 2.5  # "twice that on this loaded one"
    base, stiff = (table.set_index("rung").loc[r] for r in ("base", "youngs_modulus_pa=5e+07"))
    assert abs(base["relative_error"]) < 0.05 and not base["significant"]  # "within the ladders' 5%, not beyond"
    assert abs(base["basal_friction"] - stiff["basal_friction"]) < 0.01  # "mu_b is the same on both rungs"
    assert set(table["rung"]) == {"base", "youngs_modulus_pa=5e+07"}  # "the timestep and slice rungs ... not run"


def test_the_size_ladders_table_and_what_the_page_concludes():
    from studies.size_ladder import markdown_size_table

    table = pd.read_csv(TABLES / "size.csv")
    assert _block("size") == markdown_size_table(table)
    rows = table.set_index("box_width_mm")
    assert list(rows.index) == [40.0, 24.0, 16.0, 8.0] and (rows["height0_d"] - 7.5).abs().max() < 1e-9
    section = _section("### The size ladder")
    assert (rows["runs"] == 4).loc[[24.0, 16.0, 8.0]].all()
    for box in (24.0, 16.0):  # "at matched heights ... within the seeds' spread"
        assert not rows.loc[box, "band_significant"]
    assert not rows.loc[16.0, "significant"]
    for box in (24.0, 16.0):
        assert f"{100 * rows.loc[box, 'relative_error']:.1f}".lstrip("-") in section
    twenty_four = rows.loc[24.0]  # "reads 1.5% low, just beyond 2 standard errors"
    assert twenty_four["significant"] and abs(twenty_four["mu_error"]) < 2.5 * twenty_four["mu_error_sd"]
    ratio = rows.loc[40.0, "particle_steps"] / rows.loc[16.0, "particle_steps"]
    assert f"The 16 mm box does it with 1/{ratio:.0f} of the particle-steps" in section
    eight = rows.loc[8.0]
    diameter_mm = eight["section_mm2"] / (8.0 * eight["height0_d"])  # H0 = S / (L d)
    assert f"The 8 mm box ({8.0 / diameter_mm:.0f} d long) reads low" in section
    assert eight["mu_error"] < 0 and eight["significant"] and abs(eight["relative_error"]) < 0.05  # "reads low ..."


def test_the_planners_estimate_of_a_production_run_is_within_20_percent_of_its_measured_cpu():
    """The planner (no campaign runs: the stored curve at the scene's grains) against the production ladder's base
    rung, four seeds run two at once on this machine (docs/fidelity/tables/production-runs.csv)."""
    from campaign.planning.plan import PlanSummary, survey

    spec = load_spec(LADDERS / "production.toml")
    summary = PlanSummary(out_dir=Path("."), runs=[])
    survey(spec, summary, MEASURED_CURVE)
    estimate = summary.totals.core_seconds / summary.totals.runs
    runs = pd.read_csv(TABLES / "production-runs.csv")
    measured = float(runs[runs["rung"] == "base"]["cpu_s"].mean())
    assert len(runs[runs["rung"] == "base"]) == 4
    assert 0.8 < estimate / measured < 1.2, (estimate, measured)
    text = " ".join(FIDELITY.read_text(encoding="utf-8").split())
    assert (f"the planner estimates a production run at {estimate:.0f} CPU s; the production ladder's base rung "
            f"measured {measured:.0f} s a run") in text
    assert f"{estimate / measured:.2f} times, within the 20%" in text
