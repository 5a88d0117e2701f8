"""A Koala-like robot for the Bayesian-map experiments: a 30 × 30 cm body commanded by rotation
and translation speed, 16 infrared sensors each reading proximity and ambient light, a pushable
ball. One robot, plain numpy (the experiments are short; the batched numba world is not needed).

Sensors (robot frame, angles anticlockwise from the heading): ``SENSOR_ANGLES_DEG``, eight on the
left (0..7) and their mirror images on the right (8..15), front-heavy like the real robot; each
sits on the square body's outline. Proximity: 0..1023, ``1023 · ir · (1 − d/R)^1.5`` for the
nearest surface within ``R = 0.25`` m along a 3-ray cone (±12°), ``ir`` the surface's infrared
reflectance, plus Gaussian noise. Light: 0..1023, higher = brighter,
``1023 · (1 − exp(−gain · E))`` of the irradiance ``E`` of ``koala_light`` plus noise.

Location of the proximity map: the nearest obstacle (walls and ball) from the robot's centre,
``Dir`` = its bearing in 30° steps, **clockwise** (−3 = on the left, +3 = on the right, 0 ahead,
6 behind), ``Prox`` 0/1/2 for the published centre distances 44/35/24 cm (cut at the midpoints).

Collisions: the body is a disc of ``RADIUS`` for contact (the square's inscribed circle plus a
margin); a step that would overlap a wall keeps the rotation and cancels the translation. The
ball is pushed kinematically: moved along the centre line until tangent; pushed into a wall it
rolls along it (the push's component into the wall is cancelled), and the robot stops only when
the ball cannot give way (pushed head-on into a wall, or into a corner).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pipeline.sim.geometry import Scene, cast_rays_numpy, point_clearance_numpy
from pipeline.sim.koala_light import diffuse_light, direct_light, mirror_light, wall_patches
from pipeline.sim.koala_scenario import KoalaScenario, parse_koala_scenario

HALF_SIZE = 0.15
RADIUS = 0.16
PROX_RANGE = 0.25
PROX_EXPONENT = 1.5
CONE_DEG = (-12.0, 0.0, 12.0)
_LEFT = (10.0, 30.0, 50.0, 70.0, 90.0, 115.0, 145.0, 170.0)
SENSOR_ANGLES_DEG: tuple[float, ...] = _LEFT + tuple(-a for a in _LEFT)
N_SENSORS = 16
#: Published centre distances of Prox 0/1/2 (m) and the cut points between them.
PROX_DISTANCES = (0.44, 0.35, 0.24)
PROX_CUTS = (0.395, 0.295)
N_DIR, N_PROX = 12, 3
DIRS = tuple(range(-5, 7))
N_LOCATIONS = N_DIR * N_PROX


def location_index(direction: np.ndarray | int, prox: np.ndarray | int) -> np.ndarray:
    """L = (Dir + 5) · 3 + Prox: one index 0..35 for a (Dir, Prox) pair."""
    return (np.asarray(direction) + 5) * N_PROX + np.asarray(prox)


def location_pair(index: np.ndarray | int) -> tuple[np.ndarray, np.ndarray]:
    index = np.asarray(index)
    return index // N_PROX - 5, index % N_PROX


def sensor_layout() -> tuple[np.ndarray, np.ndarray]:
    """Sensor positions (16, 2) on the square body and their angles (16,) in radians."""
    a = np.radians(np.asarray(SENSOR_ANGLES_DEG))
    c, s = np.cos(a), np.sin(a)
    scale = HALF_SIZE / np.maximum(np.abs(c), np.abs(s))
    return np.stack([c * scale, s * scale], axis=1), a


def bearing_to_dir(bearing: np.ndarray | float) -> np.ndarray:
    """Anticlockwise bearing (rad, robot frame) → Dir −5..6 (clockwise, 30° steps)."""
    k = np.rint(-np.asarray(bearing) / (math.pi / 6)).astype(np.int64)
    return (k + 5) % 12 - 5


def distance_to_prox(d: np.ndarray | float) -> np.ndarray:
    d = np.asarray(d)
    return np.where(d <= PROX_CUTS[1], 2, np.where(d <= PROX_CUTS[0], 1, 0)).astype(np.int64)


def location_of(distance: float, bearing: float) -> int:
    """Location index of a nearest obstacle at ``distance`` (m) and ``bearing`` (rad)."""
    return int(location_index(bearing_to_dir(bearing), distance_to_prox(distance)))


@dataclass
class KoalaWorld:
    """A scenario, the robot's pose and the ball's position; ``step`` moves them."""

    scenario: KoalaScenario
    rng: np.random.Generator
    pose: np.ndarray = field(default=None)  # type: ignore[assignment]
    ball: np.ndarray | None = None
    prox_noise: float = 8.0
    light_noise: float = 6.0
    light_gain: float = 2.0
    contact: bool = False
    #: A sensor pressed onto a surface (the body's outline crosses it: the contact disc of
    #: ``RADIUS`` is smaller than the square's corners) reads that surface at zero range,
    #: ``1023 · ir``, as a real one touching it would; False: it casts its rays from behind the
    #: surface and misses it (reads nothing).
    pressed_reads_surface: bool = False

    def __post_init__(self) -> None:
        if self.pose is None:
            self.pose = np.asarray(self.scenario.start, dtype=np.float64)
        if self.ball is None and self.scenario.ball is not None:
            self.ball = np.asarray(self.scenario.ball[:2], dtype=np.float64)
        self._walls = Scene.build(self.scenario.segments,
                                  np.arange(len(self.scenario.segments)))
        self._patches = wall_patches(self.scenario)
        self._offsets, self._angles = sensor_layout()

    @property
    def ball_radius(self) -> float:
        return 0.0 if self.scenario.ball is None else self.scenario.ball[2]

    def _scene(self) -> Scene:
        """Walls, then the ball as a circle; colour ids are primitive indices. Rebuilt only
        when the ball has moved (building a Scene costs more than a ray cast)."""
        if self.ball is None:
            return self._walls
        key = (float(self.ball[0]), float(self.ball[1]))
        if getattr(self, "_scene_key", None) != key:
            m = len(self.scenario.segments)
            self._scene_cached = self._walls.merged(Scene.build(
                circles=[[*self.ball, self.ball_radius]], circle_colours=[m]))
            self._scene_key = key
        return self._scene_cached

    def sensor_frames(self, pose: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """World positions (16, 2) and heading angles (16,) of the sensors."""
        x, y, th = self.pose if pose is None else pose
        c, s = math.cos(th), math.sin(th)
        pos = self._offsets @ np.array([[c, s], [-s, c]]) + np.array([x, y])
        return pos, self._angles + th

    def proximity(self, pose: np.ndarray | None = None) -> np.ndarray:
        """(16,) noisy proximity readings 0..1023 (float, integer-valued)."""
        pos, ang = self.sensor_frames(pose)
        cone = np.radians(np.asarray(CONE_DEG))
        rays = ang[:, None] + cone[None, :]
        dirs = np.stack([np.cos(rays), np.sin(rays)], axis=-1)
        origins = np.broadcast_to(pos[:, None, :], dirs.shape)
        dist, idx = cast_rays_numpy(origins, dirs, self._scene(), PROX_RANGE)
        m = len(self.scenario.segments)
        ir = np.where(idx < 0, 0.0, np.where(idx < m, self.scenario.ir[np.clip(idx, 0, m - 1)],
                                             0.8))
        closeness = np.clip(1.0 - np.where(np.isfinite(dist), dist, PROX_RANGE) / PROX_RANGE,
                            0.0, 1.0)
        clean = 1023.0 * np.max(ir * closeness ** PROX_EXPONENT, axis=1)
        if self.pressed_reads_surface:
            centre = np.asarray(self.pose if pose is None else pose, dtype=np.float64)[:2]
            clean = np.maximum(clean, self._pressed(centre, pos))
        return np.clip(np.rint(clean + self.rng.normal(0.0, self.prox_noise, N_SENSORS)), 0, 1023)

    def _pressed(self, centre: np.ndarray, pos: np.ndarray) -> np.ndarray:
        """(16,) 1023 · ir of the surface between the robot's centre and each sensor at
        ``pos`` (0 where the segment centre → sensor is free)."""
        off = pos - centre
        reach = np.hypot(off[:, 0], off[:, 1])
        dist, idx = cast_rays_numpy(np.broadcast_to(centre, off.shape), off / reach[:, None],
                                    self._scene(), float(reach.max()))
        m = len(self.scenario.segments)
        ir = np.where(idx < 0, 0.0, np.where(idx < m, self.scenario.ir[np.clip(idx, 0, m - 1)],
                                             0.8))
        return np.where(dist < reach, 1023.0 * ir, 0.0)

    def light(self, pose: np.ndarray | None = None) -> np.ndarray:
        """(16,) noisy ambient-light readings 0..1023 (higher = brighter)."""
        pos, ang = self.sensor_frames(pose)
        dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        e = (direct_light(pos, dirs, self.scenario) + mirror_light(pos, dirs, self.scenario)
             + diffuse_light(pos, dirs, self.scenario, self._patches))
        clean = 1023.0 * (1.0 - np.exp(-self.light_gain * e))
        return np.clip(np.rint(clean + self.rng.normal(0.0, self.light_noise, N_SENSORS)), 0, 1023)

    def nearest_obstacle(self, pose: np.ndarray | None = None) -> tuple[float, float]:
        """Distance (m) from the robot's centre to the nearest surface, and its bearing (rad,
        robot frame, anticlockwise)."""
        x, y, th = self.pose if pose is None else pose
        d, normal = point_clearance_numpy(np.array([[x, y]]), self._scene())
        bearing = math.atan2(-normal[0, 1], -normal[0, 0]) - th
        return float(d[0]), math.atan2(math.sin(bearing), math.cos(bearing))

    def location(self, pose: np.ndarray | None = None) -> int:
        """The proximity map's location index (Dir, Prox) from the true nearest obstacle."""
        return location_of(*self.nearest_obstacle(pose))

    def _wall_clearance(self, point: np.ndarray) -> float:
        return float(point_clearance_numpy(point[None], self._walls)[0][0])

    def _slide(self, push: np.ndarray, robot: np.ndarray) -> np.ndarray | None:
        """Where a ball pushed to ``push`` by the robot at ``robot`` ends: there if it is free;
        pushed against a wall, it rolls along the wall away from the robot to where it just
        touches the robot's body; None when it cannot give way (pushed head-on, within 10° of
        the wall's normal, or into a corner)."""
        d, normal = point_clearance_numpy(push[None], self._walls)
        if d[0] >= self.ball_radius:
            return push
        n = normal[0]
        t = np.array([-n[1], n[0]])
        reach = RADIUS + self.ball_radius
        w = push + n * (self.ball_radius - d[0]) - robot  # the ball on the wall, from the robot
        along = float(w @ t)
        if abs(along) < reach * math.sin(math.radians(10.0)):
            return None
        s = -along + math.copysign(math.sqrt(along * along - float(w @ w) + reach * reach), along)
        slid = robot + w + s * t
        return slid if self._wall_clearance(slid) >= self.ball_radius - 1e-9 else None

    def step(self, v: float, omega: float, dt: float) -> None:
        """Move by (v, ω) for ``dt`` s; sets ``contact`` when the translation was blocked."""
        x, y, th = self.pose
        th_new = th + omega * dt
        mid = th + 0.5 * omega * dt
        new = np.array([x + v * dt * math.cos(mid), y + v * dt * math.sin(mid)])
        self.contact = False
        if self._wall_clearance(new) < RADIUS:
            self.contact, new = True, np.array([x, y])
        elif self.ball is not None:
            gap = new - self.ball
            dist = float(np.hypot(*gap))
            reach = RADIUS + self.ball_radius
            if dist < reach:
                push = self._slide(self.ball - gap / max(dist, 1e-9) * (reach - dist), new)
                if push is None:
                    self.contact, new = True, np.array([x, y])
                else:
                    self.ball = push
        self.pose = np.array([new[0], new[1], math.atan2(math.sin(th_new), math.cos(th_new))])


def ball_placement_scenario(radius: float = 0.06) -> KoalaScenario:
    """A ball at the origin of a 10 m x 10 m room (every wall beyond the sensors' range of
    any placement): the robot is placed around the ball."""
    return parse_koala_scenario({"wall": [{"points": [[-5.0, -5.0], [5.0, -5.0], [5.0, 5.0],
                                                      [-5.0, 5.0]], "closed": True,
                                           "surface": "wood", "height": 0.4}],
                                 "ball": {"position": [0.0, 0.0], "radius": radius}},
                                "ball_placements")


def record_ball_placements(n_per_location: int, rng: np.random.Generator,
                           radius: float = 0.06, jitter_m: float = 0.01,
                           jitter_deg: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """Readings (36 · n, 16) with the ball at each known (Dir, Prox) — its surface at the
    Prox distance from the robot's centre, at the bearing of Dir (as ``record_placements``
    places the wall), the robot's heading random — and the location index of each."""
    world = KoalaWorld(ball_placement_scenario(radius), rng)
    readings, labels = [], []
    for d in DIRS:
        for p in range(N_PROX):
            for _ in range(n_per_location):
                dist = PROX_DISTANCES[p] + rng.normal(0.0, jitter_m) + radius
                bearing = -math.radians(30.0 * d + rng.normal(0.0, jitter_deg))
                th = rng.uniform(-math.pi, math.pi)
                pose = np.array([-dist * math.cos(th + bearing), -dist * math.sin(th + bearing),
                                 th])
                readings.append(world.proximity(pose))
                labels.append(int(location_index(d, p)))
    return np.asarray(readings), np.asarray(labels, dtype=np.int64)
