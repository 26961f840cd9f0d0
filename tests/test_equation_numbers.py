"""Equation numbers in code, docs and messages are the paper's tex numbers (issue 11, item 6).

The tex numbers its display equations in order; each is known here by its \\label. A line that
shows one of the paper's formulas and cites an equation number must cite that formula's number, and
no line cites a number the paper does not have.
"""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
TEX = Path("/work/shared/paper/spreading-of-a-granular-droplet.tex")
CITATION = re.compile(r"Eqs?\.\s*\(?(\d+)\)?(?:\s*-\s*\(?(\d+)\)?)?")
#: Formula signatures (as the code writes them) and the tex label of the equation they belong to.
SIGNATURES = {
    r"dW\^3/dt|dW³/dt|its inverse|inverse of": "alpha",
    r"72 S U t": "width",
    r"d_t h = d_x\(U d_x h\^2\)|∂t h = ∂x\(U ∂x h²\)": "diff",
    r"exp\(-H/\(N d\)\)": "mulaw",
    r"zeta\(": "mulaw2",
    r"stop/start": "low",
    r"continuous[- ]sliding": "high",
}
#: The order of the tex's numbered equations (used when the tex is not on this machine).
LABELS = ["dynmodel", "beta", "high", "low", "diff", "scale", "width", "alpha", "mulaw", "mulaw2"]


def _tex_labels() -> list[str]:
    if not TEX.is_file():
        return LABELS
    text = TEX.read_text(encoding="utf-8")
    return re.findall(r"\\begin\{equation\}.*?\\label\{(\w+)\}.*?\\end\{equation\}", text, flags=re.S)


def _tracked_text_files() -> list[Path]:
    out = subprocess.run(["git", "ls-files", "*.py", "*.md", "*.j2", "*.toml"], cwd=REPO, capture_output=True,
                         text=True, check=True).stdout.split()
    return [REPO / name for name in out if not name.startswith("tests/golden/")]


def test_the_label_list_matches_the_tex() -> None:
    assert _tex_labels() == LABELS


def _citations() -> list[tuple[str, int, str, list[int]]]:
    found = []
    for path in _tracked_text_files():
        if path.name == Path(__file__).name:
            continue
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
            numbers = []
            for match in CITATION.finditer(line):
                low = int(match.group(1))
                high = int(match.group(2)) if match.group(2) else low
                numbers.extend(range(low, high + 1))
            if numbers:
                found.append((str(path.relative_to(REPO)), number, line, numbers))
    return found


def test_every_cited_equation_exists_in_the_paper() -> None:
    citations = _citations()
    assert len(citations) > 20  # the scan sees the code base
    wrong = [f"{f}:{n}: {line.strip()}" for f, n, line, numbers in citations
             if any(not 1 <= k <= len(LABELS) for k in numbers)]
    assert not wrong, "\n".join(wrong)


def _nearest_citation(line: str, start: int, end: int) -> list[int] | None:
    """The numbers of the citation that belongs to a formula: the first within 60 characters after
    it, else the last within 25 characters before it."""
    after, before = None, None
    for match in CITATION.finditer(line):
        low = int(match.group(1))
        numbers = list(range(low, int(match.group(2) or low) + 1))
        if match.start() >= end and match.start() - end <= 60 and after is None:
            after = numbers
        elif match.end() <= start and start - match.end() <= 25:
            before = numbers
    return after if after is not None else before


@pytest.mark.parametrize("signature,label", sorted(SIGNATURES.items()))
def test_a_formula_cites_its_own_equation_number(signature: str, label: str) -> None:
    expected = LABELS.index(label) + 1
    seen, wrong = 0, []
    for f, n, line, _ in _citations():
        for match in re.finditer(signature, line):
            numbers = _nearest_citation(line, match.start(), match.end())
            if numbers is None:
                continue
            seen += 1
            if expected not in numbers:
                wrong.append(f"{f}:{n}: cites {numbers}, {label} is Eq. ({expected}): {line.strip()}")
    assert not wrong, "\n".join(wrong)
    assert seen >= 1, f"no line shows {signature!r} beside an equation number: the signature is stale"
