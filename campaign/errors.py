"""The exception hierarchy of campaign and postprocess, and the one helper that suggests a known key.

Every message names the field, the bad value, the allowed range with units, and what to do.
The CLIs turn these into one line on stderr and exit code 2 (bad input) or 1 (a run failed).
:mod:`physics` has errors of its own (:mod:`physics.errors`); campaign and postprocess turn them into
these where they call physics.
"""
from __future__ import annotations

import difflib
from collections.abc import Iterable


class CampaignError(Exception):
    """Base of every error this project raises on purpose."""


class SpecError(CampaignError, ValueError):
    """The spec (or a cluster profile, or a command-line value) is not acceptable."""


class RunError(CampaignError, RuntimeError):
    """A run or a backend could not do what was asked."""


class LayoutError(CampaignError, ValueError):
    """A campaign folder is missing, incomplete or not a campaign folder."""


class ReadError(CampaignError, ValueError):
    """A dump or profile file cannot be read as asked."""


def did_you_mean(word: str, known: Iterable[str]) -> str | None:
    """The known key a mistyped ``word`` most likely meant, or None.

    A key that starts with the word (or that the word starts with) first, in the order given
    (``cpus`` -> ``cpus_per_node``); else the closest by :func:`difflib.get_close_matches` above 0.5
    (``partion`` -> ``partition``).
    """
    options = list(known)
    near = [k for k in options if k.startswith(word) or word.startswith(k)] or \
        difflib.get_close_matches(word, options, n=1, cutoff=0.5)
    return near[0] if near else None
