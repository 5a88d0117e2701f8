"""Moving obstacles: discs that follow a scripted path or walk at random (people, other robots).

Movers do not react to robots: a person walks into a robot that is in the way, and the robot
records the contact. They pass through static obstacles too, so a scenario keeps their paths
and walking bounds in free space.

* :class:`PathMover` — constant speed along waypoints; ``loop=True`` goes round the closed
  polygon (last waypoint back to the first), ``loop=False`` goes back and forth. Its position
  is a function of time only, the same in every world.
* :class:`RandomWalker` — constant speed, heading diffusing by ``turn_std`` rad/√s, reflected
  off the walls of its ``bounds`` box (for its centre). Its start heading and turns come from
  each world's own Generator, so every world has its own walk.
* :class:`ExternalMover` — a disc whose position the caller sets in ``MoverState.positions``
  (another simulated robot, e.g. the prey of the robot-following task, which is a robot of a
  second :class:`~pipeline.sim.batch.BatchSim`). The simulator never moves it; ``reset``
  leaves it where the caller put it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from pipeline.sim.geometry import colour_id


@dataclass(frozen=True)
class PathMover:
    waypoints: np.ndarray
    speed: float
    radius: float
    colour: str = "blue"
    loop: bool = True
    offset: float = 0.0  # metres along the path at t = 0

    def __post_init__(self) -> None:
        p = np.asarray(self.waypoints, dtype=np.float64).reshape(-1, 2)
        object.__setattr__(self, "waypoints", p)
        if len(p) < 2 or self.speed < 0.0 or self.radius <= 0.0:
            raise ValueError(f"PathMover needs ≥ 2 waypoints, speed ≥ 0 and radius > 0, got "
                             f"{p.tolist()}, {self.speed}, {self.radius}")
        colour_id(self.colour)
        v = np.vstack([p, p[:1]]) if self.loop else p  # the polyline actually walked
        lengths = np.hypot(*np.diff(v, axis=0).T)
        object.__setattr__(self, "_walk", (v, lengths, np.concatenate([[0.0], np.cumsum(lengths)])))

    def position(self, t: float) -> np.ndarray:
        """(2,) position at time t (s)."""
        v, lengths, cumulative = self._walk
        total = cumulative[-1]
        if total == 0.0:
            return v[0].copy()
        s = self.offset + self.speed * t
        if self.loop:
            s = np.mod(s, total)
        else:
            s = np.mod(s, 2.0 * total)
            s = 2.0 * total - s if s > total else s
        k = int(np.clip(np.searchsorted(cumulative, s, side="right") - 1, 0, len(lengths) - 1))
        frac = (s - cumulative[k]) / lengths[k] if lengths[k] > 0.0 else 0.0
        return v[k] + frac * (v[k + 1] - v[k])


@dataclass(frozen=True)
class RandomWalker:
    start: tuple[float, float]
    speed: float
    bounds: tuple[float, float, float, float]  # xmin, ymin, xmax, ymax of the centre
    radius: float
    turn_std: float = 1.0  # rad/√s
    colour: str = "blue"

    def __post_init__(self) -> None:
        xmin, ymin, xmax, ymax = self.bounds
        x, y = self.start
        if not (xmin < xmax and ymin < ymax and xmin <= x <= xmax and ymin <= y <= ymax):
            raise ValueError(f"RandomWalker start {self.start} must lie inside bounds "
                             f"{self.bounds} (xmin, ymin, xmax, ymax)")
        if self.speed < 0.0 or self.radius <= 0.0 or self.turn_std < 0.0:
            raise ValueError(f"RandomWalker needs speed ≥ 0, radius > 0, turn_std ≥ 0, got "
                             f"{self.speed}, {self.radius}, {self.turn_std}")
        colour_id(self.colour)


@dataclass(frozen=True)
class ExternalMover:
    radius: float
    colour: str = "black"
    start: tuple[float, float] = (-1e3, -1e3)  # far outside any arena until the caller moves it

    def __post_init__(self) -> None:
        if self.radius <= 0.0:
            raise ValueError(f"ExternalMover needs radius > 0, got {self.radius}")
        colour_id(self.colour)


Mover = PathMover | RandomWalker | ExternalMover


class MoverState:
    """Positions (n_worlds, K, 2) of a scenario's movers: path movers first, then walkers,
    then external movers (``external`` is their column slice)."""

    def __init__(self, movers: Sequence[Mover], n_worlds: int,
                 generators: Sequence[np.random.Generator],
                 turn_draws: Callable[[], np.ndarray]) -> None:
        self.paths = [m for m in movers if isinstance(m, PathMover)]
        self.walkers = [m for m in movers if isinstance(m, RandomWalker)]
        self.externals = [m for m in movers if isinstance(m, ExternalMover)]
        first = len(self.paths) + len(self.walkers)
        self.external = slice(first, first + len(self.externals))
        self.n_worlds = n_worlds
        self.generators = list(generators)
        self.turn_draws = turn_draws  # () -> (n_worlds, n_walkers) standard normals
        ordered = self.paths + self.walkers + self.externals
        self.radii = np.array([m.radius for m in ordered], dtype=np.float64)
        self.colours = np.array([colour_id(m.colour) for m in ordered], dtype=np.int64)
        self.positions = np.zeros((n_worlds, len(ordered), 2))
        self.headings = np.zeros((n_worlds, len(self.walkers)))
        for j, m in enumerate(self.externals):
            self.positions[:, first + j] = m.start
        w = self.walkers
        self._walk_speed = np.array([m.speed for m in w], dtype=np.float64)
        self._walk_turn = np.array([m.turn_std for m in w], dtype=np.float64)
        self._lo = np.array([m.bounds[:2] for m in w], dtype=np.float64).reshape(-1, 2)
        self._hi = np.array([m.bounds[2:] for m in w], dtype=np.float64).reshape(-1, 2)

    @property
    def count(self) -> int:
        return self.positions.shape[1]

    def reset(self) -> None:
        """Back to t = 0; each world draws its walkers' start headings from its Generator."""
        self._place_paths(0.0)
        n_paths = len(self.paths)
        for j, m in enumerate(self.walkers):
            self.positions[:, n_paths + j] = m.start
        if self.walkers:
            self.headings[:] = [g.uniform(-np.pi, np.pi, len(self.walkers))
                                for g in self.generators]

    def advance(self, t_new: float, dt: float) -> None:
        """Move every mover to time ``t_new`` = previous time + dt."""
        self._place_paths(t_new)
        if not self.walkers:
            return
        self.headings += self._walk_turn * np.sqrt(dt) * self.turn_draws()
        walking = slice(len(self.paths), self.external.start)
        walk = self.positions[:, walking]
        step = (self._walk_speed * dt)[None, :, None]
        walk += step * np.stack([np.cos(self.headings), np.sin(self.headings)], axis=-1)
        for axis, mirror in ((0, np.pi), (1, 0.0)):
            low, high = walk[..., axis] < self._lo[:, axis], walk[..., axis] > self._hi[:, axis]
            walk[..., axis] = np.where(low, 2 * self._lo[:, axis] - walk[..., axis],
                                       walk[..., axis])
            walk[..., axis] = np.where(high, 2 * self._hi[:, axis] - walk[..., axis],
                                       walk[..., axis])
            self.headings = np.where(low | high, mirror - self.headings, self.headings)
        self.positions[:, walking] = walk

    def _place_paths(self, t: float) -> None:
        for k, m in enumerate(self.paths):
            self.positions[:, k] = m.position(t)
