"""How a LIGGGHTS run ended, in one word and a sentence: :func:`judge` decides ``done`` or ``failed``.

Used by :mod:`campaign.running.runner` when LIGGGHTS exits, and by :mod:`campaign.running.recovery` when a run's state
file is damaged or gone and its screen output is all that is left to tell whether it finished.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from campaign.record import RunParameters
from campaign.running.thermo import ThermoTail
from campaign.running.state import DONE, FAILED, MISSING_PROGRAM

#: a run may hold this fraction fewer grains than run.json plans (LIGGGHTS rounds each size class: ~0.5%)
GRAINS_SHORT_TOLERANCE = 0.02
#: the ERROR LIGGGHTS stops with when a grain left the box (thermo_modify lost error)
LOST_ATOMS_ERROR = "Lost atoms"
#: what LIGGGHTS prints when insert/pack could not place the whole mass
INSERTION_WARNING = "Less insertions than requested"
#: exit codes of a launcher (stdbuf, mpirun) that could not find or execute the program it was to start
NOT_STARTED_CODES = {126: "could not be executed", 127: "was not found"}


#: the kinetic energy at the end of settling, in units of M g d (layer mass, gravity, grain diameter), above
#: which the bed is not at rest. Measured (docs/fidelity.md, smoke scene, 4 seeds each): 3e-9 to 2.4e-8 at
#: 0.1-0.35 t_R; the same at 0.5-0.75 t_R but for one seed (3.5e-6, 2.7e-5: a rattling grain); 1.2e-6 to
#: 3.3e-6 at 1.0 t_R and 1.2e-5 to 3.4e-5 at 1.1 t_R in every seed (numerical heating); demo scene 1e-8 to 3e-8
REST_KINETIC_ENERGY_LIMIT = 1e-6
#: the largest kinetic energy while shaking, in units of M (a w)^2 / 2, above which the run blew up
#: (measured 1.1-1.6 when stable: the layer moves with the tray)
SHAKING_KINETIC_ENERGY_LIMIT = 100.0
#: grains were kept in every stability run up to this timestep (Rayleigh times of the smallest grain); at
#: 1.1 t_R one seed of four lost grains, from 1.2 t_R every seed (docs/fidelity.md)
MEASURED_STABLE_TIMESTEP = 1.0


@dataclass(frozen=True)
class RunScales:
    """The numbers of a run's plan that tell a stable run from an unstable one (from run.json)."""

    #: the timestep in Rayleigh times of the smallest grain
    timestep_rayleigh: float
    #: the first step of the shaking: the bed should be at rest just before it
    shake_start_step: int
    #: M g d (J): the energy scale of a bed at rest
    rest_energy_j: float
    #: M (a w)^2 / 2 (J): the kinetic energy of the layer moving with the tray
    drive_energy_j: float

    @classmethod
    def from_run_json(cls, record: Mapping[str, Any]) -> "RunScales | None":
        """The scales of a run.json, or None when it lacks a number (an old or hand-made run.json) or its ``si``
        block is damaged."""
        try:
            derived, si = record["derived"], RunParameters.from_si(record["si"])
            mass = float(derived["insert_mass_kg"])
            return cls(timestep_rayleigh=float(derived["timestep_s"]) / float(derived["rayleigh_time_s"]),
                       shake_start_step=int(derived["shake_start_step"]),
                       rest_energy_j=mass * 9.81 * si.grain_diameter_m,
                       drive_energy_j=0.5 * mass * (si.amplitude_m * float(derived["omega_rad_s"])) ** 2)
        except (KeyError, TypeError, ValueError, ZeroDivisionError):  # a LayoutError of the si block is a ValueError
            return None

    def timestep_words(self) -> str:
        return (f"the timestep is probably too large: run.json plans {self.timestep_rayleigh:.2g} t_R of the smallest "
                f"grain (the stability runs kept every grain up to {MEASURED_STABLE_TIMESTEP:g} t_R and lost grains "
                f"from 1.1 t_R; production stays at or below 0.5 t_R): lower timestep_rayleigh_fraction")


def energy_check(tail: ThermoTail, scales: RunScales) -> tuple[str | None, str | None]:
    """``(cause, None)`` if the kinetic energy blew up while shaking, ``(None, warning)`` if the bed was not at
    rest when the shaking began, else ``(None, None)``; see :data:`REST_KINETIC_ENERGY_LIMIT`."""
    settle = [ke for step, ke in tail.kinetic_energy if step <= scales.shake_start_step]
    shaking = [ke for step, ke in tail.kinetic_energy if step > scales.shake_start_step]
    if shaking and scales.drive_energy_j > 0:
        peak = max(shaking) / scales.drive_energy_j
        if peak > SHAKING_KINETIC_ENERGY_LIMIT:
            return (f"energy blow-up: the kinetic energy reached {peak:.3g} x M (a w)^2 / 2 while shaking (a stable "
                    f"run stays near 1, limit {SHAKING_KINETIC_ENERGY_LIMIT:g}); {scales.timestep_words()}"), None
    if settle and scales.rest_energy_j > 0:
        rest = settle[-1] / scales.rest_energy_j
        if rest > REST_KINETIC_ENERGY_LIMIT:
            return None, (f"the bed was {NOT_AT_REST} when the shaking began: kinetic energy {rest:.2g} x M g d "
                          f"(a settled bed: below {REST_KINETIC_ENERGY_LIMIT:g}; numerical heating from a large "
                          f"timestep, or settle_s too short); {scales.timestep_words()}, or raise settle_s")
    return None, None


#: the words of a done run's warning when its bed was not at rest before shaking (studies.ladder_analysis reads it)
NOT_AT_REST = "not at rest"


@dataclass
class Verdict:
    state: str
    cause: str | None = None
    reason: str | None = None
    grains_lost: int | None = None
    exit_code: int | None = None
    #: CPU seconds (user + system) of LIGGGHTS and the processes it waited for, when known
    cpu_s: float | None = None
    #: what a done run should be read with in mind (the bed not at rest before shaking)
    warnings: list[str] = field(default_factory=list)


def grains_lost(tail: ThermoTail, grains_expected: int | None,
                scales: RunScales | None = None) -> tuple[int, str | None, str | None]:
    """Grains lost after insertion, and the cause and sentence if the grain count fails the run.

    Lost: ``Atoms`` fell below the most grains inserted or seen (docs/run-json.md). Insertion incomplete:
    LIGGGHTS warned ``Less insertions than requested``, or the run holds more than
    :data:`GRAINS_SHORT_TOLERANCE` fewer grains than run.json's ``n_particles`` (rounding alone gives ~0.5%).
    """
    end = tail.grains_end
    if end is None:
        return 0, None, None
    lost = max(0, tail.peak_atoms - end)
    timestep = (scales.timestep_words() if scales is not None else
                "the timestep is probably too large: compare timestep_s with rayleigh_time_s in run.json")
    if lost:
        return lost, "grains_lost", f"lost {lost} of {tail.peak_atoms} grains (Atoms fell to {end}); {timestep}"
    if tail.error_line and LOST_ATOMS_ERROR in tail.error_line:
        phase = ""
        if scales is not None and tail.step is not None:
            phase = " while settling" if tail.step <= scales.shake_start_step else " while shaking"
        return 0, "grains_lost", (f"grains flew out of the simulation box{phase} (LIGGGHTS: {LOST_ATOMS_ERROR}; the "
                                  f"counts it prints there are not the grains' in 3.8); {timestep}")
    short = (grains_expected - end) if grains_expected else 0
    if any(INSERTION_WARNING in w for w in tail.warnings):
        return 0, "insertion_incomplete", (f"insertion incomplete: LIGGGHTS placed {end} of the {grains_expected} "
                                           f"planned grains ({INSERTION_WARNING}), so the layer is not the planned "
                                           f"section; raise the insertion height or lower packing_fraction")
    if grains_expected and short > GRAINS_SHORT_TOLERANCE * grains_expected:
        return 0, "insertion_incomplete", (f"insertion incomplete: {end} grains, {short} fewer than the "
                                           f"{grains_expected} planned (allowed: {GRAINS_SHORT_TOLERANCE:.0%} "
                                           f"fewer); check the insertion region")
    return 0, None, None


def judge(*, exit_code: int, tail: ThermoTail, n_steps: int | None, grains_expected: int | None,
          timeout_s: float | None = None, timed_out: bool = False, stopped_by: str | None = None,
          scales: RunScales | None = None) -> Verdict:
    """Decide ``done`` or ``failed`` (with a cause and a sentence) from how LIGGGHTS ended and what it printed.

    With the run's ``scales`` (run.json), lost grains and an unstable bed are told in Rayleigh times, and the
    kinetic energy is checked (:func:`energy_check`): a blow-up while shaking fails the run (``energy_blowup``),
    a bed not at rest before shaking is a warning of a done run.
    """
    lost, lost_cause, lost_words = grains_lost(tail, grains_expected, scales)
    where = f"at step {tail.step} of {n_steps}" if tail.step is not None else "before its first time step"
    if stopped_by is not None:
        return Verdict(FAILED, "interrupted", f"{stopped_by} {where}", lost)
    if timed_out:
        return Verdict(FAILED, "timeout", f"timeout: stopped after the limit of {timeout_s:g} s {where}", lost)
    if tail.error_line:
        words = f"LIGGGHTS stopped (exit code {exit_code}) {where}: {tail.error_line}"
        if lost_words:
            words = f"{lost_words}; LIGGGHTS stopped (exit code {exit_code}) {where}"
        return Verdict(FAILED, "grains_lost" if lost_cause == "grains_lost" else "error", words, lost)
    if tail.signal_caught:
        return Verdict(FAILED, "interrupted", f"LIGGGHTS caught a SIGINT/SIGTERM that did not come from this "
                                              f"runner and quit {where}", lost)
    if exit_code < 0:
        return Verdict(FAILED, "exit_code", f"LIGGGHTS was killed by signal {-exit_code} {where}", lost)
    if exit_code in NOT_STARTED_CODES and tail.step is None and not tail.loop_steps:
        return Verdict(FAILED, MISSING_PROGRAM, f"not started: the program (liggghts, or mpirun with --ranks) "
                                                f"{NOT_STARTED_CODES[exit_code]} (exit code {exit_code}); fix PATH "
                                                f"or install it (make deps); the run is taken up again by the next "
                                                f"campaign run", lost)
    if exit_code != 0:
        return Verdict(FAILED, "exit_code", f"LIGGGHTS exited with code {exit_code} {where} without an ERROR "
                                            f"line; read screen.txt", lost)
    if lost_cause:
        return Verdict(FAILED, lost_cause, lost_words, lost)
    reached = tail.step if tail.step is not None else tail.loop_steps
    if n_steps is not None and (reached < n_steps or tail.loop_steps < n_steps):
        return Verdict(FAILED, "incomplete", f"LIGGGHTS ended at step {reached} of {n_steps} without an error; "
                                             f"read screen.txt", lost)
    blowup, unsettled = energy_check(tail, scales) if scales is not None else (None, None)
    if blowup:
        return Verdict(FAILED, "energy_blowup", blowup, lost)
    return Verdict(DONE, grains_lost=lost, warnings=[unsettled] if unsettled else [])


__all__ = ["GRAINS_SHORT_TOLERANCE", "INSERTION_WARNING", "LOST_ATOMS_ERROR", "MISSING_PROGRAM", "NOT_AT_REST",
           "REST_KINETIC_ENERGY_LIMIT",
           "RunScales", "SHAKING_KINETIC_ENERGY_LIMIT", "Verdict", "energy_check", "grains_lost", "judge"]
