"""What a plan will cost before anything is written: core-hours, dump files and bytes, and the planner's memory.

``campaign plan`` adds up :func:`run_output` over the runs, prints it beside the core-hours, and refuses
(:func:`check_limits`) a plan above any of the limits below unless ``--yes``: they are the sizes above
which a campaign is more likely a slip (``frames_per_period = 100`` at 200 Hz for 1000 s: 2e7 dump
files) than a plan, and each is one a shared machine or a cluster quota notices. A plan whose dumps
would not fit the free space of the disk it is planned on is refused the same way. Before a grid is
built, :func:`check_memory` refuses one whose planning would not fit in memory (never overridden), and
:func:`check_grid_size` one whose number of runs alone passes a limit (counted from the grid's axes: every run is
a folder of :data:`RUN_FOLDER_FILES` files and at least one dump frame), so that a grid of a million runs is
refused at once instead of after building every run's scene.

Measured on the demo scene (891 grains, LIGGGHTS 3.8 ``dump custom`` with 10 columns at its default 6
significant digits): 96 bytes per grain per frame and a 158-byte header; screen, log, deck, run.json
and state.json hold about 50 kB per run.
"""
from __future__ import annotations

import math
import os
import resource
import shutil
from dataclasses import dataclass
from pathlib import Path

import psutil

from campaign.errors import SpecError

#: bytes of one grain's line in a text dump (10 columns, 6 significant digits), measured
DUMP_BYTES_PER_GRAIN = 96
#: bytes of a dump frame's 9 header lines, measured
DUMP_HEADER_BYTES = 160
#: files of a run folder besides its dumps: in.liggghts, run.json, state.json, screen.txt, log.liggghts
RUN_FOLDER_FILES = 5
#: bytes of those files together (the screen and log hold about 400 thermo lines each), measured
RUN_FOLDER_BYTES = 50_000

#: above these a plan needs --yes
MAX_FILES = 1_000_000
MAX_BYTES = 100e9
MAX_CORE_HOURS = 10_000.0
#: memory the streaming planner holds per run (its id, in three collections), measured with tracemalloc
PLAN_BYTES_PER_RUN = 600
#: a plan may take at most this share of the memory available
MEMORY_SHARE = 0.5


@dataclass
class PlanTotals:
    """What the planned runs add up to."""

    runs: int = 0
    particles: int = 0
    steps: int = 0
    core_seconds: float = 0.0
    dump_files: int = 0
    dump_bytes: float = 0.0
    other_files: int = 0
    other_bytes: float = 0.0

    @property
    def core_hours(self) -> float:
        return self.core_seconds / 3600.0

    @property
    def files(self) -> int:
        return self.dump_files + self.other_files

    @property
    def bytes(self) -> float:
        return self.dump_bytes + self.other_bytes

    def add(self, n_particles: int, n_steps: int, core_seconds: float, frames: int, extra_files: int = 0) -> None:
        """Add one run of ``n_particles`` grains, ``n_steps`` steps and ``frames`` dump frames, with
        ``extra_files`` besides the usual ones (the lab frame's tray meshes)."""
        self.runs += 1
        self.particles += n_particles
        self.steps += n_steps
        self.core_seconds += core_seconds
        self.dump_files += frames
        self.dump_bytes += frames * (DUMP_HEADER_BYTES + DUMP_BYTES_PER_GRAIN * n_particles)
        self.other_files += RUN_FOLDER_FILES + extra_files
        self.other_bytes += RUN_FOLDER_BYTES


def frames_of(shake_steps: int, dump_every_steps: int) -> int:
    """Dump frames of one run: one every ``dump_every_steps`` over the shaking, the first at its start."""
    return shake_steps // dump_every_steps + 1


def size_words(n_bytes: float) -> str:
    """``12.3 GB`` (decimal units)."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.3g} {unit}"
    return f"{n_bytes:.0f} B"


def free_bytes(folder: Path) -> float:
    """Free space of the disk ``folder`` is (or will be) on, bytes (its nearest existing parent's)."""
    folder = Path(folder).absolute()
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return float(shutil.disk_usage(folder).free)


def check_limits(totals: PlanTotals, folder: Path, yes: bool) -> None:
    """Raise :class:`SpecError` for a plan above :data:`MAX_FILES`, :data:`MAX_BYTES`, :data:`MAX_CORE_HOURS`
    or the free space of ``folder``'s disk, unless ``yes``; the message lists each, and what to lower."""
    if yes:
        return
    free = free_bytes(folder)
    over = []
    if totals.files > MAX_FILES:
        over.append(f"{totals.files:,} files ({totals.dump_files:,} dump frames; limit {MAX_FILES:,})")
    if totals.bytes > min(MAX_BYTES, free):
        over.append(f"{size_words(totals.bytes)} of output (limit {size_words(MAX_BYTES)}; {size_words(free)} free "
                    f"on the disk of {folder})")
    if totals.core_hours > MAX_CORE_HOURS:
        over.append(f"~{totals.core_hours:,.0f} core-hours (limit {MAX_CORE_HOURS:,.0f})")
    if over:
        raise SpecError(f"the plan of {totals.runs:,} run{'' if totals.runs == 1 else 's'} would need {'; '.join(over)}; nothing was written: "
                        f"lower frames_per_period, shake_s or the number of grid values, or pass --yes to plan it "
                        f"as it is")


def check_grid_size(n_runs: int, folder: Path, yes: bool, source: str) -> None:
    """Raise :class:`SpecError`, unless ``yes``, before any run is built, when ``n_runs`` runs (the product of the
    grid's axes) pass a limit of :func:`check_limits` whatever each run holds: each is at least a folder of
    :data:`RUN_FOLDER_FILES` files, :data:`RUN_FOLDER_BYTES` and one dump frame."""
    if yes:
        return
    least = PlanTotals(runs=n_runs, dump_files=n_runs, other_files=n_runs * RUN_FOLDER_FILES,
                       other_bytes=float(n_runs) * RUN_FOLDER_BYTES)
    free = free_bytes(folder)
    over = []
    if least.files > MAX_FILES:
        over.append(f"at least {least.files:,} files (each run is a folder of {RUN_FOLDER_FILES} files and at least "
                    f"one dump frame; limit {MAX_FILES:,})")
    if least.bytes > min(MAX_BYTES, free):
        over.append(f"at least {size_words(least.bytes)} (limit {size_words(MAX_BYTES)}; {size_words(free)} free on "
                    f"the disk of {folder})")
    if over:
        most = max(1, min(MAX_FILES // (RUN_FOLDER_FILES + 1), int(min(MAX_BYTES, free) // RUN_FOLDER_BYTES)))
        raise SpecError(f"{source}: the grid holds {n_runs:,} runs, which would need {'; '.join(over)}, counted from "
                        f"its axes before any run was built; nothing was written: use fewer grid values (at most "
                        f"about {most:,} runs), or pass --yes to plan it as it is")


def available_memory_bytes() -> float:
    """Memory this process may still take: the system's available memory, or less under an address-space
    limit (``ulimit -v``, a batch system's cap)."""
    available = float(psutil.virtual_memory().available)
    soft, _hard = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        used = float(psutil.Process(os.getpid()).memory_info().vms)
        available = min(available, max(0.0, soft - used))
    return available


def planning_memory_bytes(n_runs: int) -> float:
    """Memory the streaming planner needs for ``n_runs`` runs (it holds their ids, not their decks)."""
    return float(PLAN_BYTES_PER_RUN * n_runs)


def check_memory(n_runs: int, source: str) -> None:
    """Raise :class:`SpecError` before a grid of ``n_runs`` is built if planning it would take more than
    :data:`MEMORY_SHARE` of the memory available."""
    need, available = planning_memory_bytes(n_runs), available_memory_bytes()
    if need > MEMORY_SHARE * available:
        most = max(1, math.floor(MEMORY_SHARE * available / PLAN_BYTES_PER_RUN))
        raise SpecError(f"{source}: planning {n_runs:,} runs needs about {size_words(need)} of memory, more than "
                        f"{MEMORY_SHARE:.0%} of the {size_words(available)} available to this process; allowed: "
                        f"about {most:,} runs here; split the grid into several specs, or plan on a machine with "
                        f"more memory")


__all__ = ["MAX_BYTES", "MAX_CORE_HOURS", "MAX_FILES", "PlanTotals", "check_grid_size", "check_limits",
           "check_memory", "frames_of", "size_words"]
