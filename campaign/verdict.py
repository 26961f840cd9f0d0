"""How a LIGGGHTS run ended, in one word and a sentence: :func:`judge` decides ``done`` or ``failed``.

Used by :mod:`campaign.runner` when LIGGGHTS exits, and by :mod:`campaign.recovery` when a run's state
file is damaged or gone and its screen output is all that is left to tell whether it finished.
"""
from __future__ import annotations

from dataclasses import dataclass

from campaign.progress import ThermoTail
from campaign.state import DONE, FAILED, MISSING_PROGRAM

#: a run may hold this fraction fewer grains than run.json plans (LIGGGHTS rounds each size class: ~0.5%)
GRAINS_SHORT_TOLERANCE = 0.02
#: what LIGGGHTS prints when insert/pack could not place the whole mass
INSERTION_WARNING = "Less insertions than requested"
#: exit codes of a launcher (stdbuf, mpirun) that could not find or execute the program it was to start
NOT_STARTED_CODES = {126: "could not be executed", 127: "was not found"}


@dataclass
class Verdict:
    state: str
    cause: str | None = None
    reason: str | None = None
    grains_lost: int | None = None
    exit_code: int | None = None


def grains_lost(tail: ThermoTail, grains_expected: int | None) -> tuple[int, str | None, str | None]:
    """Grains lost after insertion, and the cause and sentence if the grain count fails the run.

    Lost: ``Atoms`` fell below the most grains inserted or seen (docs/run-json.md). Insertion incomplete:
    LIGGGHTS warned ``Less insertions than requested``, or the run holds more than
    :data:`GRAINS_SHORT_TOLERANCE` fewer grains than run.json's ``n_particles`` (rounding alone gives ~0.5%).
    """
    end = tail.grains_end
    if end is None:
        return 0, None, None
    lost = max(0, tail.peak_atoms - end)
    if lost:
        return lost, "grains_lost", (f"lost {lost} of {tail.peak_atoms} grains (Atoms fell to {end}); the "
                                     f"timestep is probably too large: compare timestep_s with rayleigh_time_s "
                                     f"in run.json")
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
          timeout_s: float | None = None, timed_out: bool = False, stopped_by: str | None = None) -> Verdict:
    """Decide ``done`` or ``failed`` (with a cause and a sentence) from how LIGGGHTS ended and what it printed."""
    lost, lost_cause, lost_words = grains_lost(tail, grains_expected)
    where = f"at step {tail.step} of {n_steps}" if tail.step is not None else "before its first time step"
    if stopped_by is not None:
        return Verdict(FAILED, "interrupted", f"{stopped_by} {where}", lost)
    if timed_out:
        return Verdict(FAILED, "timeout", f"timeout: stopped after the limit of {timeout_s:g} s {where}", lost)
    if tail.error_line:
        words = f"LIGGGHTS stopped (exit code {exit_code}) {where}: {tail.error_line}"
        if lost_words:
            words += f"; {lost_words}"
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
    return Verdict(DONE, grains_lost=lost)


__all__ = ["GRAINS_SHORT_TOLERANCE", "INSERTION_WARNING", "MISSING_PROGRAM", "Verdict", "grains_lost", "judge"]
