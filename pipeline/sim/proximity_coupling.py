"""Foot-bot obstacle-avoidance coupling for binary controllers (the Boolean-network thesis).

The 24 IR proximity readings are grouped into 6 blocks of 4 consecutive sensors (1-4, 5-8,
...); a block's input bit is 1 when its largest raw reading is above 0.1. Two binary outputs
switch the wheels: 0 = stopped, 1 = 15 cm/s. Control runs at 10 steps per second. Proximity
noise is uniform ±0.03 (added by :class:`IRRing`), wheel noise multiplicative with
σ = 0.03 on the twist (``DiffDrive.noise_v`` / ``noise_omega``).

Braccini et al.'s runs (the re-evaluation protocol's published data) couple differently: every
sensor is its own input (``block = 1``: 24 input bits, each reading > 0.1), the wheels run at
5 cm/s, the noise is 0.01, and the fitness saturates readings above 0.9 to 1 (their σ(x),
``saturate = 0.9``) before taking p_max.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pipeline.sim.batch import BatchSim
from pipeline.sim.robot import FOOTBOT
from pipeline.sim.sensors import IRRing

SPEED = 0.15  # m/s, a wheel that is on
DT = 0.1  # s: 10 control steps per second
BLOCK = 4
THRESHOLD = 0.1


def block_inputs(readings: np.ndarray, block: int = BLOCK, threshold: float = THRESHOLD,
                 saturate: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Readings (R, 24) -> bits (R, 24/block) uint8 (block max > threshold) and the largest
    raw reading (R,) that the fitness uses (1.0 where it is above ``saturate``)."""
    r, n = readings.shape
    if block < 1 or n % block:
        raise ValueError(f"{n} proximity readings do not split into blocks of {block}")
    groups = readings.reshape(r, n // block, block).max(axis=2)
    pmax = groups.max(axis=1)
    return (groups > threshold).astype(np.uint8), np.where(pmax > saturate, 1.0, pmax)


class ProximityEnvironment:
    """R foot-bots in a scenario, each in its own world, seen through the block coupling.

    ``sense()`` -> (bits (R, 6), p_max (R,)); ``act(wheels (R, 2) 0/1)`` steps the world.
    """

    def __init__(self, scenario: str, n_robots: int, rng: np.random.Generator,
                 noise: float = 0.03, speed: float = SPEED, dt: float = DT,
                 collision: str = "stop", block: int = BLOCK, saturate: float = 1.0,
                 friction: float = 0.0) -> None:
        robot = dataclasses.replace(FOOTBOT, noise_v=noise, noise_omega=noise)
        self.sim = BatchSim(scenario, n_robots, IRRing(noise_level=noise), rng=rng, dt=dt,
                            robot=robot, collision=collision, friction=friction)
        self.speed, self.block, self.saturate = speed, block, saturate
        self.last_readings: np.ndarray | None = None

    def sense(self) -> tuple[np.ndarray, np.ndarray]:
        self.last_readings = self.sim.sense()
        return block_inputs(self.last_readings, self.block, saturate=self.saturate)

    def act(self, wheels: np.ndarray) -> None:
        self.sim.step_wheels(wheels.astype(np.float64) * self.speed)
