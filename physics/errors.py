"""The errors of :mod:`physics`. Callers translate them into their own at their boundary.

``campaign`` turns a :class:`DomainError` into a ``SpecError`` (bad input) and a
:class:`StepLimitError` into a ``RunError`` (a computation it cannot finish), keeping the message.
"""
from __future__ import annotations

import math

__all__ = ["ConvergenceError", "DomainError", "PhysicsError", "StepLimitError"]


class PhysicsError(Exception):
    """Base of every error :mod:`physics` raises on purpose."""


class DomainError(PhysicsError, ValueError):
    """An argument lies outside the domain where the function is defined; the message names it and the range."""


class ConvergenceError(PhysicsError, ArithmeticError):
    """An iteration did not converge within its limit."""


class StepLimitError(PhysicsError, ArithmeticError):
    """The continuum model would take more than ``max_steps`` time steps; ``steps_needed`` estimates how many.

    Parameters
    ----------
    max_steps : int
        The limit that was reached.
    reached_s : float
        Model time reached when the limit was hit (s).
    end_s : float
        Model time asked for (s).
    """

    def __init__(self, max_steps: int, reached_s: float, end_s: float) -> None:
        self.max_steps, self.reached_s, self.end_s = max_steps, reached_s, end_s
        self.steps_needed = math.ceil(max_steps * end_s / reached_s) if reached_s > 0 else math.inf
        super().__init__(f"the continuum model needs about {self.steps_needed:,} time steps to reach "
                         f"t = {end_s:.3g} s (it reached {reached_s:.3g} s in max_steps = {max_steps:,}); coarsen "
                         f"the grid (fewer cells), shorten the prediction, use a larger friction, or raise max_steps")
