"""Controllers for simulated robots: scripted demonstrators and an adapter for fitted models.

A demonstrator is "the programmer driving": a fixed rule from sensor readings to commands, whose
runs become training logs exactly as the real logs were made. The model adapter closes the loop
the other way: readings -> features named as in training -> ``model.predict`` -> commands. It
only duck-types ``predict``, so the simulator never imports a model module.

Every controller works on plain arrays, vectorised over N robots: readings (N, n_beams) in
metres, commands (N, 2) of (v m/s, omega rad/s, anticlockwise positive). Beam angles are
radians anticlockwise from the heading. Readings follow REP 117: +inf (no return) and NaN count as
"nothing seen", -inf (too close to measure) as 0 m; controllers with a ``range_max`` clip to it.
(A scanner configured to report no return as 0 would read as touching: keep "inf".)

The UCI ring: sensor i (1-based) of the 24 points (i - 13) * 15 degrees anticlockwise from the
heading (S13 ahead, S19 left, S7 right, S1 behind), i.e. a 24-beam scan with
``angle_min = -pi``, ``angle_increment = pi / 12``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from pipeline.features.coarse_coding import UCI_ARCS, arc_minima
from pipeline.io.uci import ACTIONS, SENSOR_COLUMNS
from pipeline.sim.geometry import COLOUR_IDS

MOVE_FORWARD, SLIGHT_RIGHT, SHARP_RIGHT, SLIGHT_LEFT = ACTIONS

#: Action -> (v m/s, omega rad/s) for a slow indoor robot; right turns are negative omega.
ACTION_COMMANDS: dict[str, tuple[float, float]] = {
    MOVE_FORWARD: (0.3, 0.0),
    SLIGHT_RIGHT: (0.2, -0.3),
    SHARP_RIGHT: (0.1, -1.0),
    SLIGHT_LEFT: (0.2, 0.3),
}

#: The UCI sonar ring as a scan (sensor i at angle_min + (i - 1) * angle_increment).
UCI_RING_ANGLE_MIN = -math.pi
UCI_RING_ANGLE_INCREMENT = math.pi / 12
UCI_RING_SIZE = 24

#: Thresholds (m) of the rule behind the published UCI labels: a 4-leaf decision tree on
#: (SD_front, SD_left) of sensor_readings_4.data reproduces all 5456 labels with these cuts
#: (midpoints between the nearest published values, which have 1 mm resolution: Sharp-Right up
#: to front 0.900, others from 0.901; Slight-Right up to left 0.494, Forward 0.495..0.900,
#: Slight-Left from 0.902).
UCI_FRONT_SHARP = 0.9005
UCI_LEFT_NEAR = 0.4945
UCI_LEFT_FAR = 0.901


def beam_angles(angle_min: float, angle_increment: float, n_beams: int) -> np.ndarray:
    """The beam angles (rad) of a scan, wrapped to [-pi, pi)."""
    angles = angle_min + angle_increment * np.arange(n_beams)
    return (angles + math.pi) % (2 * math.pi) - math.pi


def uci_ring_angles() -> np.ndarray:
    """Angles (rad) of the 24 UCI sonars, S1..S24: (i - 13) * 15 degrees."""
    return np.deg2rad((np.arange(1, UCI_RING_SIZE + 1) - 13) * 15.0)


def _readings(readings: Any, n_beams: int | None = None, name: str = "readings") -> np.ndarray:
    """float64 (N, n) copy with NaN as +inf (no return) and -inf (too close) as 0; checks the
    shape."""
    array = np.array(readings, dtype=np.float64)
    if array.ndim != 2:
        raise ValueError(f"{name} must be 2-D (robots x beams), got shape {array.shape}")
    if n_beams is not None and array.shape[1] != n_beams:
        raise ValueError(f"{name} must have {n_beams} beams per robot, got {array.shape[1]}")
    array[np.isnan(array)] = np.inf
    array[np.isneginf(array)] = 0.0
    return array


def action_commands(actions: Any, mapping: Mapping[str, Sequence[float]] = ACTION_COMMANDS
                    ) -> np.ndarray:
    """(v, omega) per action name: (N,) names -> (N, 2) float64."""
    names = np.asarray(actions, dtype=object).astype(str).ravel()
    unique, inverse = np.unique(names, return_inverse=True)
    unknown = [str(u) for u in unique if u not in mapping]
    if unknown:
        raise ValueError(f"no command for actions {unknown}; the mapping has {list(mapping)}")
    table = np.array([tuple(mapping[u]) for u in unique], dtype=np.float64).reshape(-1, 2)
    return table[inverse.ravel()] if len(names) else np.empty((0, 2))


def uci_wall_following_rule(front: Any, left: Any, front_sharp: float = UCI_FRONT_SHARP,
                            left_near: float = UCI_LEFT_NEAR, left_far: float = UCI_LEFT_FAR
                            ) -> np.ndarray:
    """The UCI labels from the simplified distances (m), wall on the left:
    front <= front_sharp: Sharp-Right-Turn; else left <= left_near: Slight-Right-Turn;
    else left <= left_far: Move-Forward; else Slight-Left-Turn. NaN counts as no echo (far)."""
    front = np.nan_to_num(np.asarray(front, dtype=np.float64), nan=np.inf)
    left = np.nan_to_num(np.asarray(left, dtype=np.float64), nan=np.inf)
    codes = np.select([front <= front_sharp, left <= left_near, left <= left_far], [2, 1, 0], 3)
    return np.asarray(ACTIONS)[codes]


def _mapping_field() -> Any:
    return field(default_factory=lambda: dict(ACTION_COMMANDS))


@dataclass(frozen=True)
class UciWallFollower:
    """Wall on the LEFT (clockwise round a room), from the 24-sonar ring: the rule that labelled
    the real UCI log (``uci_wall_following_rule`` on front = min S11..S15, left = min S18..S20),
    turned into commands with ``mapping``."""

    front_sharp: float = UCI_FRONT_SHARP
    left_near: float = UCI_LEFT_NEAR
    left_far: float = UCI_LEFT_FAR
    mapping: dict[str, tuple[float, float]] = _mapping_field()

    def __post_init__(self) -> None:
        if not self.left_near <= self.left_far:
            raise ValueError(f"left_near {self.left_near} must be <= left_far {self.left_far}")

    def distances(self, readings: Any) -> tuple[np.ndarray, np.ndarray]:
        """(front, left) per robot from (N, 24) ring readings."""
        ring = _readings(readings, UCI_RING_SIZE)
        both = arc_minima(ring, {k: UCI_ARCS[k] for k in ("SD_front", "SD_left")})
        return both[:, 0], both[:, 1]

    def actions(self, readings: Any) -> np.ndarray:
        front, left = self.distances(readings)
        return uci_wall_following_rule(front, left, self.front_sharp, self.left_near,
                                       self.left_far)

    def __call__(self, readings: Any) -> np.ndarray:
        return action_commands(self.actions(readings), self.mapping)


def _beam_index(angle: float, angle_min: float, angle_increment: float, n_beams: int) -> int:
    """The beam nearest ``angle`` (trying +-2 pi, for scans over [0, 2 pi))."""
    for shift in (0.0, 2 * math.pi, -2 * math.pi):
        k = round((angle + shift - angle_min) / angle_increment)
        if 0 <= k < n_beams:
            return k
    raise ValueError(f"no beam at {math.degrees(angle):.1f} deg: the scan covers "
                     f"{math.degrees(angle_min):.1f} deg + {n_beams} x "
                     f"{math.degrees(angle_increment):.3f} deg")


@dataclass(frozen=True)
class LaserRightWallFollower:
    """Right-wall following from a laser scan, continuous (v, omega).

    Two beams, one straight right (-90 deg) and one ``look_angle`` ahead of it, give the distance
    D to the wall and the heading relative to it phi (positive: turning away):
    tan phi = (a cos t - b) / (a sin t), D = b cos phi. A PD on D with the derivative taken along
    the path, dD/ds = sin phi (stateless, so any number of robots and restarts):
    omega = -kp (D - target) - kd sin phi. With no wall within ``lost_distance`` the robot arcs
    right (``search_v``, ``search_omega``) to find one. An obstacle ahead (min range within
    +-``front_half_angle``) below ``slow_distance`` scales v down to 0 at ``stop_distance`` and
    blends omega towards a left turn at ``omega_max`` (an inside corner).
    """

    angle_min: float
    angle_increment: float
    target: float = 0.5
    kp: float = 1.0
    kd: float = 0.8
    v_max: float = 0.22
    omega_max: float = 1.5
    look_angle: float = math.pi / 4
    lost_distance: float = 1.5
    search_v: float = 0.15
    search_omega: float = -0.4
    front_half_angle: float = math.pi / 6
    slow_distance: float = 0.8
    stop_distance: float = 0.35

    def __post_init__(self) -> None:
        if self.angle_increment == 0:
            raise ValueError("angle_increment must not be 0")
        if not 0 < self.look_angle < math.pi / 2:
            raise ValueError(f"look_angle must be in (0, pi/2), got {self.look_angle}")
        if not 0 <= self.stop_distance < self.slow_distance:
            raise ValueError(f"need 0 <= stop_distance {self.stop_distance} < slow_distance "
                             f"{self.slow_distance}")

    def wall(self, readings: Any) -> tuple[np.ndarray, np.ndarray]:
        """(D, phi) per robot; D is +inf where a beam sees nothing within ``lost_distance``."""
        scan = _readings(readings)
        n = scan.shape[1]
        right = _beam_index(-math.pi / 2, self.angle_min, self.angle_increment, n)
        ahead = _beam_index(-math.pi / 2 + self.look_angle, self.angle_min, self.angle_increment,
                            n)
        b, a = scan[:, right], scan[:, ahead]
        seen = (b <= self.lost_distance) & (a <= self.lost_distance)
        a, b = np.where(seen, a, 1.0), np.where(seen, b, 1.0)
        phi = np.arctan2(a * math.cos(self.look_angle) - b, a * math.sin(self.look_angle))
        return np.where(seen, b * np.cos(phi), np.inf), np.where(seen, phi, 0.0)

    def __call__(self, readings: Any) -> np.ndarray:
        scan = _readings(readings)
        angles = beam_angles(self.angle_min, self.angle_increment, scan.shape[1])
        ahead = np.abs(angles) <= self.front_half_angle
        front = scan[:, ahead].min(axis=1) if ahead.any() else np.full(len(scan), np.inf)
        free = np.clip((front - self.stop_distance) / (self.slow_distance - self.stop_distance),
                       0.0, 1.0)
        d, phi = self.wall(scan)
        seen = np.isfinite(d)
        pd_omega = -self.kp * (np.where(seen, d, self.target) - self.target) - self.kd * np.sin(phi)
        omega = np.where(seen, pd_omega, self.search_omega)
        omega = free * omega + (1.0 - free) * self.omega_max
        v = free * np.where(seen, self.v_max, self.search_v)
        return np.column_stack([v, np.clip(omega, -self.omega_max, self.omega_max)])


@dataclass(frozen=True)
class FreerSideAvoider:
    """Obstacle avoidance turning towards the freer side, from any ring of range sensors.

    Proximity p = 1 - d / range_max (0 far, 1 touching). The freer side is the one whose beams
    (angles in (0, side_angle] left, [-side_angle, 0) right) have the lower mean proximity; ties
    turn ``tie_turn`` (+1 left). Danger = how far the nearest reading within
    +-``front_half_angle`` is below ``slow_distance`` (0) towards ``stop_distance`` (1).
    v = v_max (1 - danger); omega = omega_max * side * max(danger, side_gain |p_r - p_l|).
    """

    angles: tuple[float, ...]
    range_max: float
    v_max: float = 0.2
    omega_max: float = 1.0
    front_half_angle: float = math.pi / 4
    side_angle: float = math.pi / 2
    slow_distance: float = 0.6
    stop_distance: float = 0.2
    side_gain: float = 2.0
    tie_turn: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "angles", tuple(float(a) for a in np.ravel(self.angles)))
        if self.range_max <= 0:
            raise ValueError(f"range_max must be > 0, got {self.range_max}")
        if not 0 <= self.stop_distance < self.slow_distance:
            raise ValueError(f"need 0 <= stop_distance {self.stop_distance} < slow_distance "
                             f"{self.slow_distance}")
        if self.tie_turn not in (-1, 1):
            raise ValueError(f"tie_turn must be +1 (left) or -1 (right), got {self.tie_turn}")

    def __call__(self, readings: Any) -> np.ndarray:
        d = np.minimum(_readings(readings, len(self.angles)), self.range_max)
        angles = (np.asarray(self.angles) + math.pi) % (2 * math.pi) - math.pi
        p = 1.0 - d / self.range_max

        def arc_mean(mask: np.ndarray) -> np.ndarray:
            return p[:, mask].mean(axis=1) if mask.any() else np.zeros(len(p))

        p_left = arc_mean((angles > 0) & (angles <= self.side_angle))
        p_right = arc_mean((angles < 0) & (angles >= -self.side_angle))
        ahead = np.abs(angles) <= self.front_half_angle
        front = d[:, ahead].min(axis=1) if ahead.any() else np.full(len(d), np.inf)
        danger = np.clip((self.slow_distance - front) / (self.slow_distance - self.stop_distance),
                         0.0, 1.0)
        side = np.sign(p_right - p_left)
        side[side == 0] = self.tie_turn
        urgency = np.maximum(danger, np.clip(self.side_gain * np.abs(p_right - p_left), 0, 1))
        return np.column_stack([self.v_max * (1.0 - danger), self.omega_max * side * urgency])


@dataclass(frozen=True)
class ColourTurner:
    """Colour-dependent turning: the nearest coloured object within ``trigger_distance`` and
    +-``fov_half_angle`` decides: ``red`` -> turn left (+omega_turn), ``green`` -> turn right,
    at ``v_turn``; nothing coloured in view -> straight ahead at ``v_forward``. Colour ids are
    per ray, as the simulator reports them (``COLOUR_IDS``); any other id is a plain wall."""

    angles: tuple[float, ...]
    red: int = COLOUR_IDS["red"]
    green: int = COLOUR_IDS["green"]
    trigger_distance: float = 0.6
    fov_half_angle: float = math.pi / 4
    v_forward: float = 0.2
    v_turn: float = 0.05
    omega_turn: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "angles", tuple(float(a) for a in np.ravel(self.angles)))
        if self.red == self.green:
            raise ValueError(f"red and green need different colour ids, both are {self.red}")

    def turn(self, ranges: Any, colours: Any) -> np.ndarray:
        """+1 (red: left), -1 (green: right) or 0 per robot."""
        d = _readings(ranges, len(self.angles), "ranges")
        c = np.asarray(colours)
        if c.shape != d.shape:
            raise ValueError(f"colours shape {c.shape} differs from ranges shape {d.shape}")
        angles = (np.asarray(self.angles) + math.pi) % (2 * math.pi) - math.pi
        coloured = ((c == self.red) | (c == self.green)) & (d <= self.trigger_distance)
        coloured &= np.abs(angles) <= self.fov_half_angle
        nearest = np.argmin(np.where(coloured, d, np.inf), axis=1) if d.shape[1] else None
        if nearest is None:
            return np.zeros(len(d))
        seen = coloured.any(axis=1)
        colour = c[np.arange(len(d)), nearest]
        return np.where(seen, np.where(colour == self.red, 1.0, -1.0), 0.0)

    def __call__(self, ranges: Any, colours: Any) -> np.ndarray:
        turn = self.turn(ranges, colours)
        v = np.where(turn != 0, self.v_turn, self.v_forward)
        return np.column_stack([v, turn * self.omega_turn])


FEATURE_SETS = {"24": 24, "4": 4, "2": 2}


@dataclass(frozen=True)
class ModelController:
    """A fitted classifier (anything with ``predict(X)`` returning action names) as a
    controller for the 24-sonar ring. ``features`` is what the model was trained on: ``"24"``
    (columns S1..S24), ``"4"`` (SD_front, SD_left, SD_right, SD_back) or ``"2"`` (SD_front,
    SD_left), the simplified distances being arc minima (``UCI_ARCS``). Readings that are not
    finite become ``no_echo`` (the UCI logs report no echo as ~5 m) unless it is None."""

    model: Any
    features: str = "24"
    mapping: dict[str, tuple[float, float]] = _mapping_field()
    no_echo: float | None = 5.0

    def __post_init__(self) -> None:
        if self.features not in FEATURE_SETS:
            raise ValueError(f"features must be one of {sorted(FEATURE_SETS)}, "
                             f"got {self.features!r}")
        if not callable(getattr(self.model, "predict", None)):
            raise TypeError(f"{type(self.model).__name__} has no predict(X) method")

    def feature_array(self, readings: Any) -> tuple[np.ndarray, list[str]]:
        """The model's inputs (robots x features) and their column names."""
        ring = _readings(readings, UCI_RING_SIZE)
        if self.no_echo is not None:
            ring[~np.isfinite(ring)] = self.no_echo
        columns = list(SENSOR_COLUMNS[FEATURE_SETS[self.features]])
        if self.features == "24":
            return ring, columns
        return arc_minima(ring, {c: UCI_ARCS[c] for c in columns}), columns

    def feature_frame(self, readings: Any) -> pd.DataFrame:
        values, columns = self.feature_array(readings)
        return pd.DataFrame(values, columns=columns)

    def actions(self, readings: Any) -> np.ndarray:
        fast = getattr(self.model, "predict_array", None)  # skips DataFrame checks per step
        if fast is not None:
            values, columns = self.feature_array(readings)
            raw = fast(values, columns)
        else:
            values = self.feature_frame(readings)
            raw = self.model.predict(values)
        predicted = np.asarray(raw, dtype=object).astype(str).ravel()
        if len(predicted) != len(values):
            raise ValueError(f"model predicted {len(predicted)} actions for {len(values)} robots")
        return predicted

    def __call__(self, readings: Any) -> np.ndarray:
        return action_commands(self.actions(readings), self.mapping)


@dataclass(frozen=True)
class SectorPolicyController:
    """A laser controller that sees only coarse-coded sectors: readings -> the 11 sector means
    over ``fov_deg`` (rightmost first, clipped at ``clip``; ``laser_sectors.SectorCoder``) ->
    ``policy(U (N, n_sectors)) -> (N, 2)`` commands. The policy is any callable (e.g. a
    fitted region controller's adapter), so the simulator still never imports a model."""

    policy: Any
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    n_sectors: int = 11
    fov_deg: float = 240.0
    clip: float = 1.5

    def sectors(self, readings: Any) -> np.ndarray:
        from pipeline.features.laser_sectors import SectorCoder

        coder = SectorCoder(n_sectors=self.n_sectors, fov_deg=self.fov_deg, reduce="mean",
                            clip=self.clip)
        return coder.transform(np.asarray(readings, dtype=np.float64), self.angle_min,
                               self.angle_increment, self.range_min, self.range_max)

    def __call__(self, readings: Any) -> np.ndarray:
        commands = np.asarray(self.policy(self.sectors(readings)), dtype=np.float64)
        if commands.shape != (len(readings), 2):
            raise ValueError(f"policy returned shape {commands.shape}, expected "
                             f"({len(readings)}, 2)")
        return commands


@dataclass(frozen=True)
class RouteFollower:
    """A demonstrator that knows the route: pure pursuit along a closed polyline of
    ``waypoints`` (x, y) from the robot's true pose. The target is ``lookahead`` metres along
    the route ahead of the nearest route point; ω = gain × heading error (clipped to
    ±omega_max), v constant. Unlike the other demonstrators it reads poses, not readings, so
    it drives via :meth:`commands` (N, 3) poses -> (N, 2)."""

    waypoints: tuple[tuple[float, float], ...]
    v: float = 0.15
    lookahead: float = 0.6
    gain: float = 2.0
    omega_max: float = 1.0

    def __post_init__(self) -> None:
        if len(self.waypoints) < 3:
            raise ValueError(f"a closed route needs >= 3 waypoints, got {len(self.waypoints)}")

    def _segments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        pts = np.asarray(self.waypoints, dtype=np.float64)
        a, b = pts, np.roll(pts, -1, axis=0)
        lengths = np.hypot(*(b - a).T)
        return a, b - a, np.concatenate([[0.0], np.cumsum(lengths)])

    def point_at(self, s: np.ndarray) -> np.ndarray:
        """Route points at arc lengths s (wrapped round the loop)."""
        a, d, cum = self._segments()
        s = np.mod(s, cum[-1])
        k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(a) - 1)
        frac = (s - cum[k]) / np.maximum(cum[k + 1] - cum[k], 1e-12)
        return a[k] + d[k] * frac[:, None]

    def progress(self, xy: np.ndarray) -> np.ndarray:
        """Arc length of the nearest route point for each position (N, 2)."""
        a, d, cum = self._segments()
        rel = xy[:, None, :] - a[None]
        t = np.clip((rel * d[None]).sum(-1) / np.maximum((d * d).sum(-1), 1e-12), 0, 1)
        dist = np.hypot(*(rel - t[..., None] * d[None]).transpose(2, 0, 1))
        k = np.argmin(dist, axis=1)
        return cum[k] + t[np.arange(len(xy)), k] * np.hypot(*d[k].T)

    def commands(self, poses: Any) -> np.ndarray:
        poses = np.asarray(poses, dtype=np.float64)
        target = self.point_at(self.progress(poses[:, :2]) + self.lookahead)
        bearing = np.arctan2(target[:, 1] - poses[:, 1], target[:, 0] - poses[:, 0])
        error = (bearing - poses[:, 2] + math.pi) % (2 * math.pi) - math.pi
        omega = np.clip(self.gain * error, -self.omega_max, self.omega_max)
        return np.column_stack([np.full(len(poses), self.v), omega])
