"""campaign.record: a run's parameters as one typed, frozen record (RunParameters), run.json read once (RunRecord),
and an analysis that reads each run's run.json and state once (postprocess.run_reads)."""
from __future__ import annotations

import collections
import dataclasses
import json
import shutil
import typing
from pathlib import Path

import pytest

import campaign.running.recovery as recovery
from campaign.errors import LayoutError
from campaign.layout import CampaignLayout, RunPaths
from campaign.planning.parameters import PARAMETERS
from campaign.planning.spec import load_spec
from campaign.record import RunParameters, RunRecord
from campaign.running.state import DONE, RunState, write_state
from cli.campaign import main
from datafiles import TINY
from specs import write_spec
from studies.ladder_analysis import analyse_ladder

#: a grid that plans both frames, a pre-compaction stage and an expected_mu: every kind of si value
GRID = {"amplitude_mm": [0.39], "frequency_hz": [28], "section_mm2": [10], "frame": ["tray", "lab"],
        "seed": [0, 1]}


@pytest.fixture(scope="module")
def planned(tmp_path_factory: pytest.TempPathFactory) -> CampaignLayout:
    folder = tmp_path_factory.mktemp("record")
    spec = write_spec(folder, GRID, preset="smoke", precompaction="x", expected_mu=0.65)
    assert main(["plan", str(spec), "--out", str(folder / "camp")]) == 0
    return CampaignLayout(folder / "camp")


def test_the_fields_are_the_si_names_of_every_spec_key_in_order_with_their_types():
    hints = typing.get_type_hints(RunParameters)
    assert [f.name for f in dataclasses.fields(RunParameters)] == [p.si_name for p in PARAMETERS]
    for p in PARAMETERS:
        assert hints[p.si_name] == (p.kind | None if p.default is None else p.kind), p.si_name
    for record in (RunParameters, RunRecord):
        assert record.__dataclass_params__.frozen  # type: ignore[attr-defined]


def test_every_field_is_documented_with_its_unit():
    doc = RunParameters.__doc__ or ""
    for f in dataclasses.fields(RunParameters):
        assert f"    {f.name} : " in doc, f.name


def test_from_si_of_as_si_is_the_same_record_and_the_spec_gives_what_run_json_holds(planned):
    spec = load_spec(planned.spec)
    by_id = {}
    for params in spec.runs():
        si = RunParameters.from_spec(params)
        assert RunParameters.from_si(si.as_si()) == si
        by_id[(si.frame, si.seed)] = si
    for run_id in planned.run_ids():
        record = RunRecord.read(planned.run(run_id))
        assert record.parameters == by_id[(record.parameters.frame, record.parameters.seed)]
        assert record.run_id == run_id and record.defaulted == frozenset()
    with pytest.raises(dataclasses.FrozenInstanceError):
        si.amplitude_m = 1.0  # type: ignore[misc]


def test_a_planned_si_block_round_trips_byte_identically(planned):
    for run_id in planned.run_ids():
        paths = planned.run(run_id)
        text = paths.run_json.read_text()
        record = json.loads(text)
        record["si"] = RunParameters.from_si(record["si"]).as_si()
        assert json.dumps(record, indent=2, sort_keys=True, allow_nan=False) + "\n" == text
        assert list(record["si"]) == [p.si_name for p in PARAMETERS]


def test_an_old_run_json_without_a_key_reads_with_the_key_s_default(planned):
    record = planned.run(planned.run_ids()[0]).read_run_json()
    gone = ("precompaction", "precompaction_periods", "expected_mu", "slice_width_m", "rolling_friction")
    old = {name: value for name, value in record["si"].items() if name not in gone}
    si = RunParameters.from_si(old)
    assert (si.precompaction, si.precompaction_periods, si.expected_mu, si.rolling_friction) == ("off", 20, None, 0.2)
    assert si.slice_width_m == 3.0 * si.grain_diameter_m  # slice_width_d's default, in the run's own grains
    assert si.amplitude_m == record["si"]["amplitude_m"]
    assert RunRecord.from_json({**record, "si": old}, "r").defaulted == frozenset(gone)


@pytest.mark.parametrize("name, value, message", [
    ("amplitude_m", "0.39", r'si\.amplitude_m = "0\.39" must be a number'),
    ("amplitude_m", None, r"si\.amplitude_m = null must be a number"),
    ("size_bins", 2.5, r"si\.size_bins = 2\.5 must be a whole number"),
    ("seed", True, r"si\.seed = true must be a whole number"),
    ("frame", "moving", r"si\.frame = \"moving\" must be one of 'tray', 'lab'"),
    ("precompaction", 1, r"si\.precompaction = 1 must be one of 'off', 'x', 'z'"),
    ("expected_mu", "high", r'si\.expected_mu = "high" must be a number, or null when the spec leaves it unset'),
])
def test_a_value_of_the_wrong_type_is_a_layout_error_naming_the_key_and_what_to_do(planned, name, value, message):
    paths = planned.run(planned.run_ids()[0])
    record = paths.read_run_json()
    record["si"][name] = value
    paths.run_json.write_text(json.dumps(record))
    try:
        with pytest.raises(LayoutError, match=message + r"; the file is damaged or was edited by hand: plan the "
                                                        r"campaign again \(campaign plan SPEC --out DIR\)"):
            RunRecord.read(paths)
        with pytest.raises(LayoutError, match=str(paths.run_json)):
            RunRecord.read(paths)
    finally:
        assert main(["plan", str(planned.spec), "--out", str(planned.root)]) == 0
    with pytest.raises(LayoutError, match=r"si = \[1\] is not the object of the run's parameters in SI"):
        RunParameters.from_si([1])


def test_a_missing_or_damaged_run_json_is_the_layout_error_read_run_json_raises(tmp_path):
    paths = RunPaths(tmp_path / "r")
    paths.root.mkdir()
    with pytest.raises(LayoutError, match=r"run\.json is missing: plan the campaign again"):
        RunRecord.read(paths)
    paths.run_json.write_text("{")
    with pytest.raises(LayoutError, match=r"run\.json is damaged \(not JSON: .*\); plan the campaign again"):
        RunRecord.read(paths)


def _done_with_tiny_dumps(layout: CampaignLayout) -> None:
    """Every run of ``layout`` done, with the four frames of the tiny run as its dumps (no LIGGGHTS run)."""
    for run_id in layout.run_ids():
        paths = layout.run(run_id)
        paths.dumps.mkdir(exist_ok=True)
        for dump in sorted(TINY.glob("dump.*.txt")):
            shutil.copy(dump, paths.dumps / dump.name)
        write_state(paths, RunState(run_id=run_id, state=DONE, cpu_s=3.0, core_s=3.0))


def test_a_ladder_analysis_reads_each_run_json_and_each_state_once(tmp_path, monkeypatch):
    """Before run.json was read once, a ladder's analysis read each base run's run.json 5-6 times and its state 8."""
    spec = write_spec(tmp_path, {"amplitude_mm": [0.39], "frequency_hz": [28], "section_mm2": [10]},
                      preset="smoke", shake_s=0.25, frames_per_period=4)
    assert main(["ladder", str(spec), "--point", "0.39,28,10", "--knob", "size_bins=2", "--knob", "fit_window=0.5",
                 "--replicates", "2", "--plan-only", "--out", str(tmp_path / "lad")]) == 0
    layout = CampaignLayout(tmp_path / "lad")
    _done_with_tiny_dumps(layout)
    reads: collections.Counter[tuple[str, str]] = collections.Counter()
    read_run_json, recorded_state = RunPaths.read_run_json, recovery.recorded_state

    def counted_run_json(paths: RunPaths) -> dict[str, typing.Any]:
        reads["run.json", paths.run_id] += 1
        return read_run_json(paths)

    def counted_state(paths: RunPaths) -> tuple[RunState | None, str | None]:
        reads["state", paths.run_id] += 1
        return recorded_state(paths)

    monkeypatch.setattr(RunPaths, "read_run_json", counted_run_json)
    monkeypatch.setattr(recovery, "recorded_state", counted_state)
    for analysis in ("analysed", "analysed again (results reused)"):
        reads.clear()
        result = analyse_ladder(layout)
        assert len(result.table) == 6 and len(layout.run_ids()) == 4
        assert {key: reads[key] for key in reads if reads[key] != 1} == {}, analysis
        assert set(reads) == {(kind, run_id) for kind in ("run.json", "state") for run_id in layout.run_ids()}
