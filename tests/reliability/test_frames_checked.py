"""Issue 23, items 2 and 3 (and 9's collapsed grains): one bad grain never stops a campaign, a damaged frame never
passes as good.

Probes: one grain of radius 0.01 m in one frame stopped postprocess for every run (exit 2, blaming the bin
width; following the advice, --bin-width-d 80 and the ladder's 20 gave an internal error, "x_m must be a 1-D
array of at least 3 cell centres"); a frame that lost half its grains (consistent with its own NUMBER OF ATOMS)
was fitted, and improved the run's flag; a frame of 0 grains was dropped without a word; a frame of another run,
a file whose name's step differs from the step inside, and duplicate atom ids were accepted; grains collapsed to
one point were advised to "shake longer".
"""
from __future__ import annotations

import math
import re

import pandas as pd
import pytest

from cli.postprocess import main as postprocess
from postprocess.spreading import USABLE_FLAGS
from probes import edit_frame, rows, spread  # noqa: F401 (fixture)

pytestmark = pytest.mark.liggghts
FRAME = 10  # the frame damaged: after the transient, so that it is one of the fitted frames
AGAIN = r"the dump is damaged: run the run again \(campaign run DIR --rerun RUN_ID\) or restore the file"


def half_the_grains(header, atoms, names):
    header[3] = str(len(atoms) // 2)  # consistent with its own NUMBER OF ATOMS
    return header, atoms[: len(atoms) // 2]


def no_grain(header, atoms, names):
    header[3] = "0"
    return header, []


def an_id_twice(header, atoms, names):
    atoms[1][names.index("id")] = atoms[0][names.index("id")]
    return header, atoms


def a_later_step_inside(header, atoms, names):
    header[1] = str(int(header[1]) + 1)
    return header, atoms


def collapsed(header, atoms, names):
    for cells in atoms:
        for axis in ("x", "y", "z"):
            cells[names.index(axis)] = "0.001"
    return header, atoms


def a_huge_grain(header, atoms, names):
    atoms[0][names.index("radius")] = "0.01"
    return header, atoms


@pytest.mark.parametrize("edit, words", [
    (half_the_grains, r"step \d+: 186 grains, where the run's first frame \(\S+, step \d+\) holds 372; a done run keeps "
                      r"every grain \(a lost grain fails the run\): " + AGAIN),
    (no_grain, r"step \d+: 0 grains, where the run's first frame \(\S+, step \d+\) holds 372"),
    (an_id_twice, r"step \d+: grain id \d+ appears more than once \(1 repeated id\(s\)\); LIGGGHTS writes each grain "
                  r"once: " + AGAIN),
    (a_later_step_inside, r"dump \S+/dump\.(\d+)\.txt holds step \d+ but its name says step \1: a file renamed, or "
                          r"copied from another run"),
    (collapsed, r"step \d+: 371 grain\(s\) in the place of another \(first at atom line \d+: x = 0\.001, y = 0\.001, "
                r"z = 0\.001 m\); grains LIGGGHTS integrates never overlap by three quarters of a grain"),
    (a_huge_grain, r"step \d+: 1 grain\(s\) with radius = 0\.01 m \(first at atom line 1\), not one of the run's "
                   r"sizes: radii 0\.00012 to 0\.00018 m \(run\.json derived\.grain_diameters_m\)"),
])
def test_a_damaged_frame_is_refused_by_name_and_its_run_is_never_fitted(spread, capsys, edit, words):
    bad, good = spread.run_ids()
    before = rows(spread)
    spreading = spread.results_for_run(bad).spreading.read_bytes()
    path = edit_frame(spread.run(bad).dump_files()[FRAME], edit)
    assert postprocess([str(spread.root), "--no-3d"]) == 0
    captured = capsys.readouterr()
    table = rows(spread)
    assert table.loc[bad, "flag"] == "damaged_dump" and math.isnan(table.loc[bad, "mu_eff"])
    assert table.loc[bad, "reason"].startswith(f"dump {path}")
    assert re.search(words, table.loc[bad, "reason"]), table.loc[bad, "reason"]
    assert "np.float64" not in table.loc[bad, "reason"]
    assert spread.results_for_run(bad).spreading.read_bytes() == spreading, "no frame of it was fitted"
    pd.testing.assert_series_equal(table.loc[good], before.loc[good], check_names=False)  # the other run: untouched
    assert table.loc[good, "flag"] in USABLE_FLAGS
    assert "Traceback" not in captured.err and captured.err.count("error") == 0


def test_a_frame_of_another_run_is_refused(spread):
    bad, other = spread.run_ids()
    theirs = spread.run(other).dump_files()[-1]
    mine = spread.run(bad).dump_files()
    step = int(mine[-1].name.split(".")[1]) + 1  # a step this run never dumps
    added = mine[-1].with_name(f"dump.{step}.txt")
    added.write_text(theirs.read_text())
    edit_frame(added, lambda header, atoms, names: ([*header[:1], str(step), *header[2:]], atoms))
    assert postprocess([str(spread.root), "--no-3d"]) == 0
    table = rows(spread)
    assert table.loc[bad, "flag"] == "damaged_dump" and table.loc[other, "flag"] in USABLE_FLAGS
    assert re.search(rf"dump {re.escape(str(added))} holds step {step}, which this run never dumps \(every \d+ steps "
                     rf"from \d+ to \d+, run\.json derived\.dump_every_steps, shake_start_step, n_steps\): a frame of "
                     rf"another run\? remove it or restore the run's own dumps", table.loc[bad, "reason"])


def test_a_huge_grain_in_one_run_lets_every_other_run_be_analysed(spread, capsys):
    """The issue's reproduction: radius 0.01 m on one atom line of one frame stopped every run with exit 2."""
    bad, good = spread.run_ids()
    edit_frame(spread.run(bad).dump_files()[FRAME], a_huge_grain)
    assert postprocess([str(spread.root), "--no-3d", "--force"]) == 0
    table = rows(spread)
    assert table.loc[bad, "flag"] == "damaged_dump" and table.loc[good, "flag"] in USABLE_FLAGS
    assert "use a bin width" not in capsys.readouterr().err


@pytest.mark.parametrize("bin_width_d", ["80", "20"])
def test_bins_too_wide_for_the_layer_flag_each_run_with_a_width_that_works(spread, capsys, bin_width_d):
    default = spread.results_table.read_bytes()
    assert postprocess([str(spread.root), "--no-3d", "--bin-width-d", bin_width_d]) == 0
    captured = capsys.readouterr()
    assert "x_m must be" not in captured.out + captured.err and "Traceback" not in captured.err
    table = rows(spread, spread.results_table_for(f"bin{bin_width_d}d"))
    assert list(table.index) == spread.run_ids()
    for run_id in spread.run_ids():
        assert table.loc[run_id, "flag"] == "not_measurable"
        match = re.search(rf"dump \S+ step \d+: h\(x\) in bins of --bin-width-d {bin_width_d} \([\d.]+ mm\) has \d "
                          rf"bin\(s\) across the layer \(([\d.]+) mm wide\); the profile's fit needs at least 3: use "
                          rf"--bin-width-d ([\d.]+) or less for this run", table.loc[run_id, "reason"])
        assert match, table.loc[run_id, "reason"]
        width = float(match.group(2))
        assert postprocess([str(spread.root), "--no-3d", "--bin-width-d", f"{width:g}"]) == 0  # the advice works
        assert rows(spread, spread.results_table_for(f"bin{width:g}d")).loc[run_id, "flag"] != "not_measurable"
    assert spread.results_table.read_bytes() == default, "the default results stay as they were"


def test_a_run_whose_every_frame_lost_the_same_grains_is_refused_by_its_plan(spread):
    """Frames that agree with each other are still checked against run.json: 20 grains of 372 gone from every
    frame (NUMBER OF ATOMS to match) is more than GRAIN_COUNT_TOLERANCE (2%) and refuses the run's first frame."""
    from postprocess.frame_checks import GRAIN_COUNT_TOLERANCE

    assert 20 > GRAIN_COUNT_TOLERANCE * 372 > 1
    bad, good = spread.run_ids()
    before = rows(spread)
    first, *later = spread.run(bad).dump_files()
    for path in (first, *later):
        edit_frame(path, lambda header, atoms, names: ([*header[:3], str(len(atoms) - 20), *header[4:]], atoms[20:]))
    assert postprocess([str(spread.root), "--no-3d"]) == 0
    table = rows(spread)
    assert table.loc[bad, "flag"] == "damaged_dump" and math.isnan(table.loc[bad, "mu_eff"])
    assert re.fullmatch(rf"dump {re.escape(str(first))} step \d+: 352 grains, where run\.json plans 372 "
                        rf"\(derived\.n_particles; LIGGGHTS places them within 2%\) and this is the run's first frame: "
                        + AGAIN, table.loc[bad, "reason"]), table.loc[bad, "reason"]
    pd.testing.assert_series_equal(table.loc[good], before.loc[good], check_names=False)
