"""Placing robots in a scenario, and counting the laps they drive.

Start poses are drawn uniformly in the scenario's start regions (each region weighted by its
area) and rejected until the centre is outside every box and polygon and the footprint has the
required clearance from every static obstacle, every mover at t = 0 and every robot already
placed in the same world. The heading is

* ``"random"``: uniform in (-π, π];
* ``"along_wall"``: parallel to the nearest wall segment, the way that puts that wall on the
  scenario's ``followed_wall`` side (for ``uci_room``: wall on the left, so the robot starts
  going clockwise round the room);
* a number: that angle (rad).
"""

from __future__ import annotations

import numpy as np

from pipeline.sim.geometry import point_clearance_numpy
from pipeline.sim.robot import wrap_angle
from pipeline.sim.scenario import Scenario, ScenarioError, in_solid

MAX_ATTEMPTS = 10_000


def along_wall_heading(scenario: Scenario, point: np.ndarray) -> float:
    """Heading (rad) parallel to the wall segment nearest ``point``, with that wall on the
    ``followed_wall`` side."""
    segments = scenario.scene.segments
    if len(segments) == 0:
        raise ScenarioError(f"{scenario.source}: 'along_wall' needs wall segments")
    a, e = segments[:, 0:2], segments[:, 2:4] - segments[:, 0:2]
    u = np.clip(np.sum((point - a) * e, axis=1) / np.maximum(np.sum(e * e, axis=1), 1e-300),
                0.0, 1.0)
    nearest = a + u[:, None] * e
    k = int(np.argmin(np.hypot(*(point - nearest).T)))
    direction = e[k] / np.hypot(*e[k])
    to_wall = nearest[k] - point
    left = direction[0] * to_wall[1] - direction[1] * to_wall[0] > 0.0
    want_left = scenario.followed_wall == "left"
    if left != want_left:
        direction = -direction
    return float(wrap_angle(np.arctan2(direction[1], direction[0])))


def sample_start_poses(scenario: Scenario, n: int, rng: np.random.Generator, radius: float,
                       movers: np.ndarray | None = None) -> np.ndarray:
    """(n, 3) collision-free start poses in one world. ``movers`` (K, 3) rows x, y, r."""
    spec = scenario.start
    movers = np.zeros((0, 3)) if movers is None else np.asarray(movers).reshape(-1, 3)
    if len(spec.regions) == 0:
        raise ScenarioError(f"scenario {scenario.name!r} has no start regions to draw poses in "
                            f"(pass start_poses to BatchSim.reset)")
    area = (spec.regions[:, 2] - spec.regions[:, 0]) * (spec.regions[:, 3] - spec.regions[:, 1])
    poses: list[np.ndarray] = []
    for _attempt in range(MAX_ATTEMPTS * max(n, 1)):
        if len(poses) == n:
            break
        x0, y0, x1, y1 = spec.regions[rng.choice(len(area), p=area / area.sum())]
        point = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
        heading = rng.uniform(-np.pi, np.pi)
        if (_gap(scenario, point, movers, poses, radius) < spec.clearance
                or in_solid(point, scenario.solids)):
            continue
        if spec.heading == "along_wall":
            heading = along_wall_heading(scenario, point)
        elif not isinstance(spec.heading, str):
            heading = float(spec.heading)
        poses.append(np.array([point[0], point[1], heading]))
    if len(poses) < n:
        raise ScenarioError(f"{scenario.source}: found only {len(poses)} of {n} start poses "
                            f"with clearance {spec.clearance} m in the start regions")
    return np.array(poses).reshape(n, 3)


def _gap(scenario: Scenario, point: np.ndarray, movers: np.ndarray, placed: list,
         radius: float) -> float:
    """Gap between a footprint at ``point`` and the nearest obstacle, mover or placed robot."""
    static, _ = point_clearance_numpy(point[None, :], scenario.scene)
    gaps = [static[0] - radius]
    if len(movers):
        gaps.append(np.min(np.hypot(*(movers[:, :2] - point).T) - movers[:, 2]) - radius)
    if placed:
        gaps.append(np.min(np.hypot(*(np.array(placed)[:, :2] - point).T)) - 2 * radius)
    return float(min(gaps))


def pose_list_starts(scenario: Scenario, n: int) -> np.ndarray:
    """The scenario's explicit start poses, used in turn: robot i gets poses[i % P]."""
    poses = scenario.start.poses
    return poses[np.arange(n) % len(poses)].copy()


def winding_laps(xy: np.ndarray, centre: tuple[float, float]) -> np.ndarray:
    """Signed laps around ``centre`` of paths ``xy`` (T, ..., 2): the unwrapped change of the
    bearing from the centre over 2π; anticlockwise positive, so clockwise laps are negative."""
    xy = np.asarray(xy, dtype=np.float64)
    bearing = np.arctan2(xy[..., 1] - centre[1], xy[..., 0] - centre[0])
    unwrapped = np.unwrap(bearing, axis=0)
    return (unwrapped[-1] - unwrapped[0]) / (2.0 * np.pi)
