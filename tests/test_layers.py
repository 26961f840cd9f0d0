"""The layers (docs/architecture.md): physics <- campaign's core <- postprocess <- studies <- the two CLIs (cli/).

The contracts live in pyproject.toml ([tool.importlinter]); ``lint-imports`` checks them here, on this
tree, and on copies of it broken on purpose, so that each contract is shown to fail when an arrow
turns back. physics may import numpy and scipy and the standard library, nothing else.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("physics", "campaign", "postprocess", "studies", "cli")
LINT_IMPORTS = Path(sys.executable).parent / "lint-imports"
LAYERS = "layers: physics <- campaign <- postprocess <- studies <- cli"
CLIS_APART = "the two command lines do not import each other"


def lint_imports(tree: Path) -> subprocess.CompletedProcess[str]:
    """``lint-imports`` on the packages under ``tree`` with the contracts of its pyproject.toml."""
    env = {**os.environ, "PYTHONPATH": str(tree), "NO_COLOR": "1"}
    return subprocess.run([str(LINT_IMPORTS), "--config", str(tree / "pyproject.toml"), "--no-cache"], cwd=tree,
                          env=env, capture_output=True, text=True, timeout=300)


def test_the_tree_keeps_every_import_contract() -> None:
    done = lint_imports(ROOT)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"{LAYERS} KEPT" in done.stdout and f"{CLIS_APART} KEPT" in done.stdout
    assert "Contracts: 2 kept, 0 broken." in done.stdout


@pytest.fixture(scope="module")
def tree_copy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The packages and pyproject.toml copied, to be broken one import at a time."""
    tree = tmp_path_factory.mktemp("tree")
    for package in PACKAGES:
        shutil.copytree(ROOT / package, tree / package, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tree / "pyproject.toml")
    return tree


def lint_imports_with(tree: Path, module: str, line: str) -> subprocess.CompletedProcess[str]:
    """``lint-imports`` on ``tree`` with ``line`` added to ``module`` for the time of the check."""
    path = tree / module
    original = path.read_text(encoding="utf-8")
    path.write_text(original + f"\n{line}\n", encoding="utf-8")
    try:
        return lint_imports(tree)
    finally:
        path.write_text(original, encoding="utf-8")


@pytest.mark.parametrize(("module", "bad_import", "broken"), [
    ("physics/theory.py", "import campaign.errors", LAYERS),                  # physics imports the project
    ("physics/measures.py", "from postprocess import spreading", LAYERS),
    ("campaign/planning/predict.py", "import postprocess.pipeline", LAYERS),  # campaign's core above itself
    ("campaign/scheduling/backends/slurm.py", "import studies", LAYERS),
    ("postprocess/spreading.py", "import studies", LAYERS),                  # postprocess above itself
    ("campaign/running/runner.py", "import cli.campaign", LAYERS),            # a CLI pulled down into the core
    ("postprocess/pipeline.py", "from cli import postprocess", LAYERS),
    ("studies/__init__.py", "import cli.postprocess", LAYERS),
    ("cli/campaign/plan.py", "import cli.postprocess", CLIS_APART),           # CLIs do not import each other
    ("cli/postprocess/profiles.py", "from cli.campaign import run", CLIS_APART),
])
def test_each_contract_breaks_when_an_arrow_turns_back(tree_copy: Path, module: str, bad_import: str,
                                                        broken: str) -> None:
    done = lint_imports_with(tree_copy, module, bad_import)
    assert done.returncode == 1, done.stdout + done.stderr
    assert f"{broken} BROKEN" in done.stdout, done.stdout


@pytest.mark.parametrize(("module", "allowed_import"), [
    ("cli/campaign/plan.py", "import postprocess.pipeline"),   # the CLIs stand on top of every layer
    ("cli/campaign/run.py", "import studies"),
    ("cli/postprocess/campaign.py", "import studies"),
    ("studies/__init__.py", "import postprocess.pipeline"),
])
def test_imports_that_point_down_are_allowed(tree_copy: Path, module: str, allowed_import: str) -> None:
    done = lint_imports_with(tree_copy, module, allowed_import)
    assert done.returncode == 0, done.stdout + done.stderr


_EXTERNAL_IMPORTS = """
import json, sys
import grimp
graph = grimp.build_graph("physics", include_external_packages=True, cache_dir=None)
found = {}
for module in sorted(graph.modules):
    if module == "physics" or module.startswith("physics."):
        for imported in graph.find_modules_directly_imported_by(module):
            top = imported.split(".")[0]
            if top != "physics" and top not in sys.stdlib_module_names:
                found.setdefault(top, []).append(module)
print(json.dumps(found))
"""


def external_imports_of_physics(tree: Path) -> dict[str, list[str]]:
    """Top-level packages imported by the physics under ``tree`` that are neither physics nor the standard
    library (in a fresh interpreter, so that the physics already imported here is not the one looked at)."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    done = subprocess.run([sys.executable, "-c", _EXTERNAL_IMPORTS], cwd=tree, env=env, capture_output=True,
                          text=True, timeout=300, check=True)
    return json.loads(done.stdout)


def test_physics_imports_numpy_and_scipy_only() -> None:
    assert set(external_imports_of_physics(ROOT)) <= {"numpy", "scipy"}


def test_the_numpy_and_scipy_check_sees_another_package(tmp_path: Path) -> None:
    shutil.copytree(ROOT / "physics", tmp_path / "physics", ignore=shutil.ignore_patterns("__pycache__"))
    with (tmp_path / "physics" / "grid.py").open("a", encoding="utf-8") as handle:
        handle.write("\nimport pandas\n")
    found = external_imports_of_physics(tmp_path)
    assert found.pop("pandas") == ["physics.grid"]
    assert set(found) == {"numpy", "scipy"}


def test_every_path_docs_architecture_names_exists() -> None:
    """docs/architecture.md says what lives where: every module and folder it names is there."""
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    named = set(re.findall(r"`((?:physics|campaign|postprocess|studies|cli|templates|tests|docs)/[\w./-]*)`", text))
    assert len(named) > 10
    package = None
    for line in text.splitlines():  # the table's rows name modules relative to the package of the row above
        row = re.match(r"^\| (?:`([\w/]+?)/`)? ?\| ([^|]*) \|", line)
        if row is None:
            continue
        package = row.group(1) or package
        for module in re.findall(r"`([\w/.]+)`", row.group(2)):
            named.add(f"{package}/{module}")
    future = {"campaign/scheduling/backends/pbs.py", "templates/jobs/pbs.sh.j2", "postprocess/readers/<format>.py"}
    missing = sorted(p for p in named - future if not (ROOT / p.rstrip("/")).exists() and "<" not in p)
    assert not missing, missing
