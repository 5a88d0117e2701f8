"""Per-world random streams, drawn in blocks so that N worlds cost N draws per block, not per step.

Why: a batch of N independent worlds must give world i the same random numbers as a run of
world i alone (so a batch is N single runs, only faster), which needs one Generator per world;
but N generator calls per step would cost more than the simulation itself. Each stream
therefore draws ``block`` rows at once from each world's Generator and hands out one row per
call. World i's numbers depend only on its own Generator and on how many rows were asked for,
never on the number of worlds.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

Kind = Literal["normal", "uniform", "unit"]


def world_generators(rng: np.random.Generator | Sequence[np.random.Generator],
                     n_worlds: int) -> list[np.random.Generator]:
    """One Generator per world: children spawned from ``rng``, or the given sequence itself."""
    if isinstance(rng, np.random.Generator):
        return list(rng.spawn(n_worlds))
    generators = list(rng)
    if len(generators) != n_worlds or not all(
            isinstance(g, np.random.Generator) for g in generators):
        raise TypeError(f"rng must be a numpy Generator or a sequence of {n_worlds} Generators, "
                        f"got {rng!r}")
    return generators


class BufferedDraws:
    """Rows (n_worlds, width) of standard normal ("normal"), uniform(-1, 1) ("uniform") or
    uniform(0, 1) ("unit") numbers, one row per call."""

    def __init__(self, generators: Sequence[np.random.Generator], width: int, kind: Kind,
                 block: int = 256) -> None:
        if kind not in ("normal", "uniform", "unit"):
            raise ValueError(f"kind must be 'normal', 'uniform' or 'unit', got {kind!r}")
        self.generators = list(generators)
        self.width, self.kind, self.block = int(width), kind, int(block)
        self._buffer = np.empty((len(self.generators), 0, self.width))
        self._next = 0

    def _refill(self) -> None:
        shape = (self.block, self.width)
        if self.kind == "normal":
            rows = [g.standard_normal(shape) for g in self.generators]
        elif self.kind == "uniform":
            rows = [g.uniform(-1.0, 1.0, shape) for g in self.generators]
        else:
            rows = [g.random(shape) for g in self.generators]
        self._buffer = np.stack(rows, axis=0)
        self._next = 0

    def __call__(self) -> np.ndarray:
        if self._next >= self._buffer.shape[1]:
            self._refill()
        row = self._buffer[:, self._next, :]
        self._next += 1
        return row
