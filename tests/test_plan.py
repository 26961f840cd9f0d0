"""`campaign plan`: files written, idempotence, changed specs, nothing written on bad input."""
from __future__ import annotations

import csv
import hashlib
import os

import pytest

from cli.campaign import main
from campaign.planning.parameters import BY_KEY
from campaign.layout import CampaignLayout
from campaign.running.state import RunState, write_state
from specs import PAPER_GRID, write_spec


def snapshot(folder):
    return {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(folder.rglob("*")) if p.is_file()}


def test_plan_writes_spec_manifest_decks_and_run_json(tmp_path, capsys):
    spec = write_spec(tmp_path, PAPER_GRID)
    out = tmp_path / "camp"
    assert main(["plan", str(spec), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "2 runs" in printed and "core-hours" in printed
    layout = CampaignLayout(out)
    rows = layout.read_manifest()
    assert len(rows) == 2
    for column in ("run_id", "amplitude_m", "frequency_hz", "section_m2", "gamma", "inertial_number",
                   "n_particles", "timestep_s", "n_steps", "est_core_seconds"):
        assert column in rows[0]
    assert float(rows[1]["amplitude_m"]) == pytest.approx(0.39e-3)
    assert float(rows[0]["section_m2"]) == pytest.approx(90e-6)
    resolved = layout.spec.read_text()
    assert "youngs_modulus_pa" in resolved and 'preset = "production"' in resolved
    for row in rows:
        run = layout.run(row["run_id"])
        assert run.deck.is_file() and run.dumps.is_dir()
        record = run.read_run_json()
        assert record["run_id"] == row["run_id"]
        assert record["parameters"]["amplitude_mm"] in (0.25, 0.39)
        assert record["derived"]["n_particles"] == int(row["n_particles"])
        assert set(record["provenance"]) == {"spec_sha256", "package_version", "template_sha256",
                                             "liggghts_version", "deck_sha256"}
        assert record["provenance"]["deck_sha256"] == hashlib.sha256(run.deck.read_bytes()).hexdigest()
        assert "timestep" in record["choices"]
    assert rows[0]["run_id"].startswith("a0.25mm_f28Hz_S90mm2_r0_")


def test_planning_the_same_spec_again_changes_no_file(tmp_path):
    spec = write_spec(tmp_path, PAPER_GRID, preset="smoke")
    out = tmp_path / "camp"
    assert main(["plan", str(spec), "--out", str(out)]) == 0
    before = snapshot(out)
    assert main(["plan", str(spec), "--out", str(out)]) == 0
    assert snapshot(out) == before


def test_changed_spec_keeps_unchanged_runs_adds_new_and_reports_removed(tmp_path, capsys):
    out = tmp_path / "camp"
    spec = write_spec(tmp_path, PAPER_GRID, preset="smoke")
    main(["plan", str(spec), "--out", str(out)])
    layout = CampaignLayout(out)
    old_ids = layout.run_ids()
    kept = layout.run(old_ids[1])
    (kept.dumps / "dump.1.txt").write_text("a finished run's result\n")
    write_state(kept, RunState(run_id=kept.run_id, state="done", steps=1000, wall_s=1.0, core_s=1.0,
                               particle_steps_per_core_s=4e6))
    kept_bytes = kept.run_json.read_bytes()
    spec = write_spec(tmp_path, {"amplitude_mm": [0.39, 0.5], "frequency_hz": [28], "section_mm2": [90]},
                      preset="smoke")
    capsys.readouterr()
    assert main(["plan", str(spec), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    new_ids = layout.run_ids()
    assert old_ids[1] in new_ids and old_ids[0] not in new_ids and len(new_ids) == 2
    assert (kept.dumps / "dump.1.txt").read_text() == "a finished run's result\n"
    assert kept.run_json.read_bytes() == kept_bytes
    assert layout.run(old_ids[0]).deck.is_file(), "a run no longer planned is kept, not deleted"
    assert "no longer in the grid" in err and old_ids[0] in err
    assert layout.stale_run_ids() == [old_ids[0]]
    # the done run measured 4e6 particle-steps per core-second: the new run's estimate uses it
    new_row = next(r for r in layout.read_manifest() if r["run_id"] not in old_ids)
    assert float(new_row["est_core_seconds"]) == pytest.approx(
        int(new_row["n_particles"]) * int(new_row["n_steps"]) / 4e6 + 0.4, rel=1e-9)


def test_run_ids_are_stable_and_follow_every_parameter(tmp_path):
    a = write_spec(tmp_path, PAPER_GRID, name="a.toml")
    b = write_spec(tmp_path, PAPER_GRID, name="b.toml", youngs_modulus_pa=5e7)
    c = write_spec(tmp_path, PAPER_GRID, name="c.toml", throughput_particle_steps_per_core_s=1e6)
    main(["plan", str(a), "--out", str(tmp_path / "a")])
    main(["plan", str(b), "--out", str(tmp_path / "b")])
    main(["plan", str(c), "--out", str(tmp_path / "c")])
    ids = {k: CampaignLayout(tmp_path / k).run_ids() for k in "abc"}
    assert ids["a"] != ids["b"], "a different stiffness is a different run"
    assert ids["a"] == ids["c"], "the cost model does not change what a run is"


def test_extra_grid_axes_show_in_the_run_id(tmp_path):
    spec = write_spec(tmp_path, PAPER_GRID | {"youngs_modulus_pa": [5e6, 5e7], "seed": [0, 1]}, preset="smoke")
    main(["plan", str(spec), "--out", str(tmp_path / "c")])
    ids = CampaignLayout(tmp_path / "c").run_ids()
    assert len(ids) == 8 and len(set(ids)) == 8
    assert any("_r1_youngs_modulus_pa5e+07_" in i for i in ids)


@pytest.mark.parametrize("keys, message", [
    ({"amplitude_mm": -1}, "must be positive"),
    ({"frame": "tray\nshell touch pwned"}, "is not allowed"),
    ({"slice_width_d": 1.0}, "narrower than the largest grain"),
])
def test_bad_spec_exits_2_without_traceback_and_writes_nothing(tmp_path, capsys, keys, message):
    grid = {"frequency_hz": [28], "section_mm2": [90]} | ({} if "amplitude_mm" in keys else {"amplitude_mm": [0.3]})
    spec = write_spec(tmp_path, grid, **keys)
    out = tmp_path / "camp"
    assert main(["plan", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()
    assert not (tmp_path / "pwned").exists()


def test_gamma_below_friction_warns_but_plans(tmp_path, capsys):
    spec = write_spec(tmp_path, {"amplitude_mm": [0.1], "frequency_hz": [28], "section_mm2": [90]})
    assert main(["plan", str(spec), "--out", str(tmp_path / "c")]) == 0
    assert "warning:" in capsys.readouterr().err


def test_init_writes_a_spec_that_plans(tmp_path):
    path = tmp_path / "c.toml"
    assert main(["init", "--preset", "smoke", "--out", str(path)]) == 0
    assert main(["init", "--preset", "smoke", "--out", str(path)]) == 2, "refuses to overwrite"
    assert main(["plan", str(path), "--out", str(tmp_path / "c")]) == 0


def test_manifest_is_plain_csv_in_si(tmp_path):
    spec = write_spec(tmp_path, PAPER_GRID)
    main(["plan", str(spec), "--out", str(tmp_path / "c")])
    with open(tmp_path / "c" / "manifest.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert float(rows[0]["timestep_s"]) < 1e-5 and int(rows[0]["n_steps"]) > 1e5
    assert float(rows[0]["grain_diameter_m"]) == pytest.approx(3e-4)
    assert float(rows[0]["slice_width_m"]) == pytest.approx(BY_KEY["slice_width_d"].default * 3e-4)
    assert os.path.getsize(tmp_path / "c" / "manifest.csv") < 10_000


def test_a_queued_task_runs_its_own_run_after_a_replan_moved_rows(tmp_path):
    """Job scripts pass --expect-run-id: adding a grid value while tasks wait shifts manifest rows."""
    from campaign.errors import SpecError
    from campaign.running.runner import expected_run, run_id_at
    out = tmp_path / "camp"
    main(["plan", str(write_spec(tmp_path, {"amplitude_mm": [0.39, 0.5], "frequency_hz": [28],
                                            "section_mm2": [10]}, preset="smoke")), "--out", str(out)])
    layout = CampaignLayout(out)
    submitted = run_id_at(layout, 1)  # the a = 0.5 mm run, row 1 at submission
    main(["plan", str(write_spec(tmp_path, {"amplitude_mm": [0.3, 0.39, 0.5], "frequency_hz": [28],
                                            "section_mm2": [10]}, preset="smoke")), "--out", str(out)])
    assert run_id_at(layout, 1) != submitted, "the re-plan moved it to row 2"
    assert expected_run(layout, 1, submitted) == submitted
    with pytest.raises(SpecError, match="no longer in the plan .* nothing was run; submit again"):
        expected_run(layout, 1, "a9mm_gone")
    assert main(["run", str(out), "--task-index", "1", "--expect-run-id", "a9mm_gone"]) == 2


def test_planning_again_replaces_a_damaged_manifest(tmp_path, capsys):
    spec = write_spec(tmp_path, PAPER_GRID, preset="smoke")
    out = tmp_path / "camp"
    main(["plan", str(spec), "--out", str(out)])
    good = (out / "manifest.csv").read_bytes()
    (out / "manifest.csv").write_text("foo\nbar\n")
    capsys.readouterr()
    assert main(["plan", str(spec), "--out", str(out)]) == 0
    assert "the old manifest could not be read" in capsys.readouterr().err
    assert (out / "manifest.csv").read_bytes() == good
