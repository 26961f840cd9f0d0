"""Where the DEM fails, and that the tool says so (docs/fidelity.md, "Stability maps").

Measured on the smoke scene (372 grains): grains are kept up to 1.1 t_R of the smallest grain, but
from 1.0 t_R the bed does not come to rest (kinetic energy 1e-6 to 3e-5 M g d at the end of settling,
4e-9 to 4e-8 at 0.1-0.75 t_R); from 1.2 t_R grains fly out of the box while settling and LIGGGHTS
stops with "Lost atoms: original N current N", whose counts are not the grains'.
"""
from __future__ import annotations

import pytest

from campaign.cli import main
from campaign.layout import CampaignLayout
from campaign.progress import ThermoTail
from campaign.state import DONE, FAILED, read_state
from campaign.verdict import SHAKING_KINETIC_ENERGY_LIMIT, RunScales, judge

LADDER = ('preset = "smoke"\nshake_s = 0.04\n[grid]\namplitude_mm = [0.39]\nfrequency_hz = [28]\nsection_mm2 = [10]\n'
          '[ladder]\ntimestep_rayleigh_fraction = [1.1, 1.3]\nbeyond_limits = ["timestep_rayleigh_fraction"]\n')


@pytest.fixture(scope="module")
def timestep_map(tmp_path_factory: pytest.TempPathFactory) -> CampaignLayout:
    """The smoke scene at 0.2 (the default), 1.1 and 1.3 Rayleigh times, run once."""
    folder = tmp_path_factory.mktemp("timesteps")
    (folder / "ladder.toml").write_text(LADDER)
    assert main(["plan", str(folder / "ladder.toml"), "--out", str(folder / "camp")]) == 0
    main(["run", str(folder / "camp"), "--jobs", "2"])
    return CampaignLayout(folder / "camp")


def _states(layout: CampaignLayout) -> dict[float, object]:
    return {layout.run(r).read_run_json()["si"]["timestep_rayleigh_fraction"]: read_state(layout.run(r))
            for r in layout.run_ids()}


@pytest.mark.liggghts
def test_grains_lost_above_the_stable_timestep_are_reported_in_rayleigh_times(timestep_map):
    lost = _states(timestep_map)[1.3]
    assert (lost.state, lost.cause) == (FAILED, "grains_lost")
    assert lost.reason.startswith("grains flew out of the simulation box while settling")
    assert "run.json plans 1.3 t_R of the smallest grain" in lost.reason
    assert "lower timestep_rayleigh_fraction" in lost.reason


@pytest.mark.liggghts
def test_a_bed_heated_by_its_timestep_is_done_with_a_warning(timestep_map):
    states = _states(timestep_map)
    hot, default = states[1.1], states[0.2]
    assert hot.state == default.state == DONE
    assert default.warnings is None or not any("not at rest" in w for w in default.warnings)
    warning = next(w for w in hot.warnings if "not at rest" in w)
    assert "the bed was not at rest when the shaking began" in warning and "run.json plans 1.1 t_R" in warning


def _tail(tmp_path, lines: list[str]) -> ThermoTail:
    screen = tmp_path / "screen.txt"
    screen.write_text("Step Atoms KinEng\n" + "\n".join(lines) + "\nLoop time of 1 on 1 procs for 2000 steps with "
                      "372 atoms\n")
    tail = ThermoTail(screen)
    tail.poll()
    return tail


SCALES = RunScales(timestep_rayleigh=0.9, shake_start_step=1000, rest_energy_j=1e-8, drive_energy_j=1e-8)


def test_energy_blow_up_while_shaking_fails_the_run(tmp_path):
    # A fake screen: at the timesteps that blow the layer up, LIGGGHTS loses grains first (above), so a
    # blow-up that keeps every grain in the box cannot be made on demand.
    peak = 2 * SHAKING_KINETIC_ENERGY_LIMIT * SCALES.drive_energy_j
    tail = _tail(tmp_path, ["1000 372 1e-20", "1500 372 1e-8", f"2000 372 {peak:g}"])
    verdict = judge(exit_code=0, tail=tail, n_steps=2000, grains_expected=372, scales=SCALES)
    assert (verdict.state, verdict.cause) == (FAILED, "energy_blowup")
    assert verdict.reason.startswith("energy blow-up: the kinetic energy reached 200 x M (a w)^2 / 2 while shaking")
    calm = _tail(tmp_path, ["1000 372 1e-20", "1500 372 1e-8", "2000 372 1.5e-8"])
    assert judge(exit_code=0, tail=calm, n_steps=2000, grains_expected=372, scales=SCALES).state == DONE


@pytest.mark.liggghts
def test_a_done_run_records_the_cpu_seconds_it_cost(timestep_map):
    # CPU time (wait4 of LIGGGHTS) is what the ladder charts: wall time on a loaded machine is not a cost
    for state in _states(timestep_map).values():
        assert state.cpu_s is not None and 0 < state.cpu_s <= state.core_s + 0.5
