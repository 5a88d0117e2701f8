"""Foot-bot robot-following coupling for binary controllers (the thesis' chapter 4.3).

Each predator lives in its own copy of the arena with ``n_preys`` prey foot-bots
(:class:`~pipeline.sim.prey.RandomWheelPrey`). The preys are robots of a second batched
simulation; each side sees the other as :class:`~pipeline.sim.movers.ExternalMover` discs, so
the predator's IR ring sees the preys and nobody drives through anybody. Per control step the
preys move first (the predator where it was is an obstacle to them), then the predator.

Inputs: the 6 proximity block bits of :mod:`pipeline.sim.proximity_coupling`, then the 6
sector bits of a :class:`~pipeline.sim.range_bearing.RangeBearing` sensor that detects the
preys (12 input bits). ``on_target()`` is the following term F2 of the step just sensed: 1
when a prey is detected (within the RAB range, line of sight) at ≥ ``min_distance``.
Distances are centre to centre, as ARGoS' RAB reports them: two touching foot-bots are
0.17 m apart, so the published 5 cm minimum never binds.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from pipeline.sim.batch import BatchSim
from pipeline.sim.movers import ExternalMover
from pipeline.sim.prey import RandomWheelPrey
from pipeline.sim.proximity_coupling import DT, SPEED, block_inputs
from pipeline.sim.range_bearing import RangeBearing
from pipeline.sim.robot import FOOTBOT
from pipeline.sim.scenario import load_scenario
from pipeline.sim.sensors import IRRing
from pipeline.sim.world import sample_start_poses


@dataclasses.dataclass(frozen=True)
class FollowTask:
    """One published variant of the following task."""

    n_preys: int = 1
    prey_min_speed: float = 0.05  # m/s ("less static"; 0 in the first batches)
    prey_max_speed: float = SPEED
    prey_hold_steps: int = 40
    rab_range: float = 1.0  # m
    min_distance: float = 0.05  # m, below it following scores 0

    def __post_init__(self) -> None:
        if self.n_preys < 1 or self.min_distance < 0.0:
            raise ValueError(f"need n_preys ≥ 1 and min_distance ≥ 0, got {self.n_preys} and "
                             f"{self.min_distance}")


class FollowEnvironment:
    """R predators, each with its preys in its own world. ``sense()`` -> (bits (R, 12),
    p_max (R,)); ``act(wheels (R, 2) 0/1)``; ``on_target()`` -> (R,) 0/1 of the last sense.

    ``task`` is one :class:`FollowTask` or one per robot (variants batched together: they
    must agree on the number of preys, their top speed and hold time)."""

    def __init__(self, scenario: str, n_robots: int, rng: np.random.Generator,
                 task: FollowTask | Sequence[FollowTask] = FollowTask(), noise: float = 0.03,
                 speed: float = SPEED, dt: float = DT) -> None:
        tasks = [task] * n_robots if isinstance(task, FollowTask) else list(task)
        shared = {(t.n_preys, t.prey_max_speed, t.prey_hold_steps) for t in tasks}
        if len(tasks) != n_robots or len(shared) != 1:
            raise ValueError(f"need one task or {n_robots} tasks sharing n_preys, "
                             f"prey_max_speed and prey_hold_steps, got {len(tasks)} tasks with "
                             f"{sorted(shared)}")
        task = tasks[0]
        base = load_scenario(scenario)
        p = task.n_preys
        robot = dataclasses.replace(FOOTBOT, noise_v=noise, noise_omega=noise)
        disc = ExternalMover(radius=FOOTBOT.radius, colour=FOOTBOT.colour)
        start_rng, world_rng, prey_world_rng, prey_rng = rng.spawn(4)
        starts = np.stack([sample_start_poses(base, 1 + p, g, FOOTBOT.radius)
                           for g in start_rng.spawn(n_robots)])  # (R, 1 + P, 3)
        self.sim = BatchSim(dataclasses.replace(base, movers=base.movers + (disc,) * p),
                            n_robots, IRRing(noise_level=noise), rng=world_rng, dt=dt,
                            robot=robot, start_poses=starts[:, 0])
        # Prey world (r, q): its external discs are predator r, then r's other preys.
        self.prey_sim = BatchSim(dataclasses.replace(base, movers=base.movers + (disc,) * p),
                                 n_robots * p, IRRing(), rng=prey_world_rng, dt=dt, robot=robot,
                                 start_poses=starts[:, 1:].reshape(-1, 3))
        self.task, self.speed, self.n_robots = task, speed, n_robots
        self.rab = RangeBearing(max(t.rab_range for t in tasks))
        self.rab_range = np.array([t.rab_range for t in tasks])
        self.min_distance = np.array([t.min_distance for t in tasks])
        self.prey = RandomWheelPrey(n_robots * p, prey_rng,
                                    np.repeat([t.prey_min_speed for t in tasks], p),
                                    task.prey_max_speed, task.prey_hold_steps)
        others = [[q2 for q2 in range(p) if q2 != q] for q in range(p)]
        self._others = np.array(others, np.int64).reshape(p, p - 1)
        self.last_readings: np.ndarray | None = None
        self._on_target = np.zeros(n_robots)
        self._sync()

    def prey_positions(self) -> np.ndarray:
        """(R, P, 2) prey centres."""
        return self.prey_sim.poses[:, :2].reshape(self.n_robots, self.task.n_preys, 2)

    def _sync(self) -> None:
        preys = self.prey_positions()
        self.sim.movers.positions[:, self.sim.movers.external] = preys
        ext = self.prey_sim.movers.positions[:, self.prey_sim.movers.external]
        ext = ext.reshape(self.n_robots, self.task.n_preys, self.task.n_preys, 2)
        ext[:, :, 0] = self.sim.poses[:, None, :2]
        if self.task.n_preys > 1:
            ext[:, :, 1:] = preys[:, self._others]
        self.prey_sim.movers.positions[:, self.prey_sim.movers.external] = ext.reshape(
            self.n_robots * self.task.n_preys, self.task.n_preys, 2)

    def sense(self) -> tuple[np.ndarray, np.ndarray]:
        self.last_readings = self.sim.sense()
        prox, pmax = block_inputs(self.last_readings)
        rab, distance = self.rab.read(self.sim.poses, self.prey_positions(),
                                      self.sim.scenario.scene, self.rab_range)
        self._on_target = (np.isfinite(distance)
                           & (distance >= self.min_distance)).astype(np.float64)
        return np.hstack([prox, rab]), pmax

    def on_target(self) -> np.ndarray:
        return self._on_target

    def act(self, wheels: np.ndarray) -> None:
        self.prey_sim.step_wheels(self.prey.wheels())
        self._sync()
        self.sim.step_wheels(wheels.astype(np.float64) * self.speed)
        self._sync()
