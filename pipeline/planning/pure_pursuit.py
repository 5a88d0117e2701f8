"""Pure-pursuit path following, batched: each robot steers along the circular arc through a
point ``lookahead`` metres ahead on its own path.

Progress along each path only moves forward (the nearest point is searched from the last one
on, within ``window`` points), so a path that passes near itself is not short-cut. A target
more than ``turn_in_place_rad`` off the heading makes the robot turn on the spot first; speed
tapers within ``slow_radius`` of the goal and is zero inside ``goal_tolerance``.
"""

from __future__ import annotations

import numpy as np

from pipeline.sim.robot import wrap_angle


def densify(path: np.ndarray, spacing: float) -> np.ndarray:
    """The polyline with points at most ``spacing`` apart (its vertices kept)."""
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / spacing)))
        out.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.vstack(out)


class PurePursuit:
    def __init__(self, n_robots: int, lookahead: float = 0.5, speed: float = 0.35,
                 omega_max: float = 2.0, goal_tolerance: float = 0.25, slow_radius: float = 0.6,
                 turn_in_place_rad: float = 1.2, window: int = 40) -> None:
        if not (lookahead > 0 and speed > 0 and omega_max > 0 and goal_tolerance > 0):
            raise ValueError(f"lookahead, speed, omega_max and goal_tolerance must be > 0, got "
                             f"{lookahead}, {speed}, {omega_max}, {goal_tolerance}")
        self.n, self.lookahead, self.speed, self.omega_max = n_robots, lookahead, speed, omega_max
        self.goal_tolerance, self.slow_radius = goal_tolerance, slow_radius
        self.turn_in_place_rad, self.window = turn_in_place_rad, window
        self.spacing = min(0.1, lookahead / 4)  # path points: the nearest one is a fair projection
        self.paths: list[np.ndarray] = [np.zeros((1, 2))] * n_robots
        self.progress = np.zeros(n_robots, dtype=np.int64)

    def set_path(self, i: int, path: np.ndarray) -> None:
        path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
        if len(path) < 1:
            raise ValueError("a path needs at least one point")
        self.paths[i] = densify(path, self.spacing)
        self.progress[i] = 0

    def goal_reached(self, poses: np.ndarray) -> np.ndarray:
        goals = np.array([p[-1] for p in self.paths])
        return np.hypot(*(poses[:, :2] - goals).T) <= self.goal_tolerance

    def cross_track(self, poses: np.ndarray) -> np.ndarray:
        """Distance (N,) from each robot to its path's points."""
        return np.array([np.min(np.hypot(*(p - q[:2]).T)) for p, q in zip(self.paths, poses,
                                                                           strict=True)])

    def targets(self, poses: np.ndarray) -> np.ndarray:
        """(N, 2) lookahead points; updates the progress along each path."""
        out = np.empty((self.n, 2))
        for i, (path, pose) in enumerate(zip(self.paths, poses, strict=True)):
            k0 = self.progress[i]
            seg = path[k0:k0 + self.window]
            d = np.hypot(*(seg - pose[:2]).T)
            k = k0 + int(np.argmin(d))
            self.progress[i] = k
            ahead = np.hypot(*(path[k:] - pose[:2]).T) >= self.lookahead
            j = k + int(np.argmax(ahead)) if ahead.any() else len(path) - 1
            out[i] = path[j]
        return out

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        """Commands (N, 2) of (v, ω) for robots at ``poses`` (N, 3)."""
        target = self.targets(poses)
        rel = target - poses[:, :2]
        dist = np.hypot(*rel.T)
        alpha = wrap_angle(np.arctan2(rel[:, 1], rel[:, 0]) - poses[:, 2])
        goals = np.array([p[-1] for p in self.paths])
        to_goal = np.hypot(*(goals - poses[:, :2]).T)
        v = self.speed * np.clip(to_goal / self.slow_radius, 0.3, 1.0)
        # ω = v·κ with κ = 2 sin α / L, the arc through the target point
        omega = np.clip(2.0 * v * np.sin(alpha) / np.maximum(dist, 1e-6), -self.omega_max,
                        self.omega_max)
        spin = np.abs(alpha) > self.turn_in_place_rad
        v = np.where(spin, 0.0, v)
        omega = np.where(spin, np.sign(alpha) * 0.6 * self.omega_max, omega)
        done = to_goal <= self.goal_tolerance
        return np.column_stack([np.where(done, 0.0, v), np.where(done, 0.0, omega)])
