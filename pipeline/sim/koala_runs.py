"""Experiments on the Koala world that the Bayesian maps learn from and are judged on: readings
at known placements, a random behaviour, and closed-loop runs of a policy (any callable from
the 16 proximity readings to an action index; the simulator never imports a model).

Actions: index 0, 1, 2 = Rot −1, 0, +1, i.e. ω = Rot · ``omega`` (+ = anticlockwise, a left
turn) at the fixed translation speed ``v``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pipeline.sim.koala import (
    DIRS,
    N_PROX,
    PROX_DISTANCES,
    RADIUS,
    KoalaWorld,
    location_index,
    location_of,
)
from pipeline.sim.koala_scenario import KoalaScenario, parse_koala_scenario


@dataclass(frozen=True)
class Drive:
    """Fixed translation speed (m/s), rotation speed of Rot = ±1 (rad/s), control period (s)."""

    v: float = 0.08
    omega: float = 0.8
    dt: float = 0.1


def child_seed(seq: np.random.SeedSequence, i: int) -> np.random.SeedSequence:
    """Child ``i`` of ``seq`` as ``seq.spawn`` gives it, without spawn's state: the same child
    however often it is asked for (a run's own stream, e.g. its start, whatever ran before)."""
    return np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, i),
                                  pool_size=seq.pool_size)


def placement_wall(surface: str = "wood") -> KoalaScenario:
    """One long straight wall along x = 1 (the robot is placed in front of it)."""
    return parse_koala_scenario({"wall": [{"points": [[1.0, -5.0], [1.0, 5.0]],
                                           "surface": surface, "height": 0.4}]},
                                "placement_wall")


def record_placements(n_per_location: int, rng: np.random.Generator,
                      jitter_m: float = 0.01, jitter_deg: float = 4.0,
                      surface: str = "wood") -> tuple[np.ndarray, np.ndarray]:
    """Readings (36 · n, 16) at each known (Dir, Prox) in front of a wall, and the location
    index of each; the placement is jittered as a person placing the robot by hand would."""
    world = KoalaWorld(placement_wall(surface), rng)
    readings, labels = [], []
    for d in DIRS:
        for p in range(N_PROX):
            for _ in range(n_per_location):
                dist = PROX_DISTANCES[p] + rng.normal(0.0, jitter_m)
                # The wall at +x; its bearing (anticlockwise) is −θ, so Dir d means θ = 30°·d.
                theta = math.radians(30.0 * d + rng.normal(0.0, jitter_deg))
                readings.append(world.proximity(np.array([1.0 - dist, 0.0, theta])))
                labels.append(int(location_index(d, p)))
    return np.asarray(readings), np.asarray(labels, dtype=np.int64)


def random_start(world: KoalaWorld, rng: np.random.Generator, clearance: float = 0.45,
                 tries: int = 1000, max_clearance: float = math.inf) -> np.ndarray:
    """A pose with ``clearance`` to ``max_clearance`` m from the centre to the nearest surface
    (e.g. near a wall to follow), random heading."""
    xmin, ymin = world.scenario.segments[:, [0, 2]].min(), world.scenario.segments[:, [1, 3]].min()
    xmax, ymax = world.scenario.segments[:, [0, 2]].max(), world.scenario.segments[:, [1, 3]].max()
    for _ in range(tries):
        pose = np.array([rng.uniform(xmin, xmax), rng.uniform(ymin, ymax),
                         rng.uniform(-math.pi, math.pi)])
        if clearance <= world.nearest_obstacle(pose)[0] <= max_clearance:
            return pose
    raise RuntimeError(f"{world.scenario.name}: no start pose with {clearance} m clearance "
                       f"in {tries} tries")


@dataclass
class RunLog:
    """Per control step: pose (N, 3), proximity readings (N, 16), action index (N,), contact
    (N,), true location index (N,), nearest-obstacle distance and bearing (N,), ball (N, 2)."""

    poses: np.ndarray
    readings: np.ndarray
    actions: np.ndarray
    contact: np.ndarray
    location: np.ndarray
    distance: np.ndarray
    bearing: np.ndarray
    ball: np.ndarray
    probability: np.ndarray


def run_policy(world: KoalaWorld, policy: Callable[[np.ndarray], tuple[int, float]],
               n_steps: int, drive: Drive) -> RunLog:
    """Drive ``n_steps`` control steps: read, ask ``policy`` for (action index, its
    probability), move for ``drive.dt``."""
    rows: dict[str, list] = {k: [] for k in RunLog.__dataclass_fields__}
    for _ in range(n_steps):
        readings = world.proximity()
        d, b = world.nearest_obstacle()
        action, prob = policy(readings)
        rows["poses"].append(world.pose.copy())
        rows["readings"].append(readings)
        rows["actions"].append(action)
        rows["probability"].append(prob)
        rows["location"].append(location_of(d, b))
        rows["distance"].append(d)
        rows["bearing"].append(b)
        rows["ball"].append(world.ball.copy() if world.ball is not None else [np.nan, np.nan])
        world.step(drive.v, (action - 1) * drive.omega, drive.dt)
        rows["contact"].append(world.contact)
    return RunLog(**{k: np.asarray(v) for k, v in rows.items()})


def random_behaviour(world: KoalaWorld, duration_s: float, hold_s: float, drive: Drive,
                     rng: np.random.Generator) -> RunLog:
    """Rot drawn uniformly and held ``hold_s``, logged every control period (the published
    5 minutes of random behaviour that the prediction term is learned from)."""
    hold = max(1, round(hold_s / drive.dt))
    state = {"k": 0, "a": 1}

    def policy(_readings: np.ndarray) -> tuple[int, float]:
        if state["k"] % hold == 0:
            state["a"] = int(rng.integers(0, 3))
        state["k"] += 1
        return state["a"], 1.0 / 3.0

    return run_policy(world, policy, round(duration_s / drive.dt), drive)


def touching(log: RunLog) -> np.ndarray:
    """Steps with the body closer than its radius to a surface (or blocked)."""
    return log.contact | (log.distance < RADIUS)
