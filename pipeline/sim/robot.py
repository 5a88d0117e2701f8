"""Differential-drive robots: footprint, limits, exact arc integration and collision rules.

Kinematics. A command is a twist (v, ω): forward speed (m/s) and turn rate (rad/s, positive =
anticlockwise). Wheel speeds (left, right) in m/s convert with the wheel base b:
v = (l + r) / 2, ω = (r − l) / b. One step of length dt follows the exact arc of radius v/ω
(a straight line when |ω| < 1e-9), not an Euler step, so a circle closes after 2π/ω whatever dt.

Limits and noise. Commands are clipped to ±v_max and ±omega_max; then actuator noise scales
them: v·(1 + noise_v·ε₁), ω·(1 + noise_omega·ε₂), ε ~ N(0, 1) drawn from the caller's streams.

Collisions. The footprint is a disc of ``radius``. The clearance of a centre p is the distance
from p to the nearest obstacle surface minus the radius (obstacles: segments, circles, moving
circles and, in a shared world, the other robots' discs). A step is proposed by the arc; then

* ``"stop"``: the proposed position is kept if its clearance is ≥ 0, or if it is no worse than
  the current one (so a robot that a moving obstacle ran into may move away from it); otherwise
  the robot stays where it is. The heading always turns: a disc can always rotate.
* ``"slide"``: as "stop", but a rejected move is first replaced by its component tangential to
  the nearest obstacle at the proposed position (the part of the displacement into the
  obstacle's normal is removed); that is kept if it passes the same test, else the robot stays.
  ``BatchSim(friction=μ)`` brakes it as Coulomb friction does: the tangential part shrinks by
  μ times the removed normal part (to 0 when the push is within atan(μ) of the normal).

A robot is *in contact* during a step when the proposed or the final position has clearance
< 0 (it pushes against something, or something overlaps it). A *contact event* is a step in
contact after a step not in contact; *contact steps* count every step in contact. Because a
rejected step leaves the robot where it was, a robot stops up to one step (|v|·dt) short of a
wall it drives into and stays in contact, one event, for as long as it keeps pushing.

The rules run in :mod:`pipeline.sim.kernels` (compiled) and :mod:`pipeline.sim.batch_numpy`
(the numpy reference); this file holds the robot's description and the numpy kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from pipeline.sim.geometry import colour_id

CollisionMode = Literal["stop", "slide"]
COLLISION_MODES = ("stop", "slide")
STRAIGHT_EPS = 1e-9


@dataclass(frozen=True)
class DiffDrive:
    """A round differential-drive robot. ``colour`` is what other robots' sensors see."""

    radius: float = 0.29
    wheel_base: float = 0.5
    v_max: float = 1.0
    omega_max: float = 3.0
    noise_v: float = 0.0
    noise_omega: float = 0.0
    colour: str = "black"

    def __post_init__(self) -> None:
        for name in ("radius", "wheel_base", "v_max", "omega_max"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"DiffDrive.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("noise_v", "noise_omega"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"DiffDrive.{name} must be ≥ 0, got {getattr(self, name)!r}")
        colour_id(self.colour)

    @property
    def colour_id(self) -> int:
        return colour_id(self.colour)


#: MetraLabs SCITOS G5 as in the UCI study: a ~0.58 m round base, sonar ring at its rim.
#: Wheel base and speed limits are rounded, not manufacturer figures.
SCITOS_G5 = DiffDrive(radius=0.29, wheel_base=0.45, v_max=1.0, omega_max=2.0)
#: ARGoS foot-bot: body radius 0.085036758 m, wheels 0.14 m apart.
FOOTBOT = DiffDrive(radius=0.085036758, wheel_base=0.14, v_max=0.3, omega_max=4.0)


def wheels_to_twist(wheels: np.ndarray, wheel_base: float) -> np.ndarray:
    """(N, 2) wheel speeds (left, right) in m/s -> (N, 2) twists (v, ω)."""
    w = np.asarray(wheels, dtype=np.float64)
    return np.stack([0.5 * (w[:, 0] + w[:, 1]), (w[:, 1] - w[:, 0]) / wheel_base], axis=1)


def twist_to_wheels(twists: np.ndarray, wheel_base: float) -> np.ndarray:
    """(N, 2) twists (v, ω) -> (N, 2) wheel speeds (left, right) in m/s."""
    t = np.asarray(twists, dtype=np.float64)
    half = 0.5 * wheel_base * t[:, 1]
    return np.stack([t[:, 0] - half, t[:, 0] + half], axis=1)


def wrap_angle(a):
    """Wrap angles (rad) to (-π, π]."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def integrate_arc(poses: np.ndarray, twists: np.ndarray, dt: float) -> np.ndarray:
    """Poses (N, 3) after moving each along the exact arc of its twist (N, 2) for dt."""
    x, y, th = poses[:, 0], poses[:, 1], poses[:, 2]
    v, w = twists[:, 0], twists[:, 1]
    th_new = th + w * dt
    straight = np.abs(w) < STRAIGHT_EPS
    safe_w = np.where(straight, 1.0, w)
    mid = th + 0.5 * w * dt
    dx = np.where(straight, v * dt * np.cos(mid), v / safe_w * (np.sin(th_new) - np.sin(th)))
    dy = np.where(straight, v * dt * np.sin(mid), -v / safe_w * (np.cos(th_new) - np.cos(th)))
    return np.stack([x + dx, y + dy, wrap_angle(th_new)], axis=1)
