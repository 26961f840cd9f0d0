"""Jinja rendering of decks and job scripts: one environment, StrictUndefined, words only through tested filters.

A LIGGGHTS deck can run shell commands and a job script is one, so nothing from the spec or the
command line reaches either as free text. In decks, numbers go through :func:`deck_number` /
:func:`deck_int` and words through :func:`deck_word` / :func:`deck_path` (only ``[A-Za-z0-9_.+-]``);
in job scripts, every word goes through :func:`shell_quote` / :func:`shell_join`.

:func:`environment` finds a template by its name in ``templates/decks/`` and ``templates/jobs/`` (a
name in both folders is refused); :func:`render` renders a deck, :func:`campaign.scheduling.jobscript.render_job_script`
a job script.
"""
from __future__ import annotations

import hashlib
import math
import re
import shlex
from collections.abc import Iterable
from functools import lru_cache
from pathlib import Path
from typing import Any

import jinja2

from campaign.errors import SpecError
from campaign.templates import templates_root

_WORD = re.compile(r"^[A-Za-z0-9_.+\-]+$")


def _defined(value: Any) -> Any:
    """Make a filter fail like StrictUndefined when its input is undefined (filters bypass the check)."""
    if isinstance(value, jinja2.Undefined):
        value._fail_with_undefined_error()
    return value


def deck_number(value: Any) -> str:
    """A finite real as LIGGGHTS reads it, to 12 significant digits (``0.00039``, ``5e+06``)."""
    _defined(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"deck number expected, got {value!r}")
    if not math.isfinite(value):
        raise SpecError(f"deck number must be finite, got {value!r}")
    return f"{float(value):.12g}"


def deck_int(value: Any) -> str:
    """An integer for a deck (step counts, seeds); refuses non-integers."""
    _defined(value)
    if isinstance(value, bool) or not isinstance(value, int):
        if isinstance(value, float) and value.is_integer():
            return str(int(value))
        raise SpecError(f"deck integer expected, got {value!r}")
    return str(value)


def deck_word(value: Any) -> str:
    """An identifier or file name for a deck: letters, digits, ``_ . + -`` only (no spaces, newlines, ``$``)."""
    _defined(value)
    if not isinstance(value, str) or not _WORD.match(value):
        raise SpecError(f"deck word must match [A-Za-z0-9_.+-]+, got {value!r}")
    return value


_PATH = re.compile(r"^[A-Za-z0-9_.+\-]+(/[A-Za-z0-9_.+*\-]+)*$")


def deck_path(value: Any) -> str:
    """A relative file path or dump pattern for a deck (``dumps/dump.*.txt``): words joined by ``/``,
    ``*`` allowed after the first; no spaces, newlines, ``..`` or absolute paths."""
    _defined(value)
    if not isinstance(value, str) or not _PATH.match(value) or ".." in value.split("/"):
        raise SpecError(f"deck path must be relative words joined by '/', got {value!r}")
    return value


def deck_numbers(values: Any) -> str:
    """A space-separated list of :func:`deck_number`."""
    return " ".join(deck_number(v) for v in values)


def shell_quote(value: Any) -> str:
    """One shell word (``shlex.quote``); refuses newlines and non-strings other than ints."""
    _defined(value)
    if isinstance(value, bool) or not isinstance(value, (str, int)):
        raise SpecError(f"job script word expected (a string), got {value!r}")
    text = str(value)
    if "\n" in text or "\r" in text or "\0" in text:
        raise SpecError(f"job script word {text!r} holds a line break; rename the folder or option without it")
    return shlex.quote(text)


def shell_join(words: Iterable[Any]) -> str:
    """Words joined into one shell command line, each through :func:`shell_quote`."""
    return " ".join(shell_quote(w) for w in _defined(words))


#: The template folders, searched in this order.
TEMPLATE_FOLDERS = ("decks", "jobs")


@lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    """The one Jinja environment of decks and job scripts, with every filter of this module."""
    folders = [templates_root() / name for name in TEMPLATE_FOLDERS]
    names = [{p.name for p in folder.glob("*.j2")} for folder in folders]
    twice = sorted(set.intersection(*names))
    if twice:
        raise SpecError(f"template(s) {', '.join(twice)} stand in both {folders[0]} and {folders[1]}; rename one, "
                        f"a template is found by its name alone")
    env = jinja2.Environment(loader=jinja2.FileSystemLoader([str(f) for f in folders]),
                             undefined=jinja2.StrictUndefined, autoescape=False, keep_trailing_newline=True,
                             trim_blocks=True, lstrip_blocks=True)
    env.filters.update(num=deck_number, int=deck_int, word=deck_word, nums=deck_numbers, path=deck_path,
                       shell_quote=shell_quote, shell_join=shell_join)
    return env


def render(template_name: str, context: dict[str, Any]) -> str:
    """Render ``templates/decks/<template_name>`` with ``context``; a missing variable is an error."""
    try:
        return environment().get_template(template_name).render(**context)
    except jinja2.UndefinedError as exc:
        raise SpecError(f"template {template_name}: {exc}") from exc


def templates_sha256(names: list[str]) -> str:
    """A hash over the named deck templates and everything they extend (provenance)."""
    root: Path = templates_root() / "decks"
    digest = hashlib.sha256()
    for name in sorted(set(names) | {"base.liggghts.j2"}):
        digest.update(name.encode())
        digest.update((root / name).read_bytes())
    return digest.hexdigest()
