"""Helpers and fixtures of the reliability suite (issue 12): every test of this folder is a probe of the issue.

Each probe failed on the main the issue was filed against (6e8ab9e) and passes since; docs/reliability.md
lists them. The folder has no conftest.py (a second ``conftest`` module would shadow ``tests/conftest.py``
for ``from conftest import ...``): test modules import the fixtures they use from here, and the expensive
campaign is made once per session through :data:`_MADE`.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from cli.campaign import main as campaign_main
from campaign.layout import CampaignLayout
from specs import write_spec

#: a smoke scene that spreads measurably (flag ok): 372 grains, 4 frames per period, 0.3 s of shaking
SPREADING_SMOKE = {"preset": "smoke", "frames_per_period": 4, "shake_s": 0.3, "settle_s": 0.1}
SPREADING_GRID = {"amplitude_mm": [0.39, 0.5], "frequency_hz": [28], "section_mm2": [10]}
#: campaigns made once per session, whichever module asks first
_MADE: dict[str, CampaignLayout] = {}


def copy_campaign(layout: CampaignLayout, folder: Path) -> CampaignLayout:
    """A copy of a campaign folder (times kept, so postprocess sees unchanged dumps as unchanged)."""
    shutil.copytree(layout.root, folder / "camp", copy_function=shutil.copy2)
    return CampaignLayout(folder / "camp")


def dump_fingerprint(layout: CampaignLayout, run_id: str) -> dict[str, tuple[int, int]]:
    """Name -> (size, mtime) of a run's dump files: equal before and after means no dump was rewritten."""
    return {p.name: (p.stat().st_size, p.stat().st_mtime_ns) for p in layout.run(run_id).dump_files()}


def spreading_campaign(factory: pytest.TempPathFactory) -> CampaignLayout:
    """Two smoke runs (a = 0.39 and 0.5 mm) planned, run and postprocessed by the real tools (~20 s), once."""
    if "spreading" not in _MADE:
        from cli.postprocess import main as postprocess_main
        folder = factory.mktemp("spreading")
        spec = write_spec(folder, SPREADING_GRID, **SPREADING_SMOKE)
        assert campaign_main(["plan", str(spec), "--out", str(folder / "camp")]) == 0
        assert campaign_main(["run", str(folder / "camp"), "--jobs", "2"]) == 0
        assert postprocess_main([str(folder / "camp"), "--no-3d"]) == 0
        _MADE["spreading"] = CampaignLayout(folder / "camp")
    return _MADE["spreading"]


@pytest.fixture
def spread(tmp_path_factory: pytest.TempPathFactory, tmp_path: Path) -> CampaignLayout:
    """A fresh copy, for one test, of two finished and postprocessed smoke runs (each with a mu_eff)."""
    return copy_campaign(spreading_campaign(tmp_path_factory), tmp_path)


def rows(layout: CampaignLayout, table: Path | None = None) -> "pd.DataFrame":
    """runs.csv (or ``table``) indexed by run id."""
    import pandas as pd

    return pd.read_csv(table or layout.results_table).set_index("run_id")


def edit_frame(path: Path, edit) -> Path:
    """Rewrite one text dump frame: ``edit(header, atoms, names)`` gets its 9 header lines, its atom lines (each a
    list of cells) and the column names, and returns the new (header, atoms); NUMBER OF ATOMS is left as
    ``edit`` sets it."""
    lines = path.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("ITEM: ATOMS"))
    names = lines[start].split()[2:]
    header, atoms = edit(lines[: start + 1], [line.split() for line in lines[start + 1:]], names)
    path.write_text("\n".join(header + [" ".join(cells) for cells in atoms]) + "\n")
    return path


def results_bytes(layout: CampaignLayout) -> dict[str, bytes]:
    """Every file under results/ (relative path -> bytes)."""
    return {str(p.relative_to(layout.results_dir)): p.read_bytes() for p in sorted(layout.results_dir.rglob("*"))
            if p.is_file()}
