"""Where a calibration puts its next runs: CMA-ES (``cma``) in the unit box, one batch at a time.

The sampler is a well-kept library, not a hand-written search: ``cma`` 4.x, chosen over GrainLearning 2.0.5 by the
measured comparison of docs/calibration.md. It runs in unit-box coordinates (each parameter's range mapped to
[0, 1], bounds enforced by cma's own ``BoundTransform``), with ``popsize`` equal to the batch size, so that a
generation is a batch of runs. It only places runs: the estimate comes from
:mod:`studies.calibration_posterior`, fitted to the runs, so a report never depends on the sampler's insides.

Its state is a cache of the ledger (``DIR/calibration/``): pickled by cma itself (the strategy carries its own
random generator, so a resumed calibration asks the same points bit for bit), and, if the pickle was written by
another version of cma, rebuilt by replaying the ledger (the same seed, each batch asked and checked against the
recorded points, told the recorded values).
"""
from __future__ import annotations

import pickle
from collections.abc import Sequence
from dataclasses import dataclass

import cma
import numpy as np
from numpy.typing import NDArray

from campaign.errors import SpecError

FloatArray = NDArray[np.float64]

#: the initial step of the search, in unit-box coordinates (a third of every range)
INITIAL_SIGMA = 0.3
CMA_VERSION = cma.__version__


@dataclass(frozen=True)
class Asked:
    """One asked batch: the points in unit-box coordinates, as cma gave them."""

    unit: tuple[tuple[float, ...], ...]


class CmaSampler:
    """CMA-ES over ``dimension`` parameters in the unit box, batches of ``batch_size``, seeded by ``seed``."""

    def __init__(self, dimension: int, batch_size: int, seed: int) -> None:
        self.dimension, self.batch_size, self.seed = dimension, batch_size, seed
        self._random = np.random.RandomState(seed)  # the strategy's own generator: pickled with it
        options = {"bounds": [0.0, 1.0], "popsize": batch_size, "randn": self._random.randn, "seed": np.nan,
                   "verbose": -9, "verb_log": 0, "verb_disp": 0}
        if dimension == 1:
            # cma needs two coordinates; the second is a dummy that the calibration never reads
            self._es = cma.CMAEvolutionStrategy([0.5, 0.5], INITIAL_SIGMA, options)
        else:
            self._es = cma.CMAEvolutionStrategy([0.5] * dimension, INITIAL_SIGMA, options)
        self._pending: list[FloatArray] | None = None
        #: batches told so far
        self.told = 0

    def ask(self) -> Asked:
        """The next batch (unit-box coordinates); asking again before :meth:`tell` gives the same batch."""
        if self._pending is None:
            self._pending = [np.asarray(u, float) for u in self._es.ask()]
        return Asked(tuple(tuple(float(v) for v in u[: self.dimension]) for u in self._pending))

    def tell(self, asked: Asked, values: Sequence[float]) -> None:
        """The batch's objective values (chi-square), in the order asked; NaN for a point whose runs failed.

        cma takes a short batch but silently accepts NaN: failed points are left out, and a batch with fewer
        than two values is not told (the strategy then asks again from where it was)."""
        if self._pending is None:
            raise RuntimeError("tell() without ask()")
        if len(values) != len(self._pending):
            raise ValueError(f"{len(values)} values for a batch of {len(self._pending)}")
        kept = [(u, float(v)) for u, v in zip(self._pending, values) if np.isfinite(v)]
        if len(kept) >= 2:
            self._es.tell([u for u, _ in kept], [v for _, v in kept])
        self._pending = None
        self.told += 1

    def dumps(self) -> bytes:
        """The whole state (the strategy with its generator, the pending batch), for the ledger's cache."""
        return pickle.dumps({"cma_version": CMA_VERSION, "sampler": self})

    @staticmethod
    def loads(blob: bytes) -> "CmaSampler | None":
        """The sampler :meth:`dumps` wrote, or None if another version of cma wrote it (then replay)."""
        record = pickle.loads(blob)
        if record.get("cma_version") != CMA_VERSION:
            return None
        return record["sampler"]

    @classmethod
    def replay(cls, dimension: int, batch_size: int, seed: int,
               history: Sequence[tuple[Sequence[Sequence[float]], Sequence[float]]]) -> "CmaSampler":
        """A sampler rebuilt from the ledger: each recorded batch asked again (checked against the recorded unit
        points) and told its recorded values."""
        sampler = cls(dimension, batch_size, seed)
        for number, (unit, values) in enumerate(history):
            asked = sampler.ask()
            if not np.allclose(np.array(asked.unit), np.array(unit), rtol=0, atol=1e-12):
                raise SpecError(f"the calibration's sampler state was written by another version of cma than "
                                f"{CMA_VERSION}, and replaying its ledger asks other points at batch {number}; "
                                f"install the cma it was made with, or calibrate into a new --out folder")
            sampler.tell(asked, values)
        return sampler


def to_physical(unit: FloatArray, low: FloatArray, high: FloatArray) -> FloatArray:
    """Unit-box coordinates to the parameters' own units."""
    return low + np.asarray(unit, float) * (high - low)


def to_unit(theta: FloatArray, low: FloatArray, high: FloatArray) -> FloatArray:
    return (np.asarray(theta, float) - low) / (high - low)


__all__ = ["Asked", "CMA_VERSION", "CmaSampler", "to_physical", "to_unit"]
