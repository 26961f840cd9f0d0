"""Issue 12, item 2: no traceback reaches the user from any command on any input, shown by fuzzing.

Hypothesis writes arbitrary state.json, run.json, manifest.csv and spec files (any JSON, any text, any
bytes, and documents shaped like the real ones with values of every type), and every command that reads
them must end with an exit code and at most one error line: status, run (with liggghts off PATH, so
nothing starts), predict, postprocess, plan. The dump readers are fuzzed in tests/test_readers.py.

Issue 23: hypothesis damages the dumps of one run of two (radii, grain counts, ids, steps, NaN, a file cut
short, bytes overwritten), and postprocess must end cleanly with the other run's row unchanged.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
import shutil
import string
from collections.abc import Iterator
from pathlib import Path

import pandas as pd
import pytest
import tomli_w
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from cli.campaign import main as campaign
from campaign.layout import CampaignLayout
from campaign.planning.parameters import PARAMETERS
from campaign.running.state import RunState
from postprocess.pipeline import FAILURE_FLAGS, process_campaign
from postprocess.spreading import FLAGS
from conftest import plan_smoke
from cli.postprocess import main as postprocess
from probes import spreading_campaign

pytestmark = pytest.mark.liggghts
#: ``CAMPAIGN_FUZZ_EXAMPLES=2000`` hunts longer, with new random inputs each time; by default the suite runs the
#: same 30 examples per test (derandomized: a CI run fails only on a change of the code, not of luck)
EXAMPLES = int(os.environ.get("CAMPAIGN_FUZZ_EXAMPLES", "30"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize="CAMPAIGN_FUZZ_EXAMPLES" not in os.environ,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

_MADE: dict[str, CampaignLayout] = {}


def finished(factory: pytest.TempPathFactory) -> CampaignLayout:
    """One short smoke run, planned and run (a done run with dumps), and one planned run beside it."""
    if "finished" not in _MADE:
        layout = plan_smoke(factory.mktemp("fuzz"), [0.39, 0.5])
        assert campaign(["run", str(layout.root), "--only", layout.run_ids()[0]]) == 0
        assert postprocess([str(layout.root), "--no-3d"]) == 0  # results to reuse: a copy with the same dumps is not read again
        _MADE["finished"] = layout
    return _MADE["finished"]


@contextlib.contextmanager
def copy_of(layout: CampaignLayout, folder: Path) -> Iterator[CampaignLayout]:
    target = folder / "camp"
    shutil.rmtree(target, ignore_errors=True)
    shutil.copytree(layout.root, target, copy_function=shutil.copy2)
    try:
        yield CampaignLayout(target)
    finally:
        shutil.rmtree(target, ignore_errors=True)


@contextlib.contextmanager
def without_liggghts() -> Iterator[None]:
    """PATH without liggghts: `campaign run` reads every file but starts nothing."""
    saved = os.environ["PATH"]
    os.environ["PATH"] = "/nonexistent"
    try:
        yield
    finally:
        os.environ["PATH"] = saved


def ends_cleanly(command, argv: list[str]) -> None:
    """``command(argv)`` returns 0, 1 or 2 and says at most one error line; any exception fails the test."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = command(argv)
    assert code in (0, 1, 2), (argv, code)
    assert "Traceback" not in err.getvalue()
    errors = [line for line in err.getvalue().splitlines() if ": error: " in line or ": failed: " in line]
    assert len(errors) <= 1, errors


JSON = st.recursive(st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.floats() | st.text(max_size=20),
                    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=10), inner,
                                                                                max_size=4), max_leaves=12)
STATE_KEYS = [f for f in RunState.__dataclass_fields__ if f != "extra"]
STATE_LIKE = st.dictionaries(st.sampled_from(STATE_KEYS), JSON, max_size=8).map(
    lambda d: {**d, "state": d.get("state", "done")})
ANY_BYTES = st.binary(max_size=300)
ANY_TEXT = st.text(max_size=300)


def as_bytes(value: object) -> bytes:
    if isinstance(value, bytes):
        return value
    if isinstance(value, str):
        return value.encode("utf-8", "surrogatepass")
    return json.dumps(value).encode()


@FUZZ
@given(content=STATE_LIKE | JSON | ANY_TEXT | ANY_BYTES, which=st.sampled_from([0, 1]))
def test_any_state_file_ends_every_command_cleanly(tmp_path_factory, tmp_path, content, which):
    with copy_of(finished(tmp_path_factory), tmp_path) as layout:
        paths = layout.run(layout.run_ids()[which])
        paths.state.write_bytes(as_bytes(content))
        ends_cleanly(campaign, ["status", str(layout.root)])
        ends_cleanly(campaign, ["status", str(layout.root), "--json"])
        with without_liggghts():
            ends_cleanly(campaign, ["run", str(layout.root)])
        ends_cleanly(postprocess, [str(layout.root), "--no-3d"])


SI_KEYS = [p.si_name for p in PARAMETERS]
DERIVED_KEYS = ["n_steps", "n_particles", "timestep_s", "shake_start_step", "domain_m", "grain_diameters_m"]
RUN_LIKE = st.fixed_dictionaries({"si": st.dictionaries(st.sampled_from(SI_KEYS), JSON, max_size=8) | JSON,
                                  "derived": st.dictionaries(st.sampled_from(DERIVED_KEYS), JSON, max_size=6) | JSON})


@FUZZ
@given(content=RUN_LIKE | JSON | ANY_TEXT | ANY_BYTES, which=st.sampled_from([0, 1]))
def test_any_run_json_ends_every_command_cleanly(tmp_path_factory, tmp_path, content, which):
    with copy_of(finished(tmp_path_factory), tmp_path) as layout:
        paths = layout.run(layout.run_ids()[which])
        if isinstance(content, dict) and isinstance(content.get("si"), dict) and isinstance(content.get("derived"),
                                                                                               dict):
            real = paths.read_run_json()  # real values, some of them replaced
            content = {**real, "si": {**real["si"], **content["si"]}, "derived": {**real["derived"],
                                                                                 **content["derived"]}}
        paths.run_json.write_bytes(as_bytes(content))
        ends_cleanly(campaign, ["status", str(layout.root)])
        ends_cleanly(campaign, ["predict", str(layout.root), "--budget-s", "0.5"])
        with without_liggghts():
            ends_cleanly(campaign, ["run", str(layout.root)])
        ends_cleanly(postprocess, [str(layout.root), "--no-3d"])


CELL = st.text(alphabet=string.printable, max_size=12)
MANIFEST_LIKE = st.lists(st.lists(CELL, min_size=1, max_size=4), min_size=0, max_size=5).map(
    lambda rows: "run_id,n_particles,n_steps\n" + "\n".join(",".join(r) for r in rows) + "\n")


@FUZZ
@given(content=MANIFEST_LIKE | ANY_TEXT | ANY_BYTES)
def test_any_manifest_ends_every_command_cleanly(tmp_path_factory, tmp_path, content):
    with copy_of(finished(tmp_path_factory), tmp_path) as layout:
        layout.manifest.write_bytes(as_bytes(content))
        ends_cleanly(campaign, ["status", str(layout.root)])
        ends_cleanly(campaign, ["predict", str(layout.root), "--budget-s", "0.5"])
        with without_liggghts():
            ends_cleanly(campaign, ["run", str(layout.root)])
        ends_cleanly(postprocess, [str(layout.root), "--no-3d"])
        assert not (tmp_path / "outside").exists()


TOML_VALUE = st.recursive(st.booleans() | st.integers(-2**63, 2**63 - 1) | st.floats() | st.text(max_size=12),
                          lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner,
                                                                                       max_size=3), max_leaves=8)
KEYS = st.sampled_from([p.key for p in PARAMETERS] + ["preset", "grid", "frames", "amplitude"])
SPEC_LIKE = st.fixed_dictionaries(
    {"grid": st.dictionaries(st.sampled_from(["amplitude_mm", "frequency_hz", "section_mm2", "seed",
                                              "shake_s", "size_bins"]),
                             st.lists(TOML_VALUE, min_size=0, max_size=3) | TOML_VALUE, max_size=4)},
    optional={"preset": st.sampled_from(["smoke", "demo", "production", "nope"]) | TOML_VALUE}).flatmap(
    lambda doc: st.dictionaries(KEYS, TOML_VALUE, max_size=4).map(lambda extra: {**extra, **doc}))


def _toml(doc: dict) -> bytes:
    try:
        return tomli_w.dumps(doc).encode()
    except (TypeError, ValueError):  # a value TOML cannot write: the raw JSON instead (not TOML either)
        return json.dumps(doc, default=str).encode()


@FUZZ
@given(content=SPEC_LIKE.map(_toml) | ANY_TEXT | ANY_BYTES)
def test_any_spec_ends_plan_cleanly(tmp_path, content):
    spec = tmp_path / "spec.toml"
    spec.write_bytes(as_bytes(content))
    out = tmp_path / "camp"
    shutil.rmtree(out, ignore_errors=True)
    ends_cleanly(campaign, ["plan", str(spec), "--out", str(out)])
    shutil.rmtree(out, ignore_errors=True)


# --- issue 23: one run's dumps damaged, the other run's row unchanged -------------------------------------------

NUMBER_TEXT = st.sampled_from(["nan", "-nan", "inf", "-inf", "0", "-0", "1e308", "-1e308", "1e-300", "0.01", "-1",
                               "2147483648", "9223372036854775808", "1.5", "x", ""]) | \
    st.floats().map(repr) | st.integers(-2**70, 2**70).map(str)
DUMP_DAMAGE = st.one_of(
    st.tuples(st.just("cell"), st.sampled_from(["id", "type", "x", "y", "z", "radius", "vx", "mass"]),
              st.integers(0, 400), NUMBER_TEXT),
    st.tuples(st.just("count"), st.integers(0, 400), st.sampled_from(["as_written", "as_before", "any"]),
              st.integers(-5, 10**6)),
    st.tuples(st.just("step"), NUMBER_TEXT),
    st.tuples(st.just("cut"), st.floats(0.0, 1.0)),
    st.tuples(st.just("bytes"), st.floats(0.0, 1.0), st.binary(min_size=1, max_size=40)))


def damage_dump(path: Path, damage: tuple) -> None:
    """Apply one of :data:`DUMP_DAMAGE` to the text dump ``path``; an edit that finds no header or no such column
    left (an earlier damage of the same file cut or overwrote it) changes nothing."""
    data = path.read_bytes()
    kind = damage[0]
    if kind == "cut":
        path.write_bytes(data[: int(len(data) * damage[1])])
        return
    if kind == "bytes":
        at = int(len(data) * damage[1])
        path.write_bytes(data[:at] + damage[2] + data[at + len(damage[2]):])
        return
    lines = data.decode("utf-8", "surrogateescape").splitlines()
    start = next((i for i, line in enumerate(lines) if line.startswith("ITEM: ATOMS")), None)
    if start is None or start < 4:
        return
    names, atoms = lines[start].split()[2:], [line.split() for line in lines[start + 1:]]
    if kind == "cell":
        _, column, row, text = damage
        cells = atoms[row % len(atoms)] if atoms else []
        if column in names and names.index(column) < len(cells):
            cells[names.index(column)] = text
    elif kind == "step":
        lines[1] = damage[1]
    elif kind == "count":
        _, keep, count, anything = damage
        before = len(atoms)
        atoms = atoms[:keep]
        lines[3] = str({"as_written": len(atoms), "as_before": before, "any": anything}[count])
    text = "\n".join(lines[: start + 1] + [" ".join(cells) for cells in atoms]) + "\n"
    path.write_bytes(text.encode("utf-8", "surrogateescape"))


def _same(a: object, b: object) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


@pytest.mark.timeout(1800)  # 30 examples and 6 named ones, one run analysed again each, on a loaded CI machine
@FUZZ
@given(damages=st.lists(st.tuples(st.integers(0, 40), DUMP_DAMAGE), min_size=1, max_size=3),
       which=st.sampled_from([0, 1]))
# the damages the issue names, tried on every run whatever hypothesis draws: a radius of 0.01 m, half the grains
# with NUMBER OF ATOMS to match, an id twice, a step inside unlike the name's, a NaN, a file cut short
@example(damages=[(10, ("cell", "radius", 0, "0.01"))], which=0)
@example(damages=[(10, ("count", 186, "as_written", 0))], which=1)
@example(damages=[(10, ("cell", "id", 1, "1"))], which=0)
@example(damages=[(10, ("step", "1"))], which=1)
@example(damages=[(10, ("cell", "x", 0, "nan"))], which=0)
@example(damages=[(10, ("cut", 0.5))], which=1)
def test_damaged_dumps_of_one_run_leave_the_other_runs_row_unchanged(tmp_path_factory, tmp_path, damages, which):
    """The analysis (postprocess without its report: tests/reliability/test_frames_checked.py makes the report of a
    damaged run) never raises, drops no run and leaves the undamaged run's row and points as they were; a run it
    refuses is refused by the name of one of its own dumps, and never fitted."""
    with copy_of(spreading_campaign(tmp_path_factory), tmp_path) as layout:
        before = pd.read_csv(layout.results_table).set_index("run_id")
        points_before = pd.read_csv(layout.points_table)
        bad = layout.run_ids()[which]
        good = layout.run_ids()[1 - which]
        files = layout.run(bad).dump_files()
        for frame, damage in damages:
            damage_dump(files[frame % len(files)], damage)
        process_campaign(layout.root, progress=None)  # any exception fails the example
        after = pd.read_csv(layout.results_table).set_index("run_id")
        assert list(after.index) == list(before.index), "no run dropped"
        changed = {c: (before.loc[good, c], after.loc[good, c]) for c in before.columns
                   if not _same(before.loc[good, c], after.loc[good, c])}
        assert not changed, changed
        points_after = pd.read_csv(layout.points_table)
        point_before, point_after = (table[table.run_ids.astype(str).str.contains(good, regex=False)]
                                     for table in (points_before, points_after))
        assert len(point_before) == 1, "the good run is a point of its own (its amplitude is the other's not)"
        pd.testing.assert_frame_equal(point_after.reset_index(drop=True), point_before.reset_index(drop=True),
                                      check_dtype=False)  # a column's dtype follows the other run's point: 0 or NaN
        flag, reason = after.loc[bad, "flag"], str(after.loc[bad, "reason"])
        assert flag in (*FAILURE_FLAGS, *FLAGS), flag
        if flag in ("read_error", "damaged_dump"):
            assert str(layout.run(bad).dumps) in reason, reason  # by the name of its file
            assert math.isnan(after.loc[bad, "mu_eff"]), "a refused run is never fitted"
            assert "np.float64" not in reason and "Traceback" not in reason
