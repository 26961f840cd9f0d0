"""The schedulers ``campaign submit`` can queue runs with, registered explicitly: one line each.

A scheduler is a :class:`campaign.scheduling.backends.base.Scheduler` in a module of its own, imported only
when asked for (:func:`get_backend`). A new one (PBS, ...) is one module and one line here.
"""
from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

from campaign.errors import SpecError

if TYPE_CHECKING:  # the registry itself imports no scheduler
    from campaign.scheduling.backends.base import Scheduler

_REGISTRY: dict[str, str] = {}


def register_backend(name: str, target: str) -> None:
    """Register ``target`` (``"module:Class"``, a :class:`~campaign.scheduling.backends.base.Scheduler`) under ``name``."""
    _REGISTRY[name] = target


register_backend("local", "campaign.scheduling.backends.local:LocalBackend")
register_backend("slurm", "campaign.scheduling.backends.slurm:SlurmBackend")


def backend_names() -> list[str]:
    return sorted(_REGISTRY)


def get_backend(name: str, **kwargs: Any) -> "Scheduler":
    """An instance of the scheduler registered as ``name``."""
    try:
        module_name, class_name = _REGISTRY[name].split(":")
    except KeyError as exc:
        raise SpecError(f"scheduler {name!r} is not known; choose one of {', '.join(backend_names())}") from exc
    return getattr(import_module(module_name), class_name)(**kwargs)


__all__ = ["backend_names", "get_backend", "register_backend"]
