"""The lab frame on the real binary: the tray (floor and end walls) moves as a(cos wt - 1) from rest, and the two
frames give the same spreading and the same layer velocity at stroboscopic frames.

Measured before these tests were written (notes: issue11-findings.md sections 1-2): the mesh follows a(cos wt - 1)
within 3.9e-4 a with viblin phase 0 (the Euler sum of the velocity, w dt/2 = 2.7e-4 a, and the 6 digits of
dump mesh/stl); one run's W^3 - W0^3 at 7 T scatters by 3.7-5% between seeds (a single seed differed by -10.5%
between the frames); the mean grain velocity at stroboscopic frames by 0.3 mm/s.
"""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from campaign import shell
from campaign.layout import TRAY_MESHES
from conftest import plan_smoke
from postprocess.dumps import iter_frames
from physics.grains import volume_moments

pytestmark = pytest.mark.liggghts


def stl_vertices(path):
    return np.array([[float(v) for v in line.split()[1:]] for line in path.read_text().splitlines()
                     if line.strip().startswith("vertex")])


def test_lab_tray_moves_as_a_cos_wt_minus_1_from_rest(tmp_path):
    layout = plan_smoke(tmp_path, [0.39], frame="lab")
    run = layout.run(layout.run_ids()[0])
    record = run.read_run_json()
    derived, a = record["derived"], record["si"]["amplitude_m"]
    # the planned deck, with the tray meshes dumped every 100 steps while it shakes (0.04 s, 1.1 periods)
    deck = run.deck.read_text()
    last_run = deck.rindex("\nrun ") + 1
    meshes = " ".join(f"{name}_mesh" for name in TRAY_MESHES)
    (run.root / "meshes").mkdir()
    (run.root / "mesh-check.liggghts").write_text(
        deck[:last_run] + f"dump meshes all mesh/stl 100 meshes/tray_*.stl {meshes}\n" + deck[last_run:])
    done = shell.run(shell.liggghts_command("mesh-check.liggghts", "log.mesh-check"), cwd=run.root, timeout=300)
    assert done.returncode == 0 and "ERROR" not in done.stdout, done.stdout[-2000:]
    start = np.vstack([stl_vertices(run.tray_mesh(name)) for name in TRAY_MESHES])  # as planned, in place
    files = sorted((run.root / "meshes").glob("tray_*.stl"), key=lambda p: int(re.findall(r"\d+", p.name)[-1]))
    assert len(files) >= derived["shake_steps"] // 100 - 1
    omega, dt = derived["omega_rad_s"], derived["timestep_s"]
    worst, reach = 0.0, 0.0
    for path in files:
        step = int(re.findall(r"\d+", path.name)[-1])
        t = (step - derived["shake_start_step"]) * dt
        vertices = stl_vertices(path)
        assert vertices.shape == start.shape == (18, 3)
        assert np.abs(vertices[:, 1:] - start[:, 1:]).max() < 1e-12, "the tray moves along x only"
        dx = vertices[:, 0] - start[:, 0]
        worst = max(worst, float(np.abs(dx - a * (math.cos(omega * t) - 1.0)).max()))
        reach = max(reach, float(np.abs(dx).max()))
    print(f"tray motion: worst {worst / a:.2e} a, reach {reach / a:.5f} a")
    # measured 1.27e-4 a: the 6 digits of dump mesh/stl (docs/scene.md, docs/liggghts-measured.md)
    assert worst < 2e-4 * a, f"floor and end walls follow a(cos wt - 1) within {worst / a:.2e} a"
    assert reach == pytest.approx(2 * a, rel=1e-3), "over a period the tray reaches x = -2a"


def strobe_series(layout, run_id):
    """(t_s, W^3 - W0^3 in m^3) of every frame, and the mass-weighted mean grain vx (m/s) of each stroboscopic
    frame t = nT, n >= 1."""
    run = layout.run(run_id)
    derived = run.read_run_json()["derived"]
    times, w3, strobe_vx = [], [], []
    for frame in iter_frames(run.dump_files(), ["type", "x", "vx", "radius", "mass"],
                             timestep_s=derived["timestep_s"], time_origin_step=derived["shake_start_step"]):
        grains = frame.data[frame.data["type"] == 1]
        _, variance, _ = volume_moments(grains["x"].to_numpy(), grains["radius"].to_numpy())
        times.append(frame.time_s)
        w3.append((20.0 * variance) ** 1.5)
        steps = frame.timestep - derived["shake_start_step"]
        if steps > 0 and steps % derived["steps_per_period"] == 0:
            strobe_vx.append(float(np.average(grains["vx"], weights=grains["mass"])))
    w3 = np.array(w3)
    return np.array(times), w3 - w3[0], np.array(strobe_vx)


def by_frame(layout):
    out = {"tray": [], "lab": []}
    for run_id in layout.run_ids():
        out[layout.run(run_id).read_run_json()["si"]["frame"]].append(strobe_series(layout, run_id))
    return out


def test_both_frames_spread_alike_and_move_alike_at_stroboscopic_frames(frames_campaign):
    series = by_frame(frames_campaign)
    assert len(series["tray"]) == len(series["lab"]) == 3
    period = frames_campaign.run(frames_campaign.run_ids()[0]).read_run_json()["derived"]["period_s"]
    spread, velocity = {}, {}
    for frame, runs in series.items():
        at_7t = [np.interp(7 * period, t, dw3) for t, dw3, _ in runs]
        spread[frame] = (np.mean(at_7t), np.std(at_7t, ddof=1))
        velocity[frame] = (np.mean([vx.mean() for _, _, vx in runs]), np.std([vx.mean() for _, _, vx in runs],
                                                                             ddof=1))
        assert all(len(vx) == 7 for _, _, vx in runs)
    print("W^3 - W0^3 at 7T (mm^3):", {k: (v[0] * 1e9, v[1] * 1e9) for k, v in spread.items()},
          "strobe vx (mm/s):", {k: (v[0] * 1e3, v[1] * 1e3) for k, v in velocity.items()})
    # one run scatters by 3.7-5% at 7T (6 seeds, per frame): the difference of two 3-seed means has an sd of
    # about 4.5% sqrt(2/3) = 3.7%, and 10% is 2.7 of those
    assert spread["lab"][0] == pytest.approx(spread["tray"][0], rel=0.10)
    # the strobe velocity: 0.3 mm/s per run, 0.25 mm/s for the difference of 3-seed means; the old lab deck
    # (viblin phase pi/2, a tray that started at full speed) gave +54 against +20 mm/s
    assert velocity["tray"][0] > 0.01, "the layer moves forward relative to the tray at t = nT"
    # docs/scene.md's 19.5 and 19.1 mm/s (measured with one run at a time: 19.48 +- 0.27 and 19.12 +- 0.52)
    assert 0.018 < velocity["tray"][0] < 0.021 and 0.018 < velocity["lab"][0] < 0.021
    assert abs(velocity["lab"][0] - velocity["tray"][0]) < 1.0e-3
