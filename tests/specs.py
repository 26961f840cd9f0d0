"""Small spec files for tests (imported by test modules; pytest puts tests/ on sys.path)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import tomli_w

PAPER_GRID = {"amplitude_mm": [0.25, 0.39], "frequency_hz": [28], "section_mm2": [90]}
SMOKE_GRID = {"amplitude_mm": [0.39], "frequency_hz": [28], "section_mm2": [10]}


def write_spec(folder: Path, grid: dict[str, list[Any]] | None = None, name: str = "spec.toml",
               **keys: Any) -> Path:
    """Write a spec with ``keys`` at the top level and ``grid`` (default: the smoke grid) as [grid]."""
    doc: dict[str, Any] = dict(keys)
    doc["grid"] = grid if grid is not None else SMOKE_GRID
    path = Path(folder) / name
    path.write_text(tomli_w.dumps(doc))
    return path
