"""A cluster profile: a site's scheduling habits in one small TOML file.

::

    # cluster.toml: every key is optional
    scheduler = "slurm"                 # the backend (campaign submit --scheduler)
    partition = "compute"
    account = "proj-granular"
    time = "04:00:00"                   # time limit per run, [D-]HH:MM:SS
    ranks = 4                           # MPI ranks per run
    throttle = 50                       # at most this many runs at a time, over the whole campaign
    chunk_size = 500                    # runs per job array, by hand (default: the site's limits)
    max_submit_jobs = 1000              # your jobs queued at once, where SLURM does not show MaxSubmitJobs
    cpus_per_node = 48                  # ranks above this are refused: a run must fit on one node
    launcher = "mpirun"                 # how a task starts its MPI ranks
    modules = ["openmpi/4.1", "liggghts/3.8"]   # `module load` lines of the job script
    sbatch_args = ["--qos=normal", "--mem-per-cpu=2G"]

The profile is ``--profile FILE``, else ``DIR/cluster.toml``, else ``~/.config/campaign/cluster.toml``
(``$XDG_CONFIG_HOME/campaign/cluster.toml``), else empty. Command-line options override it.
Values are validated like the spec: :class:`~campaign.errors.SpecError` names the key, the value,
what is allowed and what to do.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from campaign.scheduling.backends import backend_names
from campaign.errors import SpecError, did_you_mean
from campaign.layout import CampaignLayout
from campaign.planning.spec import read_toml

#: How a task may start the MPI ranks of its run. ``mpirun`` inside an allocation of ``--ntasks=R``
#: (Debian's OpenMPI is not built with SLURM's PMI, so ``srun`` cannot start its ranks).
LAUNCHERS = ("mpirun",)
#: Keys of a profile, with what each one holds (for messages).
KEYS: dict[str, str] = {
    "scheduler": "the backend name, e.g. \"slurm\"",
    "partition": "a partition name, e.g. \"compute\"",
    "account": "an account to charge, e.g. \"proj-granular\"",
    "time": "a time limit per run, \"[D-]HH:MM:SS\", e.g. \"04:00:00\"",
    "ranks": "MPI ranks per run, a whole number >= 1",
    "throttle": "runs at a time, a whole number >= 1",
    "chunk_size": "runs per job array, a whole number >= 1",
    "max_submit_jobs": "your jobs in the queue at once (the site's MaxSubmitJobs), a whole number >= 1",
    "cpus_per_node": "CPUs of one node, a whole number >= 1",
    "launcher": f"one of {', '.join(repr(x) for x in LAUNCHERS)}",
    "modules": "a list of module names, e.g. [\"openmpi/4.1\"]",
    "sbatch_args": "a list of extra sbatch options, e.g. [\"--qos=normal\"]",
}
_TIME = re.compile(r"^(?:(?P<days>\d+)-)?(?P<hours>\d+):(?P<minutes>\d{2}):(?P<seconds>\d{2})$")
_MODULE = re.compile(r"^[A-Za-z0-9_.+/@:-]+$")


@dataclass(frozen=True)
class ClusterProfile:
    """A validated cluster profile; ``None`` means "not set here" (the scheduler's default applies)."""

    scheduler: str | None = None
    partition: str | None = None
    account: str | None = None
    time: str | None = None
    ranks: int | None = None
    throttle: int | None = None
    chunk_size: int | None = None
    max_submit_jobs: int | None = None
    cpus_per_node: int | None = None
    launcher: str = "mpirun"
    modules: list[str] = field(default_factory=list)
    sbatch_args: list[str] = field(default_factory=list)
    source: str = "cluster profile"


@dataclass
class SubmitOptions:
    """What one submission asks of the scheduler (the profile's values, overridden on the command line).

    ``throttle`` is the runs at a time over the whole campaign (:mod:`campaign.scheduling.chunks` splits it over
    the arrays); ``chunk_size`` the runs per array, by hand; ``max_submit_jobs`` the user's jobs in the
    queue at once, for sites whose scheduler does not show that limit.
    """

    ranks: int = 1
    partition: str | None = None
    time_limit: str | None = None
    throttle: int | None = None
    account: str | None = None
    extra_args: list[str] = field(default_factory=list)
    dry_run: bool = False
    chunk_size: int | None = None
    max_submit_jobs: int | None = None


def time_limit_seconds(text: str, where: str = "time") -> int:
    """The seconds of a SLURM time limit written ``HH:MM:SS`` or ``D-HH:MM:SS``.

    Raises :class:`SpecError` for any other form, minutes or seconds above 59, or a zero limit.
    """
    match = _TIME.match(text.strip()) if isinstance(text, str) else None
    if match is None:
        raise SpecError(f"{where} = {text!r} is not a time limit; write HH:MM:SS or D-HH:MM:SS, "
                        f"e.g. '04:00:00' for 4 hours or '1-12:00:00' for 36 hours")
    days, hours, minutes, seconds = (int(match.group(k) or 0) for k in ("days", "hours", "minutes", "seconds"))
    if minutes > 59 or seconds > 59:
        raise SpecError(f"{where} = {text!r}: minutes and seconds must be 00-59; "
                        f"write longer limits with more hours or days, e.g. '1-12:00:00'")
    total = ((days * 24 + hours) * 60 + minutes) * 60 + seconds
    if total == 0:
        raise SpecError(f"{where} = {text!r} is zero; give a limit of at least 00:01:00 "
                        f"(SLURM counts whole minutes) or leave it out for the partition's default")
    return total


def check_whole(value: Any, where: str, minimum: int = 1) -> int:
    """``value`` as an int >= ``minimum``, else :class:`SpecError` (booleans are not numbers here)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise SpecError(f"{where} = {value!r} must be a whole number >= {minimum}, not a "
                        f"{type(value).__name__}; write it without quotes or decimals, e.g. 4")
    if value < minimum:
        raise SpecError(f"{where} = {value} is below {minimum}; give a whole number >= {minimum}")
    return value


def check_ranks_fit(ranks: int, cpus_per_node: int | None, where: str) -> None:
    """Refuse more MPI ranks per run than one node has CPUs (a run does not span nodes)."""
    if cpus_per_node is not None and ranks > cpus_per_node:
        raise SpecError(f"{where}: ranks = {ranks} is above cpus_per_node = {cpus_per_node}; a run must fit on "
                        f"one node: use --ranks {cpus_per_node} or fewer, or fix cpus_per_node in the profile")


def _string(value: Any, where: str, key: str) -> str:
    if not isinstance(value, str) or not value.strip() or any(c.isspace() for c in value.strip()):
        raise SpecError(f"{where} = {value!r} must be one word in quotes: {KEYS[key]}")
    return value.strip()


def _string_list(value: Any, where: str, key: str) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise SpecError(f"{where} = {value!r} must be a list of strings: {KEYS[key]}")
    return [v.strip() for v in value]


def parse_profile(doc: dict[str, Any], source: str = "cluster profile") -> ClusterProfile:
    """Validate a parsed profile document; raise :class:`SpecError` naming ``source`` and the key."""
    values: dict[str, Any] = {}
    for key, value in doc.items():
        where = f"{source}: {key}"
        if key not in KEYS:
            near = did_you_mean(key, KEYS)
            hint = f"did you mean {near!r}?" if near else f"known keys: {', '.join(sorted(KEYS))}"
            raise SpecError(f"{source}: unknown key {key!r}; {hint}")
        if key in ("scheduler", "partition", "account"):
            values[key] = _string(value, where, key)
        elif key == "time":
            time_limit_seconds(value, where)
            values[key] = value.strip()
        elif key in ("ranks", "throttle", "chunk_size", "max_submit_jobs", "cpus_per_node"):
            values[key] = check_whole(value, where)
        elif key == "launcher":
            if value not in LAUNCHERS:
                raise SpecError(f"{where} = {value!r} is not supported; use one of "
                                f"{', '.join(repr(x) for x in LAUNCHERS)} (srun cannot start Debian's "
                                f"OpenMPI ranks: it is not built with SLURM's PMI)")
            values[key] = value
        elif key == "modules":
            modules = _string_list(value, where, key)
            for name in modules:
                if not _MODULE.match(name):
                    raise SpecError(f"{where}: {name!r} is not a module name (letters, digits and ._+/@:- only); "
                                    f"write one module per list item, e.g. modules = [\"openmpi/4.1\"]")
            values[key] = modules
        elif key == "sbatch_args":
            args = _string_list(value, where, key)
            for arg in args:
                check_sbatch_arg(arg, where)
            values[key] = args
    if "scheduler" in values and values["scheduler"] not in backend_names():
        raise SpecError(f"{source}: scheduler = {values['scheduler']!r} is not a queueing backend; "
                        f"choose one of {', '.join(backend_names())}")
    profile = ClusterProfile(source=source, **values)
    if profile.ranks is not None:
        check_ranks_fit(profile.ranks, profile.cpus_per_node, source)
    return profile


def check_sbatch_arg(arg: str, where: str = "--sbatch-arg") -> str:
    """An extra scheduler option must be one option word (``--qos=normal``), on one line."""
    if not arg.startswith("-") or "\n" in arg or not arg.strip():
        raise SpecError(f"{where}: {arg!r} is not an sbatch option; give options like '--qos=normal' "
                        f"(on the command line: --sbatch-arg=--qos=normal)")
    name = arg.split("=", 1)[0]
    if name in RESERVED_SBATCH_OPTIONS or (not name.startswith("--") and name[:2] in RESERVED_SHORT_OPTIONS):
        raise SpecError(f"{where}: {arg!r} sets what campaign submit decides itself (the array of runs, the job "
                        f"name, the output files, the working folder); leave it out: use --throttle for %M "
                        f"and --only-failed to choose runs")
    return arg


#: sbatch options that campaign submit sets: an extra argument may not override them.
RESERVED_SBATCH_OPTIONS = ("--array", "--job-name", "--output", "--error", "--chdir", "--parsable", "--wrap")
RESERVED_SHORT_OPTIONS = ("-a", "-J", "-o", "-e", "-D")


def load_profile(path: Path) -> ClusterProfile:
    """Read and validate the profile at ``path``."""
    path = Path(path)
    doc = read_toml(path, "cluster profile", "write one (see docs/cluster.md) or leave out --profile")
    return parse_profile(doc, source=str(path))


def user_profile_path() -> Path:
    """``$XDG_CONFIG_HOME/campaign/cluster.toml``, by default ``~/.config/campaign/cluster.toml``."""
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "campaign" / "cluster.toml"


def find_profile(layout: CampaignLayout, explicit: Path | None = None) -> ClusterProfile:
    """The profile that applies: ``explicit``, else the campaign's, else the user's, else an empty one."""
    if explicit is not None:
        return load_profile(explicit)
    for candidate in (layout.cluster_profile, user_profile_path()):
        if candidate.is_file():
            return load_profile(candidate)
    return ClusterProfile(source="no cluster profile")


def resolve_options(profile: ClusterProfile, *, ranks: int | None = None, partition: str | None = None,
                    time_limit: str | None = None, throttle: int | None = None, account: str | None = None,
                    extra_args: list[str] | None = None, dry_run: bool = False, chunk_size: int | None = None,
                    max_submit_jobs: int | None = None) -> SubmitOptions:
    """Submit options from the profile, each overridden by the command-line value when one is given.

    Extra sbatch arguments add up: the profile's first, then the command line's (sbatch keeps the
    last of a repeated option, so the command line wins there too).
    """
    if ranks is not None:
        check_whole(ranks, "--ranks")
    for value, flag in ((throttle, "--throttle"), (chunk_size, "--chunk-size"), (max_submit_jobs, "--max-submit-jobs")):
        if value is not None:
            check_whole(value, flag)
    if time_limit is not None:
        time_limit_seconds(time_limit, "--time")
    for arg in extra_args or []:
        check_sbatch_arg(arg)
    for value, flag in ((partition, "--partition"), (account, "--account")):
        if value is not None and (not value.strip() or any(c.isspace() for c in value)):
            raise SpecError(f"{flag} = {value!r} must be one word (a name without spaces)")
    resolved_ranks = ranks if ranks is not None else (profile.ranks or 1)
    check_ranks_fit(resolved_ranks, profile.cpus_per_node,
                    f"--ranks with {profile.source}" if ranks is not None else profile.source)
    return SubmitOptions(
        ranks=resolved_ranks,
        partition=partition if partition is not None else profile.partition,
        time_limit=time_limit if time_limit is not None else profile.time,
        throttle=throttle if throttle is not None else profile.throttle,
        account=account if account is not None else profile.account,
        extra_args=[*profile.sbatch_args, *(extra_args or [])],
        dry_run=dry_run,
        chunk_size=chunk_size if chunk_size is not None else profile.chunk_size,
        max_submit_jobs=max_submit_jobs if max_submit_jobs is not None else profile.max_submit_jobs,
    )


def with_scheduler(profile: ClusterProfile, scheduler: str | None) -> str:
    """The scheduler to use: the command line's, else the profile's, else ``slurm``."""
    return scheduler or profile.scheduler or "slurm"


__all__ = ["ClusterProfile", "KEYS", "LAUNCHERS", "SubmitOptions", "check_ranks_fit", "check_sbatch_arg", "check_whole",
           "find_profile", "load_profile", "parse_profile", "resolve_options", "time_limit_seconds",
           "user_profile_path", "with_scheduler"]
