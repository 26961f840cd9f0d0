"""Where the DEM fails, and that the tool says so (docs/fidelity.md, "Stability maps").

Measured on the smoke scene (372 grains, 4 seeds per timestep): every grain is kept up to 1.0 t_R of the
smallest grain, one seed of four loses grains at 1.1 t_R and every seed from 1.2 t_R, while settling, when
LIGGGHTS stops with "Lost atoms: original N current N", whose counts are not the grains'. From 1.0 t_R the
bed does not come to rest (kinetic energy 1.2e-6 to 3.4e-5 M g d at the end of settling, 3e-9 to 2.4e-8 at
0.1-0.35 t_R). Seed 0 keeps its grains at 1.1 t_R (LIGGGHTS on one rank repeats a run exactly).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from cli.campaign import main
from campaign.layout import CampaignLayout
from campaign.planning.parameters import BY_KEY
from campaign.record import RunRecord
from campaign.running.thermo import ThermoTail
from campaign.running.state import DONE, FAILED
from campaign.running.recovery import read_state
from campaign.running.verdict import SHAKING_KINETIC_ENERGY_LIMIT, RunScales, judge

#: the modulus of the stability map (docs/fidelity/smoke.toml): at 2e6 Pa seed 0 loses grains at 1.1 t_R too
LADDER = ('preset = "smoke"\nshake_s = 0.04\nyoungs_modulus_pa = 5e6\n[grid]\namplitude_mm = [0.39]\nfrequency_hz = [28]\nsection_mm2 = [10]\n'
          '[ladder]\ntimestep_rayleigh_fraction = [1.1, 1.3]\nbeyond_limits = ["timestep_rayleigh_fraction"]\n')


@pytest.fixture(scope="module")
def timestep_map(tmp_path_factory: pytest.TempPathFactory) -> CampaignLayout:
    """The smoke scene at the default timestep (0.35 t_R), 1.1 and 1.3 Rayleigh times, run once."""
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
    hot, default = states[1.1], states[BY_KEY["timestep_rayleigh_fraction"].default]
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


@pytest.mark.parametrize("ratio", [0.9, 0.99, 1.0, 1.01, 1.1, 1.5, 2.0])
def test_continuum_step_map_the_checkerboard_grows_as_one_minus_twice_the_step_ratio(ratio):
    # The explicit scheme's limit dt_max = dx^2 / (4 U h_max): the checkerboard mode of a flat layer is multiplied
    # by |1 - 2 dt/dt_max| per step (docs/fidelity.md), so it decays below the limit and grows above it, and the
    # prediction says so (blew_up) once the maximum principle breaks.
    from physics import continuum
    from physics.grid import cell_centres
    from physics.theory import spreading_coefficient_m_s
    amplitude_m, frequency_hz, mu, h0, steps = 0.39e-3, 28.0, 0.6, 2e-3, 20
    x = cell_centres(0.02, 64)
    sign = (-1.0) ** np.arange(x.size)
    h = h0 * (1 + 1e-10 * sign)
    limit = continuum.stable_time_step_s(x[1] - x[0], float(spreading_coefficient_m_s(mu, amplitude_m, frequency_hz)),
                                         float(h.max()))
    prediction = continuum.spread(x, h, [0.0, steps * ratio * limit * (1 - 1e-12)], amplitude_m, frequency_hz, mu,
                                  stability_control=False, time_step_s=ratio * limit)
    assert prediction.steps == steps
    inner = slice(8, 56)  # away from the closed ends
    checkerboard = np.mean((prediction.height_m[-1][inner] - h0) * sign[inner]) / h0
    assert abs(checkerboard / 1e-10) ** (1 / steps) == pytest.approx(abs(1 - 2 * ratio), abs=1e-3)
    assert prediction.blew_up == (ratio >= 1.1)  # at 1.01 the mode grows 1.5x in 20 steps: below round-off
    controlled = continuum.spread(x, h, [0.0, steps * ratio * limit], amplitude_m, frequency_hz, mu,
                                  time_step_s=ratio * limit)
    assert not controlled.blew_up and controlled.height_m.max() <= h.max()


SOFT = ('preset = "smoke"\nshake_s = 0.04\n[grid]\namplitude_mm = [0.39]\nfrequency_hz = [28]\nsection_mm2 = [10]\n'
        '[ladder]\nyoungs_modulus_pa = [1e4]\nbeyond_limits = ["youngs_modulus_pa"]\n')


@pytest.fixture(scope="module")
def modulus_map(tmp_path_factory: pytest.TempPathFactory) -> CampaignLayout:
    """The smoke scene at the default modulus (2e6 Pa) and at 1e4 Pa (below the production floor of 1e5 Pa), run
    once."""
    folder = tmp_path_factory.mktemp("moduli")
    (folder / "ladder.toml").write_text(SOFT)
    assert main(["plan", str(folder / "ladder.toml"), "--out", str(folder / "camp")]) == 0
    assert main(["run", str(folder / "camp"), "--jobs", "2"]) == 0
    return CampaignLayout(folder / "camp")


@pytest.mark.liggghts
def test_grains_softer_than_the_production_floor_overlap_by_percents_and_are_reported(modulus_map):
    from postprocess.overlaps import OVERLAP_LIMIT_D, run_overlaps
    overlaps = {}
    for run_id in modulus_map.run_ids():
        paths = modulus_map.run(run_id)
        si = RunRecord.read(paths).parameters
        overlaps[si.youngs_modulus_pa] = run_overlaps(paths.dump_files(), si)
    soft, default = overlaps[1e4], overlaps[BY_KEY["youngs_modulus_pa"].default]
    # measured (docs/fidelity.md): p99 4.7% of d at 1e4 Pa, 0.33% at 2e6 Pa
    assert soft.p99_d > 1.5 * OVERLAP_LIMIT_D and default.p99_d < 0.25 * OVERLAP_LIMIT_D
    assert soft.soft and not default.soft and default.words() == ""
    assert soft.words().startswith("soft contacts: 1% of the grain contacts overlap by more than")
    assert "raise youngs_modulus_pa" in soft.words()


def test_near_the_threshold_the_slope_is_lost_in_its_noise_but_the_friction_is_pinned_by_gamma():
    # the inversion of Eq. (8) as Gamma/mu -> 1 at a fixed slope noise (3% of the slope at Gamma/mu = 1.8, the
    # demo's): the slope's relative error grows without bound, the error bar of mu does not (docs/fidelity.md)
    from physics.theory import dmu_dslope, gamma, slope_from_mu
    section_m2, frequency_hz, amplitude_m = 24e-6, 28.0, 0.39e-3
    big_gamma = float(gamma(amplitude_m, frequency_hz))
    noise = 0.03 * float(slope_from_mu(big_gamma / 1.8, section_m2, frequency_hz, amplitude_m))
    relative_slope_error, relative_bar = {}, {}
    for ratio in (3.0, 1.8, 1.3, 1.1, 1.05, 1.02):
        mu = big_gamma / ratio
        slope = float(slope_from_mu(mu, section_m2, frequency_hz, amplitude_m))
        relative_slope_error[ratio] = noise / slope
        relative_bar[ratio] = abs(float(dmu_dslope(slope, section_m2, frequency_hz, amplitude_m))) * noise / mu
    assert relative_slope_error[1.02] > 20 * relative_slope_error[1.8]  # 0.79 against 0.03
    # the bar: 0.8% at Gamma/mu = 3, 2.0% at 1.8, then falling slowly to 1.6% at 1.02
    assert all(0.005 < bar < 0.025 for bar in relative_bar.values())
    assert relative_bar[1.02] < relative_bar[1.3] < relative_bar[1.8]


def test_a_slope_lost_in_its_noise_is_reported_with_the_bounds_of_mu():
    from physics.theory import gamma, mu_from_slope
    from postprocess.spreading import analyse_spreading
    rng = np.random.default_rng(11)
    amplitude_m, frequency_hz, section_m2 = 0.25e-3, 28.0, 10e-6
    t = np.linspace(0.0, 0.25, 30)
    w3 = 0.012**3 + 2e-7 * t + np.cumsum(4e-8 * rng.standard_normal(t.size))  # a faint slope in integrated noise
    result = analyse_spreading(t, np.cbrt(w3), np.full(t.size, 1e-3), np.zeros(t.size), section_m2, amplitude_m,
                               frequency_hz, noise="integrated")
    assert result.flag == "no_spreading" and math.isnan(result.mu_eff)
    upper = result.line.slope + 2 * result.line.slope_stderr
    low = float(mu_from_slope(upper, section_m2, frequency_hz, amplitude_m))
    assert f"mu_eff >= {low:.3f} (the friction of the slope 2 standard errors up)" in result.reason
    assert f"up to Gamma = {float(gamma(amplitude_m, frequency_hz)):.3f} where spreading stops" in result.reason


def test_a_layer_one_or_two_grains_deep_gets_no_friction():
    from postprocess.spreading import THIN_LAYER_DIAMETERS, analyse_spreading
    d, amplitude_m, frequency_hz, section_m2 = 300e-6, 0.39e-3, 28.0, 10e-6
    t = np.linspace(0.0, 0.25, 30)
    width = np.cbrt(0.012**3 + 3e-5 * t)
    for height_d, flag in ((1.5, "thin_layer"), (3.0, "ok")):
        result = analyse_spreading(t, width, np.full(t.size, height_d * d), np.zeros(t.size), section_m2,
                                   amplitude_m, frequency_hz, grain_diameter_m=d)
        assert result.flag == flag
        assert math.isnan(result.mu_eff) == (height_d < THIN_LAYER_DIAMETERS)
    assert "the layer is 1.50 d thick where the fit starts (below 2 d)" in analyse_spreading(
        t, width, np.full(t.size, 1.5 * d), np.zeros(t.size), section_m2, amplitude_m, frequency_hz,
        grain_diameter_m=d).reason


def test_a_rebuilt_state_is_judged_with_the_energy_checks_too(tmp_path):
    # A done run whose state.json is damaged is judged again from its screen output (campaign.running.recovery): a
    # blow-up that the runner would have failed as energy_blowup must not come back as done
    import json

    from campaign.layout import CampaignLayout
    from campaign.running.recovery import rebuild_state
    from campaign.running.state import DAMAGED

    paths = CampaignLayout(tmp_path).run("r")
    paths.dumps.mkdir(parents=True)
    (paths.dumps / "dump.2000.txt").write_text("ITEM: TIMESTEP\n2000\n")
    mass, d, a, omega = 1e-6, 3e-4, 3.9e-4, 175.9
    paths.run_json.write_text(json.dumps({
        "si": {"grain_diameter_m": d, "amplitude_m": a},
        "derived": {"n_steps": 2000, "n_particles": 372, "insert_mass_kg": mass, "timestep_s": 1e-6,
                    "rayleigh_time_s": 2e-6, "shake_start_step": 1000, "omega_rad_s": omega}}))
    drive = 0.5 * mass * (a * omega) ** 2
    for peak, expected in ((2 * SHAKING_KINETIC_ENERGY_LIMIT * drive, DAMAGED), (1.2 * drive, DONE)):
        paths.screen.write_text("Step Atoms KinEng\n1000 372 1e-20\n1500 372 1e-9\n"
                                f"2000 372 {peak:g}\nLoop time of 1 on 1 procs for 2000 steps with 372 atoms\n")
        state = rebuild_state(paths, "state.json is damaged")
        assert state.state == expected, state.reason
        if expected == DAMAGED:
            assert "energy blow-up" in state.reason
