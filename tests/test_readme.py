"""The README's spec reference is generated from campaign.planning.parameters and must not drift.

Regenerate: CAMPAIGN_REGEN_GOLDEN=1 .venv/bin/python -m pytest tests/test_readme.py
"""
from __future__ import annotations

import os
import re
from pathlib import Path

from campaign.planning.parameters import PARAMETERS
from campaign.planning.spec import parameter_reference_markdown

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCK = re.compile(r"(<!-- spec-reference:start -->\n)(.*?)(<!-- spec-reference:end -->)", re.S)


def test_readme_spec_reference_is_current():
    text = README.read_text()
    table = parameter_reference_markdown()
    if os.environ.get("CAMPAIGN_REGEN_GOLDEN"):
        README.write_text(BLOCK.sub(lambda m: m.group(1) + table + m.group(3), text))
        text = README.read_text()
    assert BLOCK.search(text).group(2) == table
    for p in PARAMETERS:
        assert f"`{p.key}`" in text


def test_readme_names_the_two_commands():
    text = README.read_text()
    assert "make demo" in text and "make test" in text


def test_readme_names_the_debian_packages_the_makefile_installs():
    said = re.search(r"Debian packages \((.*?)\) are installed only when", README.read_text(), re.S).group(1)
    makefile = (README.parent / "Makefile").read_text()
    pairs = re.search(r"^DEBS := (.*?)\nDOCS := (.*?)\n", makefile, re.M | re.S)
    installed = {pair.split(":")[-1] for pair in " ".join(pairs.groups()).replace("\\", " ").split()}
    assert set(re.findall(r"`([\w.-]+)`", said)) == installed


def test_readme_python_version_and_ci_entry_point():
    import tomllib
    project = tomllib.loads((README.parent / "pyproject.toml").read_text())["project"]
    assert "Python ≥ 3.11" in README.read_text() and project["requires-python"] == ">=3.11"
    ci = (README.parent / ".ci" / "run").read_text()
    assert re.search(r"^exec make test\b", ci, re.M), "the README: `.ci/run` calls `make test`"


def test_readme_minimal_spec_plans_and_its_run_id_is_the_example():
    """'A spec needs only a [grid]': the README's spec plans with every other key at its default, and its
    a = 0.39 mm run has the id the README shows (a new default changes the hash: write the new id there)."""
    import tomllib

    from campaign.planning.plan import build_runs
    from campaign.planning.spec import parse_spec
    text = README.read_text()
    block = re.search(r"A spec needs only a `\[grid\]`.*?```toml\n(.*?)```", text, re.S).group(1)
    spec = parse_spec(tomllib.loads(block))
    ids = [r.run_id for r in build_runs(spec, spec_sha="0" * 64, ligg_version="LIGGGHTS-PUBLIC 3.8.0")]
    example = re.search(r"`run_id`s read like `([^`]+)` \(the spec above\)", text).group(1)
    assert example in ids, f"the README's example run id is {example}; the spec above plans {ids}"


def test_readme_init_writes_every_key_with_its_unit_and_range(tmp_path):
    """'campaign init --preset demo --out my.toml: a commented example spec: every key, its unit and range'."""
    import tomllib

    from cli.campaign import main
    from campaign.planning.spec import PRESET_NAMES
    assert "campaign init --preset demo --out my.toml     # a commented example spec: every key, its unit and range" \
        in README.read_text()
    for preset in PRESET_NAMES:
        path = tmp_path / f"{preset}.toml"
        assert main(["init", "--preset", preset, "--out", str(path)]) == 0
        text = path.read_text()
        for p in PARAMETERS:
            comment = next((line for line in text.splitlines() if line.startswith("# ") and
                            (f"allowed {p.range_text()}" in line)), None)
            assert comment, f"{preset}: no range for {p.key}"
            assert not p.unit or f"[{p.unit}]" in comment, f"{preset}: no unit for {p.key}"
            assert re.search(rf"^(# )?{p.key} = ", text, re.M), f"{preset}: {p.key} is not in the example"
        assert tomllib.loads(text)["preset"] == preset


def test_results_md_lists_the_campaign_figures_postprocess_draws():
    from postprocess.figures.paper import FIGURES
    results = (README.parent / "docs" / "results.md").read_text()
    bullet = re.search(r"^- `figures/`: (.*?)^- ", results, re.S | re.M).group(1)
    named = re.findall(r"\b(\d[a-d](?:-[a-d])?) \(", bullet)
    assert ["fig" + n.replace("-", "") for n in named] == list(FIGURES), named
    assert "PNG and SVG" in bullet


def test_readme_links_every_page_of_docs_and_each_exists():
    text = README.read_text()
    linked = set(re.findall(r"\]\((docs/[\w.-]+)\)", text))
    pages = {f"docs/{p.name}" for p in (README.parent / "docs").glob("*.md")}
    assert pages <= linked, f"docs pages the README does not link: {sorted(pages - linked)}"
    assert all((README.parent / path).is_file() for path in linked)


def test_readme_first_screen_says_what_the_tool_does_and_gives_the_two_commands():
    first_screen = "\n".join(README.read_text().splitlines()[:40])
    assert "make demo" in first_screen and "make test" in first_screen
    assert "campaign plan" in first_screen and "postprocess" in first_screen


def test_readme_python_quick_start_plans_with_the_api(tmp_path, monkeypatch):
    """The README's notebook lines: Campaign.plan plans the spec dict as `campaign plan` would (the rest, submit,
    wait and the results, is docs/example.ipynb's, run by tests/test_notebook.py)."""
    block = re.search(r"```python\n(.*?)```", README.read_text(), re.S).group(1)
    planning = block[:block.index("camp.submit")]
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(planning, namespace)
    camp = namespace["camp"]
    assert len(camp.run_ids) == 2 and (tmp_path / "my-campaign" / "manifest.csv").is_file()
    for name in ("submit", "postprocess", "runs", "follow", "friction_law", "frames"):
        assert hasattr(type(camp), name), name
    assert ".states()" in block and ".cancel()" in block
