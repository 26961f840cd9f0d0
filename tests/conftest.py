"""Shared fixtures. Keep this small: helpers belong to the test module that uses them.

``smoke_campaign`` plans a short smoke campaign with the real planner; ``finished_campaign`` is one
such campaign run once per session (2 jobs, one deck with an unknown command, one with a timestep
20x too large), shared by the runner, status and throughput tests that only read it. ``frames_campaign`` is
three seeds of one smoke point in each frame, run once per session for the frame and basal-force tests.
"""
from __future__ import annotations

import re
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from cli.campaign import main
from campaign.layout import CampaignLayout
from campaign.running.runner import stop_orphan
from campaign.running.recovery import read_state
from specs import write_spec
from slurm_fixture import slurm_cluster  # noqa: F401  (the session's one-node SLURM for @pytest.mark.slurm)

#: the shortest smoke runs that still settle, release and shake: about 35k steps of 372 grains (~3 s)
SHORT_SMOKE = {"preset": "smoke", "settle_s": 0.02, "shake_s": 0.04}


def plan_smoke(folder: Path, amplitudes_mm: list[float], **keys: float | str) -> CampaignLayout:
    """Plan one smoke run per amplitude into ``folder/camp`` with ``campaign plan``."""
    folder.mkdir(parents=True, exist_ok=True)
    grid = {"amplitude_mm": amplitudes_mm, "frequency_hz": [28], "section_mm2": [10]}
    spec = write_spec(folder, grid, **{**SHORT_SMOKE, **keys})
    assert main(["plan", str(spec), "--out", str(folder / "camp")]) == 0
    return CampaignLayout(folder / "camp")


def break_with_unknown_command(layout: CampaignLayout, run_id: str) -> None:
    """Put a command LIGGGHTS does not know before the first ``run`` of the planned deck."""
    deck = layout.run(run_id).deck
    deck.write_text(deck.read_text().replace("\nrun ", "\nnot_a_liggghts_command 1\nrun ", 1))


def scale_timestep(layout: CampaignLayout, run_id: str, factor: float) -> None:
    """Multiply the deck's ``timestep`` by ``factor`` (x20 is far above the Rayleigh limit: grains fly off)."""
    deck = layout.run(run_id).deck
    text, n = re.subn(r"^timestep (\S+)$", lambda m: f"timestep {float(m.group(1)) * factor:.6g}",
                      deck.read_text(), flags=re.M)
    assert n == 1
    deck.write_text(text)


@pytest.fixture
def smoke_campaign(tmp_path: Path) -> Iterator[Callable[..., CampaignLayout]]:
    """``smoke_campaign([0.3, 0.39])`` plans those amplitudes into a fresh folder.

    Afterwards, LIGGGHTS processes that a killed runner of a failed test left behind are stopped.
    """
    planned: list[CampaignLayout] = []

    def plan(amplitudes_mm: list[float], **keys: float | str) -> CampaignLayout:
        planned.append(plan_smoke(tmp_path, amplitudes_mm, **keys))
        return planned[-1]

    yield plan
    for layout in planned:
        for run_id in layout.run_ids():
            stop_orphan(read_state(layout.run(run_id)), grace_s=1.0)


@pytest.fixture(scope="session")
def finished_campaign(tmp_path_factory: pytest.TempPathFactory) -> tuple[CampaignLayout, int, dict[str, str]]:
    """Four smoke runs through ``campaign run --jobs 2``: two good, ``unknown`` and ``exploding`` broken.

    Returns the layout, the exit code and the run ids by role (``good``, ``good2``, ``unknown``, ``exploding``).
    """
    layout = plan_smoke(tmp_path_factory.mktemp("finished"), [0.3, 0.39, 0.5, 0.6])
    ids = layout.run_ids()
    roles = {"good": ids[0], "unknown": ids[1], "exploding": ids[2], "good2": ids[3]}
    break_with_unknown_command(layout, roles["unknown"])
    scale_timestep(layout, roles["exploding"], 20.0)
    code = main(["run", str(layout.root), "--jobs", "2", "--allow-edited"])  # two decks broken on purpose
    return layout, code, roles


#: the smoke scene of the frame comparison (notes: issue11-findings.md section 2): 7 periods, tails that never reach
#: the end walls, 4 frames per period (every 4th stroboscopic), three seeds per frame
FRAMES_SCENE = {"preset": "smoke", "shake_s": 0.25, "tray_length_mm": 40.0, "frames_per_period": 4}
FRAMES_GRID = {"amplitude_mm": [0.39], "frequency_hz": [28], "section_mm2": [10], "seed": [0, 1, 2],
               "frame": ["tray", "lab"]}


@pytest.fixture(scope="session")
def frames_campaign(tmp_path_factory: pytest.TempPathFactory) -> CampaignLayout:
    """The smoke point a = 0.39 mm, f = 28 Hz in both frames, seeds 0-2, through ``campaign run --jobs 2`` (~1 min
    of CPU: six runs of 372 grains and 113k steps)."""
    folder = tmp_path_factory.mktemp("frames")
    spec = write_spec(folder, FRAMES_GRID, **FRAMES_SCENE)
    assert main(["plan", str(spec), "--out", str(folder / "camp")]) == 0
    layout = CampaignLayout(folder / "camp")
    assert main(["run", str(layout.root), "--jobs", "2"]) == 0
    return layout
