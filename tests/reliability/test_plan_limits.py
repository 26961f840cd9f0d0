"""Issue 12, item 4: refuse at plan time what cannot run.

Probes: a step count above 2^31 - 1 (``youngs_modulus_pa = 1e10, shake_s = 1000``, or
``timestep_rayleigh_fraction = 1e-300``) planned fine and LIGGGHTS failed at 38% with "Invalid run command N
value"; ``frames_per_period = 100`` at 200 Hz for 1000 s would write 2e7 dump files with no estimate, and
`campaign predict` hung on it; a 1e6-run grid was built in memory and died with MemoryError after 85 s.
"""
from __future__ import annotations

import re
import subprocess
import sys
import textwrap
import tracemalloc

import pytest

from cli.campaign import main as campaign
from campaign.planning.estimate import DUMP_BYTES_PER_GRAIN, DUMP_HEADER_BYTES
from campaign.planning.plan import plan_campaign
from conftest import SHORT_SMOKE, plan_smoke
from specs import SMOKE_GRID, write_spec


@pytest.mark.parametrize("keys, words", [
    ({"youngs_modulus_pa": 1e10, "shake_s": 1000.0, "timestep_rayleigh_fraction": 0.2},
     r"shake_s = 1000 s is 1\.48e\+10 steps at the timestep 6\.76e-08 s \(timestep_rayleigh_fraction = 0\.2 of the "
     r"Rayleigh time 3\.38e-07 s of the smallest grain\), over LIGGGHTS' limit of 2,147,483,647 steps per run command "
     r"\(2\^31 - 1\); allowed: shake_s <= 145 s at this timestep; shorten shake_s, raise timestep_rayleigh_fraction "
     r"\(at most 0\.5\), or lower youngs_modulus_pa"),
    ({"timestep_rayleigh_fraction": 1e-300, "youngs_modulus_pa": 5e6}, r"settle_s = 0\.09 s is 5\.95e\+303 steps at the timestep 1\.51e-305 s"),
    ({"timestep_rayleigh_fraction": 5e-324}, r"settle_s = 0\.09 s is inf steps at the timestep 0 s"),
])
def test_a_run_of_more_steps_than_liggghts_takes_is_refused_at_plan_time(tmp_path, capsys, keys, words):
    spec = write_spec(tmp_path, SMOKE_GRID, preset="smoke", **keys)
    assert campaign(["plan", str(spec), "--out", str(tmp_path / "camp")]) == 2
    err = capsys.readouterr().err
    assert re.search(words, err) and err.count("\n") == 1, err
    assert not (tmp_path / "camp").exists()


@pytest.mark.liggghts
def test_liggghts_limits_each_run_command_not_the_step_counter(tmp_path):
    """What the refusal above relies on, shown on the real binary: `run 2147483648` is refused, while a run
    whose step counter goes past 2^31 runs (the counter is 64-bit in this build)."""
    deck = tmp_path / "in.steps"
    deck.write_text(textwrap.dedent("""\
        units si
        atom_style granular
        atom_modify sort 0 0.0
        boundary p p p
        region b block 0 1 0 1 0 1
        create_box 1 b
        timestep 1e-6
        reset_timestep 2147483600
        run 100
        print "COUNTER_PAST_2^31 ${step}"
        run 2147483648
        """).replace("${step}", "$(step)"))
    done = subprocess.run(["liggghts", "-in", deck.name, "-log", "none"], cwd=tmp_path, capture_output=True,
                          text=True, errors="replace", timeout=120)  # its error line ends in junk bytes
    assert "COUNTER_PAST_2^31 2147483700" in done.stdout
    assert "ERROR: Invalid run command N value" in done.stdout


def test_the_probe_of_2e7_dump_files_needs_yes_and_predict_skips_it(tmp_path, capsys):
    spec = write_spec(tmp_path, {"amplitude_mm": [0.39], "frequency_hz": [200], "section_mm2": [10]},
                      preset="smoke", frames_per_period=100, shake_s=1000.0)
    out = tmp_path / "camp"
    assert campaign(["plan", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert re.search(r"the plan of 1 run would need 20,000,006 files \(20,000,001 dump frames; limit 1,000,000\); "
                     r"717 GB of output \(limit 100 GB; [\d.]+ .B free on the disk of \S+\); nothing was written: "
                     r"lower frames_per_period, shake_s or the number of grid values, or pass --yes to plan it as it "
                     r"is\n", err), err
    assert not out.exists()
    assert campaign(["plan", str(spec), "--out", str(out), "--yes"]) == 0
    assert re.search(r"disk: ~\d+\.?\d* (GB|TB) in 20,000,006 files \(20,000,001 dump frames", capsys.readouterr().out)
    assert campaign(["predict", str(out), "--budget-s", "3"]) == 1
    err = capsys.readouterr().err
    assert re.search(r"skipped a0\.39mm_f200Hz_S10mm2_r0_\w+: the continuum prediction over 1e\+03 s would take about "
                     r"[\d.e+]+ s .*over the time budget of 3 s per run", err), err


@pytest.mark.liggghts
def test_the_disk_estimate_matches_what_a_run_writes(tmp_path, capsys):
    layout = plan_smoke(tmp_path, [0.39], frames_per_period=4)
    out = capsys.readouterr().out
    match = re.search(r"disk: ~[\d.]+ [kMG]?B in (\d+) files \((\d+) dump frames, ([\d.]+) ([kMG]?B)\)", out)
    assert match, out
    estimate = float(match.group(3)) * {"B": 1, "kB": 1e3, "MB": 1e6, "GB": 1e9}[match.group(4)]
    assert campaign(["run", str(layout.root)]) == 0
    (run_id,) = layout.run_ids()
    dumps = layout.run(run_id).dump_files()
    assert int(match.group(2)) == len(dumps)
    written = sum(p.stat().st_size for p in dumps)
    assert estimate == pytest.approx(written, rel=0.1)
    grains = 372
    assert written / len(dumps) == pytest.approx(DUMP_HEADER_BYTES + DUMP_BYTES_PER_GRAIN * grains, rel=0.05)


def test_a_grid_too_large_for_memory_is_refused_before_it_is_built(tmp_path):
    """Under an address-space limit (ulimit -v, a batch job's cap) a 1e6-run grid is refused at once."""
    spec = write_spec(tmp_path, {"amplitude_mm": [round(0.1 + 0.004 * i, 6) for i in range(1000)],
                                 "frequency_hz": [28], "section_mm2": [10], "seed": list(range(1000))},
                      **SHORT_SMOKE)
    script = textwrap.dedent(f"""\
        import resource, sys
        import psutil
        import campaign.planning.plan  # everything the planner imports, before the limit is set
        from cli.campaign import main
        vms = psutil.Process().memory_info().vms
        resource.setrlimit(resource.RLIMIT_AS, (vms + 300_000_000, resource.RLIM_INFINITY))
        sys.exit(main(["plan", {str(spec)!r}, "--out", {str(tmp_path / "camp")!r}]))
        """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    assert re.fullmatch(r"campaign plan: error: \S+: planning 1,000,000 runs needs about 600 MB of memory, more than "
                        r"50% of the \d+ MB available to this process; allowed: about [\d,]+ runs here; split the grid "
                        r"into several specs, or plan on a machine with more memory\n", done.stderr), done.stderr
    assert not (tmp_path / "camp").exists()


def test_a_large_grid_is_planned_streaming(tmp_path):
    """The planner holds a run's id, not its deck: memory grows by well under the ~10 kB a rendered run takes."""
    def peak(n_runs: int) -> int:
        spec = write_spec(tmp_path, {"amplitude_mm": [round(0.1 + 0.001 * i, 6) for i in range(n_runs)],
                                     "frequency_hz": [28], "section_mm2": [10]}, name=f"s{n_runs}.toml", **SHORT_SMOKE)
        tracemalloc.start()
        try:
            plan_campaign(spec, tmp_path / f"camp{n_runs}")
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    peak(20)  # templates compiled, caches filled
    per_run = (peak(400) - peak(100)) / 300
    assert per_run < 2000, per_run
    assert len(list((tmp_path / "camp400" / "runs").iterdir())) == 400
    assert (tmp_path / "camp400" / "manifest.csv").read_text().count("\n") == 401


def test_every_limit_is_named_and_yes_plans_past_them(tmp_path):
    from campaign.errors import SpecError
    from campaign.planning.estimate import PlanTotals, check_limits
    totals = PlanTotals(runs=3, core_seconds=3600 * 12_000, dump_files=10, other_files=15, dump_bytes=2e11)
    with pytest.raises(SpecError, match=r"^the plan of 3 runs would need 200 GB of output \(limit 100 GB; [\d.]+ .B "
                                        r"free on the disk of \S+\); ~12,000 core-hours \(limit 10,000\); nothing was "
                                        r"written"):
        check_limits(totals, tmp_path, yes=False)
    check_limits(totals, tmp_path, yes=True)
    check_limits(PlanTotals(runs=3, core_seconds=3600 * 9_000, dump_files=10), tmp_path, yes=False)


# --- issue 23, items 8 and 9 ----------------------------------------------------------------------------------

def test_a_grid_of_a_million_runs_is_refused_from_its_axes_before_any_run_is_built(tmp_path, capsys, monkeypatch):
    """Issue 23, item 8: a 1e6-run grid was refused only after 96 s of building every run's scene, printing nothing."""
    import time

    from campaign.planning import estimate

    monkeypatch.setattr(estimate, "available_memory_bytes", lambda: 1e12)  # this machine could hold it
    spec = write_spec(tmp_path, {"amplitude_mm": [round(0.1 + 0.004 * i, 6) for i in range(1000)],
                                 "frequency_hz": [28], "section_mm2": [10], "seed": list(range(1000))},
                      **SHORT_SMOKE)
    cpu = time.process_time()
    assert campaign(["plan", str(spec), "--out", str(tmp_path / "camp")]) == 2
    assert time.process_time() - cpu < 5, "refused from the axes, not after building a million scenes"
    err = capsys.readouterr().err
    assert re.fullmatch(r"campaign plan: error: \S+: the grid holds 1,000,000 runs, which would need at least "
                        r"6,000,000 files \(each run is a folder of 5 files and at least one dump frame; limit "
                        r"1,000,000\), counted from its axes before any run was built; nothing was written: use fewer "
                        r"grid values \(at most about 166,666 runs\), or pass --yes to plan it as it is\n", err), err
    assert not (tmp_path / "camp").exists()


def test_a_layer_taller_than_the_domain_is_refused(tmp_path, capsys):
    """Issue 23, item 9: S = 10,000 mm2 in the smoke's 8 mm box (a layer 1.25 m tall) was planned with only a
    settling warning."""
    spec = write_spec(tmp_path, {"amplitude_mm": [5], "frequency_hz": [200], "section_mm2": [10000]}, preset="smoke")
    assert campaign(["plan", str(spec), "--out", str(tmp_path / "camp")]) == 2
    err = capsys.readouterr().err
    assert re.fullmatch(r"campaign plan: error: section_mm2 = 10000 mm2 in box_width_mm = 8 mm is a layer 1\.25 m tall "
                        r"\(S / box width\), taller than the simulation domain is wide \(71\.44 mm: the tray and its "
                        r"margins\): it cannot spread as a layer; allowed: section_mm2 <= 571\.5 mm2 for this box and "
                        r"tray \(a wider box_width_mm or a longer tray_length_mm allows more\)\n", err), err
    assert not (tmp_path / "camp").exists()


def test_a_plan_outside_the_papers_regime_is_warned_of(tmp_path, capsys):
    """Issue 23, item 9: Gamma = 805 and a layer as tall as it is wide were planned without a word on either."""
    spec = write_spec(tmp_path, {"amplitude_mm": [5], "frequency_hz": [200], "section_mm2": [60]}, preset="smoke")
    assert campaign(["plan", str(spec), "--out", str(tmp_path / "camp")]) == 0
    err = capsys.readouterr().err
    assert re.search(r"warning: \S+: the layer is released 0\.937 times as tall as it is wide \(H/W = S / "
                     r"box_width\^2; above 0\.5\): a column collapsing rather than the paper's shallow layer", err), err
    assert re.search(r"warning: \S+: Gamma = a w\^2/g = 805, beyond the paper's 3\.6 \(a up to 1 mm at 15-30 Hz\): "
                     r"the slider model and the W\^3 law are untested there", err), err
    smoke = write_spec(tmp_path, SMOKE_GRID, name="smoke.toml", preset="smoke")
    assert campaign(["plan", str(smoke), "--out", str(tmp_path / "smoke")]) == 0
    err = capsys.readouterr().err
    assert "as tall as it is wide" not in err and "beyond the paper's" not in err
