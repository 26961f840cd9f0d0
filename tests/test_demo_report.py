"""What the demo campaign's report says, from its stored results (tests/data/demo: runs.csv, points.csv and each
run's spreading.csv as `make demo` wrote them): the friction law and the findings are made again here, and what
docs/results.md ("What `make demo` reports now") and docs/scene.md ("The floor's force, on every run") say of the
demo is checked against them. No LIGGGHTS run (tests/test_demo_end_to_end.py makes a fresh demo)."""
from __future__ import annotations

import re
import shutil
from pathlib import Path

import pandas as pd
import pytest

from campaign.layout import CampaignLayout
from datafiles import DEMO_CONTACT_FRICTION, DEMO_RESULTS
from postprocess import comparison
from postprocess.comparison import _range, compare
from postprocess.law.campaign_law import campaign_law, law_document

DOCS = Path(__file__).resolve().parents[1] / "docs"


def demo_findings(layout: CampaignLayout) -> tuple[dict, dict[str, comparison.Finding]]:
    """friction_law.json and the report's findings of a demo campaign folder, by topic (without its parentheses)."""
    table = pd.read_csv(layout.results_table)
    document = law_document(campaign_law(layout, table))
    return document, {f.topic.split(" (")[0]: f for f in compare(table, document, DEMO_CONTACT_FRICTION)}


@pytest.fixture(scope="module")
def stored(tmp_path_factory: pytest.TempPathFactory) -> tuple[pd.DataFrame, dict, dict[str, comparison.Finding]]:
    root = tmp_path_factory.mktemp("demo")
    shutil.copytree(DEMO_RESULTS, root / "results")
    layout = CampaignLayout(root)
    document, findings = demo_findings(layout)
    return pd.read_csv(layout.results_table), document, findings


def documented_verdicts() -> list[tuple[str, str, list[str]]]:
    """The rows of docs/results.md's demo table: finding, verdict, the quoted fragments of what it rests on."""
    text = (DOCS / "results.md").read_text()
    section = text[text.index("What `make demo` reports now"):]
    rows = []
    for line in section.splitlines()[1:]:
        if line.startswith("| ") and not line.startswith("| finding") and not re.match(r"^\|[-| ]+\|$", line):
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows.append((cells[0], cells[1], re.findall(r"`([^`]+)`", cells[2])))
        elif rows and not line.startswith("|"):
            break
    return rows


def test_the_demo_report_gives_the_verdicts_docs_results_md_says(stored):
    _, _, findings = stored
    rows = documented_verdicts()
    assert [r[0] for r in rows] == list(findings), "docs/results.md lists every finding of the demo, in order"
    for topic, verdict, fragments in rows:
        finding = findings[topic]
        assert finding.verdict == verdict, (topic, finding)
        for fragment in fragments:
            assert fragment in f"{finding.dem} {finding.why}", (topic, fragment, finding)
    counts = {v: sum(f.verdict == v for f in findings.values()) for v in ("agrees", "disagrees", "cannot tell")}
    said = f"{counts['agrees']} agrees, {counts['disagrees']} disagree, {counts['cannot tell']} cannot\ntell"
    assert said in (DOCS / "results.md").read_text()


def test_the_demo_has_no_replicates_and_says_the_offset_is_the_seeds_documented_scatter(stored):
    _, document, findings = stored
    noise = document["noise"]
    assert noise["run_scatter_source"] == "seed_scatter_given" and noise["seed_scatter"] == 0.018
    assert noise["run_scatter"] <= 0.018  # the issue: a fitted offset of 0.054 took the sections' difference
    assert "no seed replicates" in findings["thin layers"].why


def test_docs_scene_md_gives_the_stored_demo_s_floor_numbers(stored):
    table, _, findings = stored
    text = " ".join((DOCS / "scene.md").read_text().split())
    paragraph = text[text.index("**The floor's force, on every run.**"):text.index("**Preparation, off by default.**")]
    ok = table[table["basal_flag"].isin(["ok", "disagrees"])]
    slider = findings["the layer as the paper's slider"]
    assert slider.verdict == "agrees" and findings["μ of the spreading as the floor's friction"].verdict == "disagrees"
    expected = [f"μ_b is {_range(ok['basal_friction'])}", f"the layer slides {_range(100 * ok['sliding_fraction'], 3)}%",
                f"μ_eff is {_range(ok['mu_eff'] / ok['basal_friction'])} × μ_b",
                f"mean F_z {_range(ok['basal_fz_over_weight'], 4)} M g",
                f"a residual of {_range(100 * ok['basal_balance_rms'], 2)}% of F_x"]
    fractions = re.search(r"Γ/μ_b \(the floor's friction μ_b = [^)]*\) (\S+)%, the slider at Γ/μ_eff (\S+)%", slider.dem)
    expected += [f"Γ/μ_b {fractions.group(1)}%", f"would slide {fractions.group(2)}%"]
    for fragment in expected:
        assert fragment in paragraph, fragment
    assert (ok["basal_flag"] == "disagrees").all() and "every flag is `disagrees`" in paragraph


def test_docs_results_md_gives_the_comparison_s_rules():
    text = " ".join((DOCS / "results.md").read_text().split())
    assert (f"agree within {comparison.SIGMAS:g} standard errors and disagree beyond {comparison.APART_SIGMAS:g}"
            in text)
    assert f"probability above {comparison.P_AGREE:.2g} agrees, below {comparison.P_APART:.2g} disagrees" in text
    assert f"within {comparison.SLIDING_FRACTION_ERROR:g}, what a sampled Coulomb block gives" in text
