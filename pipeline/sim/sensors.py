"""Range sensors as bundles of rays, and what their readings are made of.

A sensor is a set of *beams*; each beam is ``rays_per_beam`` rays cast from a point on the
robot (body frame: x forward, y to the left) in body-frame directions. The simulator's kernels
give, per beam, the nearest hit distance over its rays (``inf`` = none within ``max_range``) and
the colour of that hit; the sensor turns those distances into readings (:meth:`readings`).

* :class:`SonarRing` — the UCI SCITOS G5 ring: 24 sonars 15° apart on a 0.29 m ring. Sonar
  ``i`` (1-based, as in the UCI files) points (i − 13)·15° anticlockwise from the heading:
  S13 straight ahead, S19 left (+90°), S7 right (−90°), S1 behind. Each is a cone of
  ``cone_deg`` sampled by ``rays_per_cone`` rays at the centres of equal sub-cones; the reading
  is the nearest echo, measured from the ring, and a sonar with no echo within 5.0 m reads 5.0.
* :class:`Laser` — a scanner at the robot centre (or ``mount_x`` ahead of it), beam k at
  angle_min + k·angle_increment. No return (nothing within range_max) and too close (nearer
  than range_min) read configurable values; :func:`hokuyo_240` and :func:`lds_360` are presets.
* :class:`IRRing` — the ARGoS foot-bot proximity ring (see its docstring for the formula).

Noise (Gaussian for sonar and laser, uniform for IR) is drawn by the simulator from its
streams and handed to :meth:`readings` as standard draws ``eps`` of shape (N, n_beams); so is
``u`` (N, n_beams) uniform in [0, 1) for ``dropout``, the chance that a sonar or laser beam
misses an echo that geometry says is there (real sonars lose echoes off oblique or soft
surfaces: 14% of the UCI log's readings are "no echo").
Every sensor exposes :attr:`scan`, the geometry a ROS ``sensor_msgs/LaserScan`` needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from pipeline.sim.geometry import Scene, unit_directions
from pipeline.sim.kernels import cast_rays

NoReturn = Literal["inf", "nan", "zero", "max"]
TooClose = Literal["-inf", "zero", "nan"]
NO_RETURN_VALUES = {"inf": np.inf, "nan": np.nan, "zero": 0.0, "max": None}
TOO_CLOSE_VALUES = {"-inf": -np.inf, "zero": 0.0, "nan": np.nan}


@dataclass(frozen=True)
class ScanGeometry:
    """What a LaserScan message needs, plus where the beams start.

    Beam k points at ``angle_min + k * angle_increment`` (rad, body frame). ``origin_radius``
    is 0 for a scanner at one point (``mount_x`` metres ahead of the centre) and the ring
    radius for a ring of sensors, whose ranges are measured from the ring: add it to a range
    to get the distance from the robot centre.
    """

    kind: str
    n_beams: int
    angle_min: float
    angle_max: float
    angle_increment: float
    range_min: float
    range_max: float
    origin_radius: float = 0.0
    mount_x: float = 0.0


def _check_dropout(p: float) -> None:
    if not 0.0 <= p < 1.0:
        raise ValueError(f"dropout must be a probability in [0, 1), got {p!r}")


def _sub_cone_offsets(cone: float, n: int) -> np.ndarray:
    """Centres of n equal sub-cones of a cone of width ``cone`` (rad) centred on 0."""
    return (np.arange(n) + 0.5) * (cone / n) - 0.5 * cone


def _ring_rays(angles: np.ndarray, radius: float, offsets: np.ndarray):
    """Body-frame ray origins (R, 2) and directions (R, 2) for a ring: each beam's rays start
    at its point on the ring and fan out by ``offsets`` around its outward direction."""
    origins = np.repeat(radius * unit_directions(angles), len(offsets), axis=0)
    directions = unit_directions((angles[:, None] + offsets[None, :]).reshape(-1))
    return origins, directions


@dataclass(frozen=True)
class SonarRing:
    """UCI SCITOS G5 sonar ring (see the module docstring for the numbering)."""

    ring_radius: float = 0.29
    cone_deg: float = 15.0
    rays_per_cone: int = 3
    range_max: float = 5.0
    noise_std: float = 0.0
    n_beams: int = 24
    dropout: float = 0.0

    noise_kind = "normal"

    def __post_init__(self) -> None:
        if self.rays_per_cone < 1 or self.n_beams < 1:
            raise ValueError(f"SonarRing needs rays_per_cone ≥ 1 and n_beams ≥ 1, got "
                             f"{self.rays_per_cone} and {self.n_beams}")
        _check_dropout(self.dropout)

    @property
    def rays_per_beam(self) -> int:
        return self.rays_per_cone

    @property
    def max_range(self) -> float:
        return self.range_max

    @property
    def noise_scale(self) -> float:
        return self.noise_std

    @property
    def beam_angles(self) -> np.ndarray:
        """Body-frame angle of sonar i (index i-1): (i − 13)·15° for the 24-sonar ring."""
        step = 2.0 * np.pi / self.n_beams
        return (np.arange(self.n_beams) - self.n_beams // 2) * step

    def rays(self) -> tuple[np.ndarray, np.ndarray]:
        offsets = _sub_cone_offsets(math.radians(self.cone_deg), self.rays_per_cone)
        return _ring_rays(self.beam_angles, self.ring_radius, offsets)

    def readings(self, ranges: np.ndarray, eps: np.ndarray | None = None,
                 u: np.ndarray | None = None) -> np.ndarray:
        """Nearest echo per sonar, ``range_max`` when none (or dropped, u < dropout); noise
        only on echoes, clipped to [0, range_max]."""
        echo = np.isfinite(ranges)
        if u is not None and self.dropout > 0.0:
            echo &= u >= self.dropout
        out = np.where(echo, ranges, self.range_max)
        if eps is not None and self.noise_std > 0.0:
            out = np.where(echo, np.clip(out + self.noise_std * eps, 0.0, self.range_max), out)
        return out

    @property
    def scan(self) -> ScanGeometry:
        step = 2.0 * np.pi / self.n_beams
        angles = self.beam_angles
        return ScanGeometry("sonar", self.n_beams, float(angles[0]), float(angles[-1]),
                            float(step), 0.0, self.range_max, origin_radius=self.ring_radius)


@dataclass(frozen=True)
class Laser:
    """A 2-D scanner. Readings: hits in [range_min, range_max] (+ noise, clipped to that
    interval); ``no_return`` for beams that meet nothing within range_max ("inf", "nan", "zero"
    or "max" = range_max); ``too_close`` for hits nearer than range_min ("-inf", "zero",
    "nan"). The defaults follow ROS REP 117."""

    angle_min: float
    angle_increment: float
    n_beams: int
    range_min: float
    range_max: float
    no_return: NoReturn = "inf"
    too_close: TooClose = "-inf"
    noise_std: float = 0.0
    mount_x: float = 0.0
    dropout: float = 0.0

    noise_kind = "normal"
    rays_per_beam = 1

    def __post_init__(self) -> None:
        _check_dropout(self.dropout)
        if self.no_return not in NO_RETURN_VALUES:
            raise ValueError(f"Laser.no_return {self.no_return!r} is not one of "
                             f"{', '.join(NO_RETURN_VALUES)}")
        if self.too_close not in TOO_CLOSE_VALUES:
            raise ValueError(f"Laser.too_close {self.too_close!r} is not one of "
                             f"{', '.join(TOO_CLOSE_VALUES)}")
        if not 0.0 <= self.range_min < self.range_max:
            raise ValueError(f"Laser needs 0 ≤ range_min < range_max, got {self.range_min} "
                             f"and {self.range_max}")

    @property
    def angle_max(self) -> float:
        return self.angle_min + (self.n_beams - 1) * self.angle_increment

    @property
    def max_range(self) -> float:
        return self.range_max

    @property
    def noise_scale(self) -> float:
        return self.noise_std

    @property
    def beam_angles(self) -> np.ndarray:
        return self.angle_min + np.arange(self.n_beams) * self.angle_increment

    def rays(self) -> tuple[np.ndarray, np.ndarray]:
        origins = np.zeros((self.n_beams, 2))
        origins[:, 0] = self.mount_x
        return origins, unit_directions(self.beam_angles)

    def readings(self, ranges: np.ndarray, eps: np.ndarray | None = None,
                 u: np.ndarray | None = None) -> np.ndarray:
        d = np.asarray(ranges, dtype=np.float64)
        if u is not None and self.dropout > 0.0:  # a dropped beam reads as no return
            d = np.where(u < self.dropout, np.inf, d)
        if eps is not None and self.noise_std > 0.0:  # noise on measured ranges only
            d = np.where(np.isfinite(d) & (d >= self.range_min),
                         np.clip(d + self.noise_std * eps, self.range_min, self.range_max), d)
        no_return = NO_RETURN_VALUES[self.no_return]
        no_return = self.range_max if no_return is None else no_return
        measured = np.where(d < self.range_min, TOO_CLOSE_VALUES[self.too_close], d)
        return np.where(np.isinf(d), no_return, measured)

    @property
    def scan(self) -> ScanGeometry:
        return ScanGeometry("laser", self.n_beams, float(self.angle_min), float(self.angle_max),
                            float(self.angle_increment), self.range_min, self.range_max,
                            mount_x=self.mount_x)


def hokuyo_240(**overrides) -> Laser:
    """Hokuyo URG-04LX-like: 683 beams of 2π/1024 rad (0.3515625°) centred on the heading
    (±119.88°, beam 341 straight ahead), 0.02–4.0 m, REP 117 invalid readings (+inf, -inf)."""
    step = 2.0 * np.pi / 1024
    params = dict(angle_min=-341 * step, angle_increment=step, n_beams=683, range_min=0.02,
                  range_max=4.0)
    return Laser(**{**params, **overrides})


def lds_360(**overrides) -> Laser:
    """ROBOTIS LDS-01 (TurtleBot3)-like: 360 beams at 1° from 0 (straight ahead) anticlockwise,
    0.12–3.5 m. Invalid readings are 0.0, no return and too close alike, as the LDS-01 driver
    (hls_lfcd_lds_driver) publishes them; pass ``no_return="inf"`` for the Gazebo model's."""
    params = dict(angle_min=0.0, angle_increment=math.radians(1.0), n_beams=360,
                  range_min=0.12, range_max=3.5, no_return="zero", too_close="zero")
    return Laser(**{**params, **overrides})


#: ARGoS foot-bot proximity constants (footbot_proximity_default_sensor.cpp).
IR_SATURATION_DISTANCE = 0.009889556
IR_NUMERATOR = 0.0100527
IR_OFFSET = 0.000163144


@dataclass(frozen=True)
class IRRing:
    """ARGoS foot-bot proximity ring: 24 sensors at 7.5° + 15°·k anticlockwise from the heading
    on the body rim (radius 0.085036758 m), each one ray of 0.1 m outward.

    Reading for a hit at distance d from the sensor (the body surface, as ARGoS measures along
    the ray from the rim): 1.0 for d < 0.009889556 m (where the formula reaches 1), else
    0.0100527 / (d + 0.000163144); 0.0 when nothing is within range (so it drops from ~0.1 to
    0 at 0.1 m). Noise: uniform in ±noise_level added to every reading, clipped to [0, 1].
    """

    body_radius: float = 0.085036758
    range_max: float = 0.1
    noise_level: float = 0.0
    n_beams: int = 24
    start_deg: float = 7.5

    noise_kind = "uniform"
    rays_per_beam = 1
    dropout = 0.0

    @property
    def max_range(self) -> float:
        return self.range_max

    @property
    def noise_scale(self) -> float:
        return self.noise_level

    @property
    def beam_angles(self) -> np.ndarray:
        return math.radians(self.start_deg) + np.arange(self.n_beams) * (2 * np.pi / self.n_beams)

    def rays(self) -> tuple[np.ndarray, np.ndarray]:
        return _ring_rays(self.beam_angles, self.body_radius, np.zeros(1))

    def readings(self, ranges: np.ndarray, eps: np.ndarray | None = None,
                 u: np.ndarray | None = None) -> np.ndarray:
        return ir_reading(ranges, eps, self.noise_level)

    @property
    def scan(self) -> ScanGeometry:
        angles = self.beam_angles
        return ScanGeometry("ir", self.n_beams, float(angles[0]), float(angles[-1]),
                            float(2 * np.pi / self.n_beams), 0.0, self.range_max,
                            origin_radius=self.body_radius)


def ir_reading(distance: np.ndarray, eps: np.ndarray | None = None,
               noise_level: float = 0.0) -> np.ndarray:
    """ARGoS foot-bot proximity value of a distance from the sensor (inf = nothing in range);
    ``eps`` uniform in [-1, 1] scaled by ``noise_level``."""
    d = np.asarray(distance, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        value = np.where(d < IR_SATURATION_DISTANCE, 1.0, IR_NUMERATOR / (d + IR_OFFSET))
    value = np.where(np.isfinite(d), value, 0.0)
    if eps is not None and noise_level > 0.0:
        value = np.clip(value + noise_level * eps, 0.0, 1.0)
    return value


Sensor = SonarRing | Laser | IRRing


def light_intensity(points: np.ndarray, lights: np.ndarray, occluders: Scene | None = None,
                    min_distance: float = 0.05) -> np.ndarray:
    """Σ intensity / d² over lights (L, 3) rows (x, y, intensity) at points (N, 2).

    d is floored at ``min_distance`` so a robot on a light reads a finite value. With
    ``occluders`` a light counts only if no surface of that scene lies between the point and it.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    lights = np.asarray(lights, dtype=np.float64).reshape(-1, 3)
    if len(lights) == 0:
        return np.zeros(len(p))
    diff = lights[None, :, 0:2] - p[:, None, :]
    dist = np.hypot(diff[..., 0], diff[..., 1])
    value = lights[None, :, 2] / np.maximum(dist, min_distance) ** 2
    if occluders is not None:
        safe = np.where(dist > 0.0, dist, 1.0)[..., None]
        origins = np.broadcast_to(p[:, None, :], diff.shape)
        hit, _ = cast_rays(origins, diff / safe, occluders, float(dist.max()))
        value = np.where(hit < dist, 0.0, value)
    return value.sum(axis=1)
