"""Driving robots through encounter lanes and recording what they sense.

The recorded robots drive their lane at the encounter's speed with a random turn rate held for
``hold_s`` (so the odometry compensation of the motion features has turning to undo), steered
back towards the lane's centre line; they do not avoid anything.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.planning.encounters import WAYFINDER, Encounter, front_laser, lanes


@dataclass
class LaneRecording:
    t: np.ndarray            # (T,)
    ranges: np.ndarray       # (T, N, B) float32
    colours: np.ndarray      # (T, N, B) int8 colour ids of the hits (-1 none)
    poses: np.ndarray        # (T, N, 3) before the step
    contact: np.ndarray      # (T, N) contact during the step that ended at t
    person: np.ndarray       # (T, N, 2) the lane's person (NaN without one)
    angles: np.ndarray       # (B,)
    lane_y: np.ndarray       # (N,)
    encounters: list[Encounter]


def drive_lanes(encounters: list[Encounter], duration: float, dt: float,
                rng: np.random.Generator, wiggle: float = 0.0, hold_s: float = 1.0,
                noise_std: float = 0.01) -> LaneRecording:
    from pipeline.sim.batch import BatchSim

    scenario, starts, ys = lanes(encounters, duration)
    sensor = front_laser(noise_std)
    sim = BatchSim(scenario, len(encounters), sensor, rng=rng, dt=dt, robot=WAYFINDER,
                   colours=True, start_poses=starts)
    steps = int(round(duration / dt))
    n, b = len(encounters), sensor.n_beams
    speed = np.array([e.robot_speed for e in encounters])
    which = np.full(n, -1)
    which[[i for i, e in enumerate(encounters) if e.has_person]] = np.arange(
        sum(e.has_person for e in encounters))
    hold = max(1, int(round(hold_s / dt)))
    turn_rng = np.random.default_rng(rng.integers(2**63))
    rec = LaneRecording(np.arange(steps) * dt, np.empty((steps, n, b), np.float32),
                        np.empty((steps, n, b), np.int8), np.empty((steps, n, 3)),
                        np.empty((steps, n), bool), np.full((steps, n, 2), np.nan),
                        np.asarray(sensor.beam_angles), ys, encounters)
    omega = np.zeros(n)
    for k in range(steps):
        readings = sim.sense()
        rec.ranges[k], rec.colours[k] = readings[:, :b], readings[:, b:]
        rec.poses[k] = sim.poses
        if which.max() >= 0:
            rec.person[k, which >= 0] = sim.movers.positions[which >= 0, which[which >= 0]]
        if k % hold == 0:
            omega = turn_rng.uniform(-wiggle, wiggle, n)
        # steer back to the lane's centre line so a wiggling robot stays in its corridor
        back = -1.5 * (sim.poses[:, 1] - ys) - 2.0 * sim.poses[:, 2]
        sim.step(np.column_stack([speed, omega + back]))
        rec.contact[k] = sim.contact
    return rec
