"""Corridor lanes, one robot each, with a static obstacle and/or a person coming towards it.

Why lanes: one batched simulation then holds many different encounters at once (each robot in
its own corridor, ``shared_world=False``), so training data, the live test and the avoidance
environment cost one ray-casting pass per step for all of them. Lanes are ``spacing`` apart,
far more than the laser's range plus a person's sideways walk, and walled: a robot sees only
its own lane.

A person walks at constant velocity ``u`` (speed, and ``angle_deg`` off head-on, coming from
the ``side``); its track is placed so that, were the robot to keep its course at
``robot_speed``, the two centres would pass ``miss_m`` + both radii apart at ``meet_s``
(``miss_m`` < 0: a collision course). People do not react (``pipeline/sim/movers.py``); they
walk through walls, so an angled approach appears from the corridor's side as through a door.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.sim.geometry import COLOUR_IDS, Scene, polyline_segments
from pipeline.sim.movers import PathMover
from pipeline.sim.robot import DiffDrive
from pipeline.sim.scenario import Scenario, StartSpec
from pipeline.sim.sensors import Laser

#: A TurtleBot 3 Burger footprint (radius ~0.105 m), driven up to 0.5 m/s (the Burger's own
#: limit is 0.22 m/s; faster makes every warning shorter).
WAYFINDER = DiffDrive(radius=0.105, wheel_base=0.16, v_max=0.5, omega_max=2.5)
PERSON_RADIUS = 0.25
PERSON_COLOUR = "orange"  # no static obstacle in these worlds has it: the kind ground truth
STATIC_COLOUR = "grey"
WALL_COLOUR = "white"
KINDS = ("static", "moving", "both")


def front_laser(noise_std: float = 0.01) -> Laser:
    """The front half of a 360° LDS (1° beams, 0.12–3.5 m, REP 117 invalid readings): the
    danger states and the motion features read only the front 180°."""
    return Laser(angle_min=-math.pi / 2, angle_increment=math.radians(1.0), n_beams=181,
                 range_min=0.12, range_max=3.5, no_return="inf", too_close="-inf",
                 noise_std=noise_std)


@dataclass(frozen=True)
class Encounter:
    kind: str = "moving"            # "static", "moving", "both" or "none"
    robot_speed: float = 0.35
    obstacle_x: float = 2.5         # static obstacle: metres ahead of the start ...
    obstacle_offset: float = 0.0    # ... and to the left of the lane's centre line
    obstacle_radius: float = 0.25
    person_speed: float = 1.0
    angle_deg: float = 0.0          # 0 = head-on
    side: int = 1                   # +1 the person comes from / passes on the left, -1 right
    miss_m: float = -1.0            # gap between the bodies at closest approach; < 0 collides
    meet_s: float = 5.0

    def __post_init__(self) -> None:
        if self.kind not in (*KINDS, "none"):
            raise ValueError(f"Encounter.kind {self.kind!r} is not one of {KINDS} or 'none'")
        if self.side not in (-1, 1):
            raise ValueError(f"Encounter.side must be +1 or -1, got {self.side}")

    @property
    def has_person(self) -> bool:
        return self.kind in ("moving", "both")

    @property
    def has_obstacle(self) -> bool:
        return self.kind in ("static", "both")

    @property
    def trajectory(self) -> str:
        if not self.has_person:
            return "none"
        return "collision" if self.miss_m < 0 else ("near_miss" if self.miss_m < 0.3 else "safe")


def person_track(e: Encounter, start: np.ndarray, duration: float,
                 robot_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The person's (start, end) points for a run of ``duration`` s from robot pose ``start``."""
    a = math.radians(e.angle_deg)
    u = e.person_speed * np.array([-math.cos(a), -e.side * math.sin(a)])
    w = u - np.array([e.robot_speed, 0.0])  # velocity relative to the robot
    n = np.array([-w[1], w[0]]) / max(np.hypot(*w), 1e-9)
    n = n if n[1] * e.side >= 0 else -n
    d = 0.0 if e.miss_m < 0 else e.miss_m + robot_radius + PERSON_RADIUS
    meet = start[:2] + np.array([e.robot_speed * e.meet_s, 0.0]) + d * n
    return meet - u * e.meet_s, meet + u * (duration - e.meet_s)


def lanes(encounters: list[Encounter], duration: float, length: float = 14.0,
          width: float = 3.0, spacing: float = 8.0, start_x: float = 1.0,
          robot_radius: float = WAYFINDER.radius) -> tuple[Scenario, np.ndarray, np.ndarray]:
    """A scenario with one walled corridor per encounter; returns it, the start poses (N, 3)
    (lane centre, heading +x) and the lanes' centre lines y (N,)."""
    segments, circles, movers = [], [], []
    ys = np.arange(len(encounters)) * spacing
    starts = np.column_stack([np.full(len(ys), start_x), ys, np.zeros(len(ys))])
    for e, y, start in zip(encounters, ys, starts, strict=True):
        for wall_y in (y - width / 2, y + width / 2):
            segments.append(polyline_segments([[0.0, wall_y], [length, wall_y]], False))
        segments.append(polyline_segments([[0.0, y - width / 2], [0.0, y + width / 2]], False))
        segments.append(polyline_segments([[length, y - width / 2], [length, y + width / 2]],
                                          False))
        if e.has_obstacle:
            circles.append([start_x + e.obstacle_x, y + e.obstacle_offset, e.obstacle_radius])
        if e.has_person:
            a, b = person_track(e, start, duration, robot_radius)
            movers.append(PathMover(np.vstack([a, b]), e.person_speed, PERSON_RADIUS,
                                    PERSON_COLOUR, loop=False))
    seg = np.vstack(segments)
    scene = Scene.build(seg, [COLOUR_IDS[WALL_COLOUR]] * len(seg), circles,
                        [COLOUR_IDS[STATIC_COLOUR]] * len(circles))
    scenario = Scenario("wayfinding_lanes", scene, StartSpec(np.zeros((0, 4))), tuple(movers))
    return scenario, starts, ys


def random_encounters(rng: np.random.Generator, n: int, kinds: tuple[str, ...] = KINDS,
                      meet_s: float = 5.0, offset_max: float = 0.5,
                      person_speed: tuple[float, float] = (0.3, 1.4)) -> list[Encounter]:
    """``n`` encounters with kinds, speeds, angles, sides and offsets drawn from ``rng``."""
    out = []
    for _ in range(n):
        out.append(Encounter(
            kind=str(rng.choice(kinds)), robot_speed=float(rng.uniform(0.15, 0.5)),
            obstacle_x=float(rng.uniform(1.5, 3.0)),
            obstacle_offset=float(rng.uniform(-offset_max, offset_max)),
            obstacle_radius=float(rng.uniform(0.1, 0.35)),
            person_speed=float(rng.uniform(*person_speed)),
            angle_deg=float(rng.uniform(0.0, 45.0)), side=int(rng.choice([-1, 1])),
            miss_m=float(rng.uniform(-0.5, 0.8)), meet_s=meet_s))
    return out
