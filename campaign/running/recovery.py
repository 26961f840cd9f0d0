"""A run whose state file is damaged or gone: its state rebuilt from what is on disk, or the run set aside.

A run's outputs are cleared when it starts, so a run taken for ``planned`` by mistake loses its
dumps. When ``state.json`` cannot be trusted (:func:`campaign.running.state.read_state` says why), the screen
output is read whole and judged as if LIGGGHTS had just exited (:func:`campaign.running.verdict.judge`, exit
code 0): a run that reached every planned step without an error, lost no grain and left dumps is
``done`` again, with ``rebuilt`` saying why; anything else is ``damaged``, and stays as it is until the
user names it (``campaign run DIR --rerun RUN_ID``). Nothing here writes: the runner records a rebuilt
state under the claim lock (:func:`campaign.running.runner.settle_rebuilt`), keeping the damaged file beside.
"""
from __future__ import annotations

from campaign.errors import LayoutError
from campaign.layout import RunPaths
from campaign.running.thermo import ThermoTail
from campaign.running.state import DAMAGED, DONE, PLANNED, RunState, has_outputs, recorded_state
from campaign.running.verdict import RunScales, judge


def rerun_hint(paths: RunPaths) -> str:
    """The command that discards this run's outputs and runs it again (the only way they are discarded)."""
    campaign_dir = paths.root.parent.parent
    return f"`campaign run {campaign_dir} --rerun {paths.run_id}` discards its outputs and runs it again"


def _planned_numbers(paths: RunPaths) -> tuple[int | None, int | None, RunScales | None]:
    """run.json's planned steps and grains, and the scales the energy checks need (None where unreadable)."""
    try:
        record = paths.read_run_json()
    except LayoutError:
        return None, None, None
    derived = record.get("derived")
    if not isinstance(derived, dict):
        return None, None, None
    n_steps, n_particles = derived.get("n_steps"), derived.get("n_particles")
    return (n_steps if isinstance(n_steps, int) and not isinstance(n_steps, bool) else None,
            n_particles if isinstance(n_particles, int) and not isinstance(n_particles, bool) else None,
            RunScales.from_run_json(record))


def rebuild_state(paths: RunPaths, why: str) -> RunState:
    """The state of a run whose state file cannot be trusted (``why`` says what is wrong with it).

    ``done`` (``rebuilt = why``, steps and grains from the screen output) when the screen output shows
    every planned step without an error or a lost grain and the dumps are there; ``planned`` when the
    folder holds no output at all (nothing can be lost by running it); else ``damaged``, with a reason
    that says what was found and how to run it again.
    """
    if not has_outputs(paths):
        return RunState(run_id=paths.run_id, state=PLANNED,
                        reason=f"{why}; the folder holds no LIGGGHTS output, so the run is taken as planned")
    tail = ThermoTail(paths.screen)
    while tail.poll():
        pass
    n_steps, n_particles, scales = _planned_numbers(paths)
    dumps = paths.dump_files() if paths.dumps.is_dir() else []
    found = (f"{paths.screen.name} shows step {tail.step} of {n_steps}" if tail.step is not None
             else f"no {paths.screen.name} with thermo output")
    if n_steps is not None and tail.step is not None and dumps:
        # judged as the runner judges a run that just ended, the energy checks included (energy_blowup)
        verdict = judge(exit_code=0, tail=tail, n_steps=n_steps, grains_expected=n_particles, scales=scales)
        if verdict.state == DONE:
            return RunState(run_id=paths.run_id, state=DONE, steps=tail.loop_steps, grains_end=tail.grains_end,
                            grains_expected=n_particles, rebuilt=why,
                            warnings=list(tail.warnings) + list(verdict.warnings) or None,
                            reason=f"rebuilt from {paths.screen.name} (all {n_steps} steps, no error) and "
                                   f"{len(dumps)} dump files, as {why}")
        found = f"{found}, which is not a finished run ({verdict.reason})"
    elif not dumps:
        found += ", and no dump file"
    return RunState(run_id=paths.run_id, state=DAMAGED,
                    reason=f"{why}; {found}: its files are kept and it is not run again until you name it: "
                           f"{rerun_hint(paths)}")


def read_state(paths: RunPaths) -> RunState:
    """The state of the run in ``paths``; never raises for what the file holds.

    ``planned`` when there is no state file and no output; a damaged state file (or outputs without
    one) gives the state rebuilt from the outputs (``done``, with ``rebuilt`` saying why) or ``damaged``
    (see the module docstring of :mod:`campaign.running.state`; :func:`rebuild_state`).
    """
    state, problem = recorded_state(paths)
    if state is not None:
        return state
    if problem is None:
        return RunState(run_id=paths.run_id)
    return rebuild_state(paths, problem)


__all__ = ["read_state", "rebuild_state", "rerun_hint"]
