"""Execution backends, registered explicitly: one line per backend, imported only when asked for."""
from __future__ import annotations

from importlib import import_module

from campaign.backends.base import Backend, SchedulerView, SubmitOptions
from campaign.errors import SpecError

_REGISTRY: dict[str, str] = {}


def register_backend(name: str, target: str) -> None:
    """Register ``target`` (``"module:Class"``) under ``name``."""
    _REGISTRY[name] = target


register_backend("local", "campaign.backends.local:LocalBackend")
register_backend("slurm", "campaign.backends.slurm:SlurmBackend")


def backend_names() -> list[str]:
    return sorted(_REGISTRY)


def get_backend(name: str, **kwargs) -> Backend:
    """An instance of the backend registered as ``name``."""
    try:
        module_name, class_name = _REGISTRY[name].split(":")
    except KeyError as exc:
        raise SpecError(f"scheduler {name!r} is not known; choose one of {', '.join(backend_names())}") from exc
    return getattr(import_module(module_name), class_name)(**kwargs)


__all__ = ["Backend", "SchedulerView", "SubmitOptions", "backend_names", "get_backend", "register_backend"]
