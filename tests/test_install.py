"""A non-editable install (a wheel, as a user or a cluster gets it) still finds the templates and plans."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    target = tmp_path_factory.mktemp("site")
    build = tmp_path_factory.mktemp("build")
    # --no-deps: the dependencies are those of this venv; --no-build-isolation: build with its setuptools
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--target", str(target), str(ROOT)], check=True, cwd=build,
                   env=os.environ | {"PIP_NO_INPUT": "1"})
    return target


def run_installed(target, code, cwd):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"PYTHONPATH": str(target)}
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True)


def test_wheel_ships_every_template(installed, tmp_path):
    code = ("import campaign.templates as t, pathlib; root = t.templates_root(); "
            "print(root); print(sorted(p.name for p in root.rglob('*.j2')))")
    done = run_installed(installed, code, tmp_path)
    assert done.returncode == 0, done.stderr
    root, names = done.stdout.splitlines()
    assert root.startswith(str(installed)), "templates come from the installed copy, not the source tree"
    assert {"base.liggghts.j2", "tray.liggghts.j2", "lab.liggghts.j2", "tray_mesh.stl.j2"} <= set(eval(names))


def test_installed_copy_plans_a_campaign(installed, tmp_path):
    (tmp_path / "s.toml").write_text('preset = "smoke"\nframe = "lab"\n[grid]\namplitude_mm = [0.39]\n'
                                     'frequency_hz = [28]\nsection_mm2 = [10]\n')
    code = "import sys; from cli.campaign import main; sys.exit(main(['plan', 's.toml', '--out', 'c']))"
    done = run_installed(installed, code, tmp_path)
    assert done.returncode == 0, done.stderr
    decks = list((tmp_path / "c" / "runs").glob("*/in.liggghts"))
    assert len(decks) == 1 and "viblin" in decks[0].read_text()
    for name in ("floor", "wall_lo", "wall_hi"):
        assert len(list((tmp_path / "c" / "runs").glob(f"*/{name}.stl"))) == 1


def test_wheel_ships_every_package_of_the_source_tree(installed, tmp_path):
    packages = sorted(".".join(p.parent.relative_to(ROOT).parts) for p in ROOT.glob("*/**/__init__.py")
                      if p.parent.parts[len(ROOT.parts)] in ("campaign", "postprocess"))
    assert "postprocess.readers" in packages
    code = "import importlib, sys; [importlib.import_module(m) for m in sys.argv[1:]]; print('ok')"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"PYTHONPATH": str(installed)}
    done = subprocess.run([sys.executable, "-c", code, *packages], cwd=tmp_path, env=env, capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr
