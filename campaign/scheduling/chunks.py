"""Campaigns larger than one job array: how the runs of a submission are split, and how the throttle holds.

Pure arithmetic, the same for every scheduler (the SLURM words are in :mod:`campaign.scheduling.backends.slurm`).

**Chunks and offsets.** A site bounds a job array three ways (:class:`ArrayLimits`): its task indices
(SLURM's ``MaxArraySize``: indices 0 to MaxArraySize - 1), the tasks in one array (``max_array_tasks``),
and the jobs a user may have queued at once (the association's ``MaxSubmitJobs``; each array task is
one job). :func:`split_into_chunks` cuts the manifest rows of a submission, in order, into the fewest
arrays that respect them; ``chunk_size`` sets the tasks per array by hand. A chunk's task index is its
manifest row less the chunk's ``offset``: 0 whenever all its rows fit below ``MaxArraySize`` (the index
is then the manifest row itself, as in a campaign of one array), else its first row. So with
``MaxArraySize = 4`` seven runs are rows 0-3 at offset 0 (``--array=0-3``) and rows 4-6 at offset 4
(``--array=0-2``). An offset is one number per array, kept in ``scheduler.json`` and in the job script,
and the array's index expression still shows which rows it holds (``0,3`` for rows 4 and 7); an index
map of arbitrary rows would need a table per array to read a task id back.

**The throttle across the campaign.** ``--throttle N`` means at most N runs at a time over every array
(:func:`split_throttle`). The arrays run in ``lanes``: array j may start only when array j - lanes has
ended (a dependency), and each array runs at most ``per_array`` tasks at a time, with
lanes x per_array <= N. Arrays of N tasks or more run one after the other (one lane, ``%N`` each);
smaller ones run N // size side by side.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from campaign.errors import SpecError

__all__ = ["ArrayLimits", "Chunk", "ThrottlePlan", "index_ranges", "split_into_chunks", "split_throttle"]


@dataclass(frozen=True)
class ArrayLimits:
    """What a site allows one submission, each ``None`` when there is no such limit or it is not known.

    Attributes
    ----------
    max_array_size
        Task indices run from 0 to ``max_array_size - 1`` (SLURM ``MaxArraySize``).
    max_array_tasks
        Tasks in one array (SLURM ``SchedulerParameters=max_array_tasks``).
    max_submit_jobs
        The user's jobs queued or running at once, every array task counting as one (``MaxSubmitJobs``).
    chunk_size
        Tasks per array asked for by hand (``--chunk-size``).
    notes
        Where each limit was read, and what could not be seen (shown with the chunk boundaries).
    """

    max_array_size: int | None = None
    max_array_tasks: int | None = None
    max_submit_jobs: int | None = None
    chunk_size: int | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)

    def tasks_per_array(self) -> int | None:
        """The most tasks one array may hold under every limit (``None``: no limit)."""
        bounds = [b for b in (self.max_array_size, self.max_array_tasks, self.max_submit_jobs, self.chunk_size)
                  if b is not None]
        return min(bounds) if bounds else None


@dataclass(frozen=True)
class Chunk:
    """The runs of one job array: manifest row -> run id, and the offset (task index = row - offset)."""

    tasks: dict[int, str]
    offset: int = 0

    @property
    def indices(self) -> list[int]:
        """The array's task indices, in row order."""
        return [row - self.offset for row in sorted(self.tasks)]

    @property
    def rows(self) -> list[int]:
        return sorted(self.tasks)


def index_ranges(indices: Iterable[int]) -> str:
    """Consecutive indices as ranges: ``[0, 1, 2, 5, 7, 8]`` -> ``'0-2,5,7-8'`` (SLURM's array syntax)."""
    ordered = sorted(set(indices))
    if not ordered:
        raise SpecError("a job array needs at least one task index")
    parts: list[str] = []
    start = prev = ordered[0]
    for index in [*ordered[1:], None]:
        if index is not None and index == prev + 1:
            prev = index
            continue
        parts.append(str(start) if start == prev else f"{start}-{prev}")
        if index is not None:
            start = prev = index
    return ",".join(parts)


def split_into_chunks(tasks: Mapping[int, str], limits: ArrayLimits) -> list[Chunk]:
    """Cut ``tasks`` (manifest row -> run id) into the fewest job arrays ``limits`` allow, rows in order.

    Each array holds at most :meth:`ArrayLimits.tasks_per_array` runs whose rows span less than
    ``max_array_size`` (so that row - first row is a valid index); its offset is 0 if its last row is a
    valid index itself, else its first row (see the module docstring).

    Raises
    ------
    SpecError
        If a limit is below 1 (``MaxArraySize = 0`` disables job arrays) or a row is negative.
    """
    for name in ("max_array_size", "max_array_tasks", "max_submit_jobs", "chunk_size"):
        value = getattr(limits, name)
        if value is not None and value < 1:
            what = ("this cluster disables job arrays (MaxArraySize = 0); ask its administrators, or run the "
                    "campaign elsewhere" if name == "max_array_size" and value == 0
                    else f"{name} = {value} must be a whole number >= 1 (tasks per job array)")
            raise SpecError(what)
    rows = sorted(tasks)
    if rows and rows[0] < 0:
        raise SpecError(f"array task index {rows[0]} is negative; indices are 0-based manifest rows")
    per_array = limits.tasks_per_array()
    span = limits.max_array_size
    chunks: list[Chunk] = []
    i = 0
    while i < len(rows):
        first = rows[i]
        j = i
        while j < len(rows) and (per_array is None or j - i < per_array) and (span is None or rows[j] - first < span):
            j += 1
        taken = rows[i:j]
        offset = 0 if span is None or taken[-1] < span else first
        chunks.append(Chunk({row: tasks[row] for row in taken}, offset))
        i = j
    return chunks


@dataclass(frozen=True)
class ThrottlePlan:
    """How ``--throttle`` holds across several arrays (see the module docstring).

    Attributes
    ----------
    per_array
        The ``%N`` of each array (``None``: no throttle).
    lanes
        How many arrays may run side by side: array j waits for array j - lanes to end. With no throttle,
        every array (``lanes`` = their number): none waits.
    """

    per_array: int | None
    lanes: int

    def waits_for(self, position: int) -> int | None:
        """The 0-based position of the array that the one at ``position`` starts after, or ``None``."""
        return position - self.lanes if position >= self.lanes else None


def split_throttle(throttle: int | None, sizes: Sequence[int]) -> ThrottlePlan:
    """Lanes and per-array throttle for arrays of ``sizes`` tasks, so that at most ``throttle`` tasks run.

    >>> split_throttle(2, [4, 3])
    ThrottlePlan(per_array=2, lanes=1)
    >>> split_throttle(5, [2, 2, 2, 1])
    ThrottlePlan(per_array=2, lanes=2)
    """
    if throttle is None:
        return ThrottlePlan(None, max(1, len(sizes)))
    if throttle < 1:
        raise SpecError(f"--throttle = {throttle} must be a whole number >= 1 (runs at a time)")
    largest = max(sizes, default=1)
    lanes = 1 if largest >= throttle else throttle // largest
    return ThrottlePlan(throttle // lanes, lanes)
