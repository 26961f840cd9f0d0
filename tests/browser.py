"""Headless Debian chromium, run as tooling-facts.md says (no sandbox as root, no network, a fresh profile)."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync"]


def chromium() -> str:
    """The chromium program; the set-up (make deps) installs Debian's package when it is missing."""
    program = shutil.which("chromium")
    if program is None:
        raise AssertionError("chromium is not installed: run `make deps` (it installs Debian's chromium)")
    return program


def dump_dom(page: Path, budget_ms: int = 10_000) -> str:
    """The page's DOM after its scripts ran (``--dump-dom``), with a virtual-time budget for loading."""
    with tempfile.TemporaryDirectory() as profile:
        done = subprocess.run([chromium(), *FLAGS, f"--user-data-dir={profile}", f"--virtual-time-budget={budget_ms}",
                               "--dump-dom", page.resolve().as_uri()], capture_output=True, text=True, timeout=180,
                              stdin=subprocess.DEVNULL, env=os.environ | {"HOME": profile})
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def screenshot(page: Path, out: Path, width: int = 1300, height: int = 3000) -> Path:
    with tempfile.TemporaryDirectory() as profile:
        done = subprocess.run([chromium(), *FLAGS, f"--user-data-dir={profile}", f"--screenshot={out}",
                               f"--window-size={width},{height}", page.resolve().as_uri()], capture_output=True,
                              text=True, timeout=180, stdin=subprocess.DEVNULL, env=os.environ | {"HOME": profile})
    assert done.returncode == 0 and out.is_file(), done.stderr[-2000:]
    return out


def images(dom: str) -> list[dict[str, str]]:
    """Every <img> of a dumped DOM with its src and data-loaded (set by the report's script)."""
    out = []
    for tag in re.findall(r"<img\b[^>]*>", dom):
        attrs = dict(re.findall(r'([\w-]+)="([^"]*)"', tag))
        out.append(attrs)
    return out
