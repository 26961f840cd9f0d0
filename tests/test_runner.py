"""`campaign run`: following screen output, judging a run, claiming, and real smoke runs of LIGGGHTS.

The real runs (``@pytest.mark.liggghts``) use the planner's smoke decks, shortened (~3 s each):
parallel runs with failures, kill -9 and resume, two runners on one folder, 2 MPI ranks, Ctrl-C.
"""
from __future__ import annotations

import io
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
import pytest

from campaign.planning.throughput import measured_throughput, summarize
from cli.campaign import main
from campaign.layout import CampaignLayout
from campaign.running.progress import JsonReporter
from campaign.running.thermo import ThermoTail
from campaign.running.runner import _claim, judge
from campaign.running.state import DONE, FAILED, RUNNING, RunState, write_state
from campaign.running.recovery import read_state

SCREEN_HEAD = """LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled 2022-01-26)
    Step    Atoms         KinEng 
       0        0              0 
insertion: proc 0 at 10 %
INFO: Particle insertion ins: inserted 372 particle templates (mass 1.4e-05) at step 1
 - a total of 372 particle templates (mass 1.4e-05) inserted so far.
     200      372  2.4452446e-10 
"""
LOOP = "Loop time of 0.5 on 1 procs for {steps} steps with {atoms} atoms, finish time Mon Dec 14 01:33:49 2026\n"


# --- screen output and verdicts (no LIGGGHTS) ----------------------------------------------------------------


def test_tail_reads_only_new_bytes_and_waits_for_whole_lines(tmp_path):
    screen = tmp_path / "screen.txt"
    screen.write_text(SCREEN_HEAD + "     40")
    tail = ThermoTail(screen)
    assert tail.poll()
    assert (tail.step, tail.atoms, tail.inserted, tail.peak_atoms) == (200, 372, 372, 372)
    with screen.open("a") as handle:
        handle.write("0      370  1e-9 \n")  # completes the half line "     40"
    assert tail.poll() and (tail.step, tail.atoms) == (400, 370)
    assert not tail.poll()  # nothing new
    with screen.open("a") as handle:
        handle.write(LOOP.format(steps=1000, atoms=370)
                     + "ERROR: Lost atoms: original 46 current 46 (./src/thermo.cpp:445)\n"
                     + "Y\x00\xff garbage (./src/thermo.cpp:445)\n")
    tail.poll()
    assert tail.loop_steps == 1000 and tail.grains_end == 370 and tail.loop_particle_steps == 370_000
    assert tail.error_line == "ERROR: Lost atoms: original 46 current 46"


def test_tail_started_mid_file_skips_the_broken_first_line(tmp_path):
    screen = tmp_path / "screen.txt"
    screen.write_text(SCREEN_HEAD + "".join(f"{s:8d}      372  1e-9\n" for s in range(400, 100_000, 200)))
    tail = ThermoTail.last_bytes(screen, nbytes=100)
    assert tail.step == 99_800 and tail.atoms == 372


def judged(screen_text: str, tmp_path: Path, *, exit_code: int = 0, **kwargs):
    screen = tmp_path / "screen.txt"
    screen.write_text(screen_text)
    tail = ThermoTail(screen)
    tail.poll()
    return judge(exit_code=exit_code, tail=tail, n_steps=kwargs.pop("n_steps", 1000),
                 grains_expected=kwargs.pop("grains_expected", 372), **kwargs)


def ended(step: int, atoms: int = 372) -> str:
    """The last thermo line of a run command and its Loop time line (which names the planned steps)."""
    return f"{step:8d}      {atoms}  1e-9 \n" + LOOP.format(steps=1000, atoms=atoms)


CAUGHT = "SIGINT/SIGTERM caught - Writing restart on next occasion and quitting after that.\n"


@pytest.mark.parametrize("text, kwargs, state, cause, words", [
    (SCREEN_HEAD + ended(1000), {}, DONE, None, None),
    (SCREEN_HEAD + ended(1000, atoms=371), {"grains_expected": 372}, FAILED, "grains_lost", "lost 1 of 372 grains"),
    (SCREEN_HEAD + "WARNING: Particle insertion: Less insertions than requested (./src/fix_insert.cpp:814)\n"
     + ended(1000), {"grains_expected": 380}, FAILED, "insertion_incomplete", "placed 372 of the 380 planned"),
    (SCREEN_HEAD + ended(1000), {"grains_expected": 400}, FAILED, "insertion_incomplete",
     "28 fewer than the 400 planned"),
    (SCREEN_HEAD + ended(1000), {"grains_expected": 374}, DONE, None, None),
    (SCREEN_HEAD + ended(1000), {"n_steps": 2000}, FAILED, "incomplete", "at step 1000 of 2000"),
    # LIGGGHTS stopped by a signal: exit code 0, and the Loop line still names the planned 1000 steps
    (SCREEN_HEAD + CAUGHT + ended(612), {}, FAILED, "interrupted", "did not come from this runner and quit at "
                                                                    "step 612 of 1000"),
    ("ERROR: Unknown command: bogus 1 (./src/input.cpp:259)\n", {"exit_code": 1}, FAILED, "error",
     "exit code 1) before its first time step: ERROR: Unknown command: bogus 1"),
    (SCREEN_HEAD, {"exit_code": -9}, FAILED, "exit_code", "killed by signal 9 at step 200 of 1000"),
    (SCREEN_HEAD, {"exit_code": 3}, FAILED, "exit_code", "exited with code 3 at step 200"),
    (SCREEN_HEAD, {"exit_code": -15, "timed_out": True, "timeout_s": 2.0}, FAILED, "timeout", "limit of 2 s"),
    (SCREEN_HEAD, {"exit_code": -15, "stopped_by": "interrupted by SIGINT"}, FAILED, "interrupted",
     "interrupted by SIGINT at step 200 of 1000"),
])
def test_judge(tmp_path, text, kwargs, state, cause, words):
    verdict = judged(text, tmp_path, **kwargs)
    assert (verdict.state, verdict.cause) == (state, cause)
    if words:
        assert words in verdict.reason


def test_snapshot_eta_and_json_lines(capsys):
    from campaign.running.progress import CampaignSnapshot
    snap = CampaignSnapshot(total=4, done=1, running={"r1": (500, 1000)}, work_total=400.0, work_remaining=300.0,
                            work_computed=100.0, elapsed_s=10.0)
    assert snap.eta_s == pytest.approx(30.0) and snap.fraction == pytest.approx(0.25)
    reporter = JsonReporter(sys.stdout)
    reporter.event("done", "r0", "ok", snap)
    reporter.close(snap)
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [line["event"] for line in lines] == ["done", "end"]
    assert lines[0]["running"] == {"r1": {"step": 500, "n_steps": 1000}} and lines[1]["eta_s"] == 30.0


def test_terminal_bar_shows_counts_eta_and_running_steps():
    from campaign.running.progress import CampaignSnapshot, TqdmReporter
    stream = io.StringIO()
    reporter = TqdmReporter(stream)
    snap = CampaignSnapshot(total=4, done=1, failed=1, running={"r2": (500, 1000)}, work_total=400.0,
                            work_remaining=100.0, work_computed=300.0, elapsed_s=90.0)
    reporter.event("failed", "r1", "LIGGGHTS stopped", snap)
    reporter.close(snap)
    shown = stream.getvalue()
    assert "r1 failed: LIGGGHTS stopped" in shown
    assert "1/4 done, 1 failed, 1 running" in shown and "75%, ETA 0:30 r2 500/1000" in shown


# --- claiming (no LIGGGHTS) ----------------------------------------------------------------------------------


def planned_folder(tmp_path: Path, n_runs: int = 1) -> CampaignLayout:
    layout = CampaignLayout(tmp_path / "camp")
    layout.root.mkdir()
    rows = ["run_id,n_particles,n_steps,est_core_seconds"] + [f"r{i},100,1000,1.0" for i in range(n_runs)]
    layout.manifest.write_text("\n".join(rows) + "\n")
    for i in range(n_runs):
        paths = layout.run(f"r{i}")
        paths.root.mkdir(parents=True)
        paths.run_json.write_text(json.dumps({"run_id": f"r{i}", "derived": {"n_steps": 1000, "n_particles": 100}}))
        paths.deck.write_text("run 1000\n")
    return layout


def test_only_one_of_many_threads_claims_a_run(tmp_path):
    layout = planned_folder(tmp_path)
    paths = layout.run("r0")
    claims: list[RunState | None] = []
    barrier = threading.Barrier(8)

    def claim() -> None:
        barrier.wait()
        mine, _found, _note = _claim(layout, paths, ranks=1, command=["x"], retry_failed=False, rerun_done=False)
        claims.append(mine)

    threads = [threading.Thread(target=claim) for _ in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert sum(c is not None for c in claims) == 1
    assert read_state(paths).state == RUNNING and read_state(paths).attempt == 1


def test_claim_leaves_done_and_failed_runs_alone_unless_asked(tmp_path):
    layout = planned_folder(tmp_path)
    paths = layout.run("r0")
    write_state(paths, RunState(run_id="r0", state=DONE, attempt=1))
    mine, _, note = _claim(layout, paths, ranks=1, command=["x"], retry_failed=True, rerun_done=False)
    assert mine is None and "already done" in note
    write_state(paths, RunState(run_id="r0", state=FAILED, attempt=1, cause="error", reason="bad deck"))
    mine, _, note = _claim(layout, paths, ranks=1, command=["x"], retry_failed=False, rerun_done=False)
    assert mine is None and "failed before (bad deck); pass --retry-failed" in note
    write_state(paths, RunState(run_id="r0", state=FAILED, attempt=1, cause="interrupted", reason="SIGINT"))
    mine, _, _ = _claim(layout, paths, ranks=1, command=["x"], retry_failed=False, rerun_done=False)
    assert mine is not None and mine.attempt == 2  # an interrupted run is taken up again without asking


def test_claim_takes_a_run_that_could_not_start_for_a_missing_deck_again(tmp_path):
    layout = planned_folder(tmp_path)
    paths = layout.run("r0")
    write_state(paths, RunState(run_id="r0", state=FAILED, attempt=1, cause="missing_deck", reason="no deck"))
    mine, _, _ = _claim(layout, paths, ranks=1, command=["x"], retry_failed=False, rerun_done=False)
    assert mine is not None and mine.state == RUNNING and mine.attempt == 2  # planned again: no --retry-failed


def test_a_missing_deck_run_json_or_folder_fails_that_run_only(tmp_path, capsys):
    """No LIGGGHTS starts: every run of this campaign lacks a file (a real run is in the liggghts test)."""
    layout = planned_folder(tmp_path, n_runs=4)
    layout.run("r0").deck.unlink()
    layout.run("r1").run_json.unlink()
    shutil.rmtree(layout.run("r2").root)
    write_state(layout.run("r3"), RunState(run_id="r3", state=DONE, attempt=1))
    layout.run("r3").deck.unlink()  # a done run keeps its state
    assert main(["run", str(layout.root), "--jobs", "2"]) == 1
    err = capsys.readouterr()
    r0, r1 = read_state(layout.run("r0")), read_state(layout.run("r1"))
    assert (r0.state, r0.cause, r0.attempt) == (FAILED, "missing_deck", 0)
    assert re.search(r"r0/in\.liggghts is missing; plan the campaign again \(campaign plan SPEC --out DIR\)",
                     r0.reason)
    assert (r1.state, r1.cause) == (FAILED, "missing_deck") and "r1/run.json is missing" in r1.reason
    assert not layout.run("r2").root.exists() and read_state(layout.run("r3")).state == DONE
    assert "r2 failed: not started: its folder" in err.out + err.err
    assert main(["status", str(layout.root), "--json"]) == 0
    shown = {row["run_id"]: row for row in json.loads(capsys.readouterr().out)}
    assert [shown[r]["state"] for r in ("r0", "r1", "r2", "r3")] == [FAILED, FAILED, "missing", DONE]
    assert re.search(r"its folder .*r2 is missing .*plan the campaign again", shown["r2"]["reason"])
    assert shown["r0"]["cause"] == "missing_deck"


def test_status_shows_a_planned_run_without_its_deck_as_missing(tmp_path, capsys):
    layout = planned_folder(tmp_path, n_runs=2)
    layout.run("r1").deck.unlink()
    assert main(["status", str(layout.root)]) == 0
    table = capsys.readouterr().out
    assert re.search(r"r0\s+planned", table)
    assert re.search(r"r1\s+missing .*r1/in\.liggghts is missing; plan the campaign again", table)
    assert "2 runs: 1 missing, 1 planned" in table


def test_claim_names_a_run_held_on_another_host(tmp_path):
    layout = planned_folder(tmp_path)
    paths = layout.run("r0")
    write_state(paths, RunState(run_id="r0", state=RUNNING, attempt=1, host="node-7", runner_pid=1))
    mine, _, note = _claim(layout, paths, ranks=1, command=["x"], retry_failed=True, rerun_done=False)
    assert mine is None and "host node-7" in note and "only if that runner is dead" in note and "--rerun r0" in note


@pytest.mark.parametrize("argv, words", [
    (["--jobs", "0"], r"--jobs 0: runs at a time must be 1 or more"),
    (["--ranks", "0"], r"--ranks 0: MPI ranks per run must be 1 to \d+, the cores"),
    (["--ranks", "999"], r"--ranks 999: MPI ranks per run must be 1 to \d+, the cores .*give fewer ranks"),
    (["--timeout", "-1"], r"--timeout -1.0: the time limit per run must be above 0 s"),
    (["--task-index", "5"], r"--task-index 5: the manifest of .* has rows 0 to 1"),
    (["--only", "r9"], r"--only r9: not a run of .* \(its 2 runs: r0, r1\)"),
])
def test_bad_run_options_exit_2_with_a_message(tmp_path, capsys, argv, words):
    layout = planned_folder(tmp_path, n_runs=2)
    assert main(["run", str(layout.root), *argv]) == 2
    assert re.search(words, capsys.readouterr().err)


def test_run_outside_a_campaign_says_plan_first(tmp_path, capsys):
    assert main(["run", str(tmp_path)]) == 2
    assert "campaign plan" in capsys.readouterr().err


def test_throughput_summary_and_missing_measurement(tmp_path):
    assert summarize([4.0, 6.0]) == {"median": 5.0, "mean": 5.0, "std": pytest.approx(2 ** 0.5),
                                     "rel_spread": pytest.approx(2 ** 0.5 / 5), "min": 4.0, "max": 6.0, "count": 2}
    layout = planned_folder(tmp_path, n_runs=3)
    assert measured_throughput(layout) == {}
    for i, value in enumerate([4e6, 6e6]):
        write_state(layout.run(f"r{i}"), RunState(run_id=f"r{i}", state=DONE, particle_steps_per_core_s=value))
    (rate,) = measured_throughput(layout).values()  # one size; from the state files, before throughput.json
    assert rate == pytest.approx(5e6)  # no CPU time recorded: their wall-clock figures


# --- real LIGGGHTS runs ----------------------------------------------------------------------------------------


def states(layout: CampaignLayout) -> dict[str, RunState]:
    return {run_id: read_state(layout.run(run_id)) for run_id in layout.run_ids()}


def wait_until(predicate, what: str, timeout_s: float = 180.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"waited {timeout_s} s for {what}"
        time.sleep(0.05)


def start_runner(layout: CampaignLayout, *args: str) -> subprocess.Popen:
    """``campaign run DIR ARGS`` as a separate process (so it can be killed), output to runner-<n>.txt."""
    log = layout.root.parent / f"runner-{len(list(layout.root.parent.glob('runner-*.txt')))}.txt"
    return subprocess.Popen([sys.executable, "-m", "cli.campaign", "run", str(layout.root), *args],
                            stdout=log.open("w"), stderr=subprocess.STDOUT)


def session_alive(sid: int) -> list[int]:
    """Pids of live (non-zombie) processes in session ``sid``: a run's launcher and its ranks."""
    alive = []
    for process in psutil.process_iter():
        try:
            if os.getsid(process.pid) == sid and process.status() != psutil.STATUS_ZOMBIE:
                alive.append(process.pid)
        except (ProcessLookupError, psutil.Error):
            pass
    return alive


def no_temporary_files(layout: CampaignLayout) -> bool:
    return not list(layout.root.rglob("*.tmp"))


@pytest.mark.liggghts
def test_two_jobs_run_in_parallel_and_broken_decks_fail_with_a_reason(finished_campaign):
    layout, code, roles = finished_campaign
    assert code == 1
    by_id = states(layout)
    rows = {row["run_id"]: row for row in layout.read_manifest()}
    for role in ("good", "good2"):
        state = by_id[roles[role]]
        assert state.state == DONE, state.reason
        assert state.steps == int(rows[roles[role]]["n_steps"]) and state.attempt == 1
        assert abs(state.grains_end - int(rows[roles[role]]["n_particles"])) <= 0.005 * state.grains_end + 1
        assert state.particle_steps_per_core_s > 1e5 and state.core_s == state.wall_s
        assert layout.run(roles[role]).dump_files()
    unknown = by_id[roles["unknown"]]
    assert (unknown.state, unknown.cause, unknown.exit_code) == (FAILED, "error", 1)
    assert "ERROR: Unknown command: not_a_liggghts_command 1" in unknown.reason
    exploding = by_id[roles["exploding"]]
    assert (exploding.state, exploding.cause) == (FAILED, "grains_lost")
    assert exploding.grains_lost > 0 and "timestep is probably too large" in exploding.reason
    good, good2 = by_id[roles["good"]], by_id[roles["good2"]]
    # two at a time: run one after the other, the four would span at least the sum of their times (each run's
    # time is within its worker's busy time); which runs overlapped is up to the machine's load
    starts = [s.child_started for s in by_id.values()]
    ends = [s.child_started + s.wall_s for s in by_id.values()]
    assert max(ends) - min(starts) < sum(s.wall_s for s in by_id.values()) - 0.5
    assert no_temporary_files(layout)
    throughput = json.loads(layout.throughput.read_text())
    assert throughput["count"] == 2 and sorted(throughput["runs"]) == sorted([roles["good"], roles["good2"]])
    per_cpu = [s.particle_steps_per_core_s * s.core_s / s.cpu_s for s in (good, good2)]  # particle-steps / CPU s
    assert measured_throughput(layout) == {int(rows[roles["good"]]["n_particles"]): pytest.approx(sum(per_cpu) / 2)}
    assert throughput["by_size"][0]["count"] == 2 and throughput["schema"] == 2


@pytest.mark.liggghts
def test_kill_9_of_the_runner_then_resume_repeats_no_finished_run(smoke_campaign, capsys):
    layout = smoke_campaign([0.3, 0.39, 0.5, 0.6])
    runner = start_runner(layout, "--jobs", "2")

    def one_done_one_fresh() -> bool:
        """A done run, and one whose LIGGGHTS started after that ended (most of its ~3 s still ahead)."""
        found = states(layout).values()
        ends = [s.child_started + s.wall_s for s in found if s.state == DONE]
        return bool(ends) and any(s.state == RUNNING and s.child_pid and s.child_started > min(ends) - 0.5
                                  for s in found)

    while True:  # stopped, the runner writes no state: what is seen now is what it is killed with
        wait_until(one_done_one_fresh, "a done run and a freshly started one")
        runner.send_signal(signal.SIGSTOP)
        if one_done_one_fresh():
            break
        runner.send_signal(signal.SIGCONT)
    runner.kill()
    runner.wait()
    killed_at = time.time()
    before = states(layout)
    done_bytes = {rid: layout.run(rid).state.read_bytes() for rid, s in before.items() if s.state == DONE}
    killed = [s for s in before.values() if s.state == RUNNING]
    assert killed and all(s.runner_pid == runner.pid for s in killed)

    def outlived_its_runner(s: RunState) -> bool:  # still running, or wrote its screen after the runner died
        return bool(session_alive(s.child_pid)) or layout.run(s.run_id).screen.stat().st_mtime > killed_at

    assert any(outlived_its_runner(s) for s in killed if s.child_pid)  # LIGGGHTS outlives its runner
    done_marker = layout.run(next(iter(done_bytes))).dumps / "kept.txt"
    done_marker.write_text("a finished run's file")
    for s in killed:
        (layout.run(s.run_id).dumps / "dump.999999999.txt").write_text("left by the killed attempt")

    capsys.readouterr()
    assert main(["status", str(layout.root), "--json"]) == 0
    shown = {row["run_id"]: row for row in json.loads(capsys.readouterr().out)}
    assert all(f"stale: its runner (pid {runner.pid}) is gone" in shown[s.run_id]["reason"] for s in killed)

    assert main(["run", str(layout.root), "--jobs", "2"]) == 0
    after = states(layout)
    assert all(s.state == DONE for s in after.values())
    assert {rid: layout.run(rid).state.read_bytes() for rid in done_bytes} == done_bytes  # not rerun
    for s in killed:
        assert after[s.run_id].attempt == 2 and after[s.run_id].runner_pid == os.getpid()
        assert not (layout.run(s.run_id).dumps / "dump.999999999.txt").exists()
        assert not session_alive(s.child_pid)
    assert done_marker.read_text() == "a finished run's file"
    assert sum(s.attempt for s in after.values()) == len(after) + len(killed)
    assert no_temporary_files(layout)


@pytest.mark.liggghts
def test_two_runners_on_one_folder_never_run_a_run_twice(smoke_campaign):
    layout = smoke_campaign([0.3, 0.39, 0.5, 0.6])
    runners = {proc.pid: proc for proc in (start_runner(layout, "--jobs", "1"), start_runner(layout, "--jobs", "1"))}

    def started(pid: int | None = None) -> list[RunState]:
        """Runs whose LIGGGHTS was started (by runner ``pid``), earliest first."""
        found = [s for s in states(layout).values() if s.child_pid and (pid is None or s.runner_pid == pid)]
        return sorted(found, key=lambda s: s.child_started)

    held: list[RunState] = []

    def hold_the_runner_of_a_running_run() -> bool:
        going = [s for s in started() if s.state == RUNNING]
        if not going:
            return False
        runner = runners[going[0].runner_pid]
        runner.send_signal(signal.SIGSTOP)
        if read_state(layout.run(going[0].run_id)) == going[0]:  # still running, past its claim: holds no lock
            held.append(going[0])
            return True
        runner.send_signal(signal.SIGCONT)
        return False

    # Both start at once and race for the claims. So that both surely work at the same time, however the
    # machine's load orders them, the runner of the first running LIGGGHTS is held (SIGSTOP: only its state
    # writes stop, its LIGGGHTS runs on) while that run is marked running, until the other has started a run.
    wait_until(hold_the_runner_of_a_running_run, "a runner to start LIGGGHTS")
    (held_run,) = held
    held_pid = held_run.runner_pid
    (other,) = set(runners) - {held_pid}
    try:
        wait_until(lambda: any(s.child_started > held_run.child_started for s in started(other)),
                   "the other runner to start a run while the first holds one")
    finally:
        runners[held_pid].send_signal(signal.SIGCONT)
    assert all(proc.wait(timeout=300) == 0 for proc in runners.values())
    found = states(layout).values()
    assert all(s.state == DONE and s.attempt == 1 for s in found)  # none twice
    assert {s.runner_pid for s in found} == set(runners)  # both worked
    held_end = held_run.child_started + read_state(layout.run(held_run.run_id)).wall_s
    assert any(held_run.child_started < s.child_started < held_end for s in started(other))  # at the same time


@pytest.mark.liggghts
def test_a_run_without_its_deck_fails_and_the_others_still_run(smoke_campaign):
    layout = smoke_campaign([0.3, 0.39, 0.5])
    gone_deck, gone_folder, good = layout.run_ids()
    layout.run(gone_deck).deck.unlink()
    shutil.rmtree(layout.run(gone_folder).root)
    assert main(["run", str(layout.root), "--jobs", "2"]) == 1
    assert read_state(layout.run(good)).state == DONE
    failed = read_state(layout.run(gone_deck))
    assert (failed.state, failed.cause) == (FAILED, "missing_deck") and "in.liggghts is missing" in failed.reason


@pytest.mark.liggghts
def test_two_mpi_ranks_through_a_task_index(smoke_campaign, capsys):
    layout = smoke_campaign([0.39])
    assert main(["run", str(layout.root), "--task-index", "0", "--ranks", "2"]) == 0
    run_id = layout.run_ids()[0]
    state = read_state(layout.run(run_id))
    assert state.state == DONE and state.ranks == 2, state.reason
    assert state.command[:5] == ["stdbuf", "-o0", "-e0", "mpirun", "--allow-run-as-root"] or os.geteuid() != 0
    assert state.core_s == pytest.approx(2 * state.wall_s, abs=0.01)
    assert "2 by 1 by 1 MPI processor grid" in layout.run(run_id).screen.read_text()
    capsys.readouterr()
    before = layout.run(run_id).state.read_bytes()
    assert main(["run", str(layout.root), "--task-index", "0", "--ranks", "2"]) == 0  # a requeued task
    assert "already done" in capsys.readouterr().out
    assert layout.run(run_id).state.read_bytes() == before


@pytest.mark.liggghts
def test_ctrl_c_stops_the_runs_and_marks_them_interrupted(smoke_campaign):
    layout = smoke_campaign([0.3, 0.39, 0.5])
    runner = start_runner(layout, "--jobs", "2")

    def two_stepping() -> bool:
        going = [s for s in states(layout).values() if s.state == RUNNING and s.child_pid]
        return len(going) == 2 and all(ThermoTail.last_bytes(layout.run(s.run_id).screen).step for s in going)

    wait_until(two_stepping, "two runs past their first time step")
    started = {s.run_id: s for s in states(layout).values() if s.state == RUNNING}
    runner.send_signal(signal.SIGINT)
    assert runner.wait(timeout=60) == 1
    after = states(layout)
    for run_id, was in started.items():
        assert (after[run_id].state, after[run_id].cause) == (FAILED, "interrupted")
        assert "interrupted by SIGINT at step" in after[run_id].reason
        assert not session_alive(was.child_pid)
    (never_started,) = set(after) - set(started)
    assert after[never_started].state == "planned"
    assert no_temporary_files(layout)
    resumed = next(iter(started))
    assert list(layout.run(resumed).root.glob("restart_forced_liggghts_*.data"))  # LIGGGHTS quit on SIGTERM
    assert main(["run", str(layout.root), "--only", resumed]) == 0  # taken up again without --retry-failed
    assert read_state(layout.run(resumed)).attempt == 2
    assert not list(layout.run(resumed).root.glob("restart_forced_liggghts_*.data"))


@pytest.mark.liggghts
def test_a_signal_to_the_whole_job_counts_as_interrupted(smoke_campaign):
    """As scancel does: SIGTERM reaches the runner and LIGGGHTS at once, LIGGGHTS may die first."""
    layout = smoke_campaign([0.39])
    runner = start_runner(layout)
    run_id = layout.run_ids()[0]
    wait_until(lambda: read_state(layout.run(run_id)).child_pid is not None, "LIGGGHTS to start")
    child = read_state(layout.run(run_id)).child_pid
    os.killpg(child, signal.SIGTERM)
    runner.send_signal(signal.SIGTERM)
    assert runner.wait(timeout=60) == 1
    state = read_state(layout.run(run_id))
    assert (state.state, state.cause) == (FAILED, "interrupted") and "interrupted by SIGTERM" in state.reason, state


@pytest.mark.liggghts
def test_timeout_stops_a_run_and_json_progress_tells_machines(smoke_campaign, capsys):
    layout = smoke_campaign([0.39])
    capsys.readouterr()
    assert main(["run", str(layout.root), "--timeout", "1", "--json-progress"]) == 1
    events = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [e["event"] for e in events if e["event"] != "progress"] == ["start", "failed", "end"]
    assert events[-1]["failed"] == 1 and events[-1]["total"] == 1
    state = read_state(layout.run(layout.run_ids()[0]))
    assert (state.state, state.cause) == (FAILED, "timeout") and "limit of 1 s" in state.reason
    assert not session_alive(state.child_pid)
