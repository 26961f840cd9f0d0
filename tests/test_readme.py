"""The README's spec reference is generated from campaign.parameters and must not drift.

Regenerate: CAMPAIGN_REGEN_GOLDEN=1 .venv/bin/python -m pytest tests/test_readme.py
"""
from __future__ import annotations

import os
import re
from pathlib import Path

from campaign.parameters import PARAMETERS
from campaign.spec import parameter_reference_markdown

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
