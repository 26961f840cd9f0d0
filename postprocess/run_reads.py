"""What an analysis reads of each run, read once: its run.json (:class:`campaign.record.RunRecord`) and its state
(:func:`campaign.running.recovery.read_state`).

An analysis that asks for the same run again (postprocess asks for a run's record to measure it and again to
join its point; a ladder postprocesses its base rung's runs once per analysis option, and asks for every run's
state for its cost and its failures) is handed what was read the first time. One :class:`RunReads` lives for
one analysis: what it holds is the campaign as the analysis found it.
"""
from __future__ import annotations

from campaign.errors import LayoutError
from campaign.layout import CampaignLayout
from campaign.record import RunRecord
from campaign.running.recovery import read_state
from campaign.running.state import RunState


class RunReads:
    """The records and states of the runs of ``layout``, each read when first asked for."""

    def __init__(self, layout: CampaignLayout) -> None:
        self.layout = layout
        self._records: dict[str, RunRecord | LayoutError] = {}
        self._states: dict[str, RunState] = {}

    def record(self, run_id: str) -> RunRecord:
        """The run's run.json; the :class:`~campaign.errors.LayoutError` it raised the first time, again, if it
        could not be read (:meth:`campaign.record.RunRecord.read`)."""
        if run_id not in self._records:
            try:
                self._records[run_id] = RunRecord.read(self.layout.run(run_id))
            except LayoutError as exc:
                self._records[run_id] = exc
        found = self._records[run_id]
        if isinstance(found, LayoutError):
            raise found
        return found

    def state(self, run_id: str) -> RunState:
        """The run's state (:func:`campaign.running.recovery.read_state`: never raises for what the file holds)."""
        if run_id not in self._states:
            self._states[run_id] = read_state(self.layout.run(run_id))
        return self._states[run_id]


__all__ = ["RunReads"]
