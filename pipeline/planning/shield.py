"""A shield on the avoidance policies' actions: no action that would drive the robot's body
into what its scan shows now.

Why (issue 15, second_room with reactive people): the loop's collisions with people came from
the policies driving forward at a person standing in the way (a reactive walker pinned in its
wander box's corner by the robot's own social push, read as static or as moving by turns):
in rarely trained states the tabular policy's greedy action was an untried forward primitive
(Q = 0 beats every tried, penalised one), and a never-visited row handed the wheel back to the
path follower, which drove on to its goal behind the person. The shield judges every candidate
command against the scan points of this step (the front laser, robot frame): the body's
clearance along the command's arc over ``horizon_s`` (sampled at ``samples`` points). A command
is blocked when it would bring the body nearer than ``margin_m`` to a point AND nearer than it
is now; the policy then picks its best unblocked primitive, and when every primitive is
blocked the one that keeps the most clearance. Backing off moves away from everything the
front laser sees (it is not blocked: the robot cannot see behind it, as before).

This is shielding in the safe-RL sense (Alshiekh et al. 2018): the learned values still choose;
the shield only removes actions a one-step look at the scan shows to be unsafe.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Shield:
    radius: float            # the robot body's radius (m)
    range_min: float = 0.12  # a "too close" reading (-inf) counts as a point this near
    horizon_s: float = 0.5
    margin_m: float = 0.05
    samples: int = 3

    def __post_init__(self) -> None:
        if not (self.radius > 0 and self.horizon_s > 0 and self.margin_m >= 0
                and self.samples >= 1):
            raise ValueError("Shield needs radius > 0, horizon_s > 0, margin_m >= 0, "
                             f"samples >= 1; got {self}")

    def points(self, ranges: np.ndarray, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Scan points (N, B, 2) in the robot frame and their validity (N, B)."""
        r = np.asarray(ranges, dtype=np.float64)
        r = np.where(r == -np.inf, self.range_min, r)
        valid = np.isfinite(r) & (r > 0)
        r = np.where(valid, r, 0.0)
        return np.stack([r * np.cos(angles), r * np.sin(angles)], axis=-1), valid

    def arcs(self, commands: np.ndarray) -> np.ndarray:
        """Body centres (C, S, 2) in the robot frame along each command (v, ω) of (C, 2) at
        ``samples`` times up to ``horizon_s`` (unicycle arcs)."""
        commands = np.asarray(commands, dtype=np.float64).reshape(-1, 2)
        t = self.horizon_s * np.arange(1, self.samples + 1) / self.samples
        v, w = commands[:, :1], commands[:, 1:]
        th = w * t[None, :]
        small = np.abs(w) < 1e-9
        safe_w = np.where(small, 1.0, w)
        x = np.where(small, v * t, v / safe_w * np.sin(th))
        y = np.where(small, 0.0, v / safe_w * (1.0 - np.cos(th)))
        return np.stack([x, y], axis=-1)

    def clearance(self, ranges: np.ndarray, angles: np.ndarray,
                  commands: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(now (N,), after (N, C)): the body's gap to the nearest scan point now and its
        smallest gap along each command's arc (inf where the scan shows nothing).
        ``commands``: (C, 2) the same for every robot, or (N, C, 2) per robot."""
        pts, valid = self.points(ranges, angles)
        n = len(pts)
        dist_now = np.where(valid, np.hypot(pts[..., 0], pts[..., 1]), np.inf)
        now = dist_now.min(axis=1) - self.radius
        commands = np.asarray(commands, dtype=np.float64)
        per_robot = commands.ndim == 3
        c = commands.shape[-2]
        centres = self.arcs(commands.reshape(-1, 2)).reshape(
            (n if per_robot else 1), c, self.samples, 2)
        d = pts[:, None, None, :, :] - centres[:, :, :, None, :]   # (N, C, S, B, 2)
        dist = np.where(valid[:, None, None, :], np.hypot(d[..., 0], d[..., 1]), np.inf)
        return now, dist.min(axis=(2, 3)) - self.radius

    def blocked(self, ranges: np.ndarray, angles: np.ndarray,
                commands: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(blocked (N, C), clearance after (N, C)) of candidate commands, (C, 2) or
        (N, C, 2) as for :meth:`clearance`."""
        now, after = self.clearance(ranges, angles, commands)
        backwards = np.asarray(commands, dtype=np.float64)[..., 0] < 0
        block = (after < self.margin_m) & (after < now[:, None] - 1e-9)
        return block & ~backwards, after
