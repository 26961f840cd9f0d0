"""docs/example.ipynb runs, and its numbers are the CLI's: the notebook's campaign (studies.api) against the same
spec through `campaign plan`, `campaign run` and `postprocess` in another folder (the real binary, smoke scene;
serial LIGGGHTS runs of the same deck give the same numbers)."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from cli.campaign import main as campaign_main
from cli.postprocess import main as postprocess_main
from specs import write_spec

NOTEBOOK = Path(__file__).resolve().parents[1] / "docs" / "example.ipynb"


def run_notebook(path: Path, env_folder: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    """Execute every code cell of the notebook in one namespace, as a kernel would, and return the namespace."""
    monkeypatch.setenv("CAMPAIGN_NOTEBOOK_DIR", str(env_folder))
    notebook = json.loads(path.read_text(encoding="utf-8"))
    assert notebook["nbformat"] == 4
    namespace: dict[str, Any] = {"__name__": "__notebook__"}
    for number, cell in enumerate(notebook["cells"]):
        if cell["cell_type"] == "code":
            exec(compile("".join(cell["source"]), f"{path.name} cell {number}", "exec"), namespace)
    return namespace


@pytest.mark.liggghts
def test_the_example_notebook_runs_and_its_numbers_are_the_clis(tmp_path, monkeypatch):
    namespace = run_notebook(NOTEBOOK, tmp_path / "nb", monkeypatch)
    states, runs, grains = namespace["states"], namespace["runs"], namespace["grains"]
    assert set(states.values()) == {"done"} and len(states) == 2
    assert grains > 300  # the smoke layer's grains in the first frame
    assert namespace["law"]["level"]
    spec = namespace["spec"]
    grid = spec["grid"]
    keys = {k: v for k, v in spec.items() if k != "grid"}
    cli_dir = tmp_path / "cli"
    cli_dir.mkdir()
    assert campaign_main(["plan", str(write_spec(cli_dir, grid, **keys)), "--out", str(cli_dir / "camp")]) == 0
    assert campaign_main(["run", str(cli_dir / "camp"), "--jobs", "2"]) == 0
    assert postprocess_main([str(cli_dir / "camp"), "--no-3d"]) == 0
    cli = pd.read_csv(cli_dir / "camp" / "results" / "runs.csv").set_index("run_id")
    notebook = runs.set_index("run_id")
    assert sorted(cli.index) == sorted(notebook.index)  # the same runs, by id
    for column in ("mu_eff", "mu_eff_stderr", "w3_slope_m3_s", "basal_friction"):
        assert notebook.loc[cli.index, column].to_numpy() == pytest.approx(cli[column].to_numpy(), rel=1e-9), column
    assert (notebook["state"] == "done").all() and notebook["mu_eff"].between(0.3, 1.2).all()
