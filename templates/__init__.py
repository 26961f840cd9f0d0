"""Jinja templates shipped with the package: LIGGGHTS decks (``decks/``) and job scripts (``jobs/``)."""
from importlib.resources import files
from pathlib import Path


def templates_root() -> Path:
    """The folder holding ``decks/`` and ``jobs/``, wherever the package is installed."""
    return Path(str(files(__name__)))
