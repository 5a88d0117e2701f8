"""The demonstrator of the NARMAX study's Exp. 6: the Exp. 5 route to the blue pillar, then
wait (v = ω = 0) until the pillar is taken away, then pass the door-like openings beyond.

State s (per robot) turns 1 once the pillar, having been reached, is no longer in view — the
same rule the learner applies to the logs (``features.narmax_bootstrap.removed_flag``). With
s = 0 it is the Exp. 5 demonstrator (which stops at the pillar); with s = 1 it steers for the
deepest opening ahead (a door reads far beyond the wall round it), slowing as the path
through the body's corridor closes.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pipeline.sim.target_route import TargetRouteDemonstrator


class DoorRouteDemonstrator:
    def __init__(self, scan: Any, radius: float, v: float = 0.1, v_door: float = 0.2,
                 free_distance: float = 1.0, gap_half_angle_deg: float = 70.0,
                 min_gap_deg: float = 20.0, gain: float = 1.5, omega_max: float = 0.8,
                 slow_distance: float = 0.9, stop_distance: float = 0.45,
                 depth_tol: float = 0.3):
        self.route = TargetRouteDemonstrator(scan, radius, v=v)
        self.angles = (self.route.angles + math.pi) % (2 * math.pi) - math.pi
        self.v_door, self.free_distance = v_door, free_distance
        self.gap_half_angle = math.radians(gap_half_angle_deg)
        self.min_gap = math.radians(min_gap_deg)
        self.gain, self.omega_max = gain, omega_max
        self.slow, self.stop, self.radius = slow_distance, stop_distance, radius
        self.depth_tol = depth_tol
        self.reached: np.ndarray | None = None
        self.s: np.ndarray | None = None

    def state(self, d: np.ndarray, target_seen: np.ndarray) -> np.ndarray:
        if self.s is None:
            self.reached, self.s = np.zeros(len(d), bool), np.zeros(len(d), bool)
        self.reached |= d.astype(bool)
        self.s |= self.reached & ~target_seen.astype(bool)
        return self.s

    def gap_heading(self, ranges: np.ndarray) -> np.ndarray:
        """Per robot: the direction of the deepest opening ahead — the beam within
        ±``gap_half_angle`` whose range, after a minimum over ±``min_gap_deg`` / 2 of beams
        (room for the body), is largest (no return = ``free_distance`` beyond the farthest)."""
        window = np.abs(self.angles) <= self.gap_half_angle
        a = self.angles[window]
        r = ranges[:, window]
        far = np.nanmax(np.where(np.isfinite(r), r, np.nan)) if np.isfinite(r).any() else 0.0
        r = np.where(np.isfinite(r), r, far + self.free_distance)
        step = abs(float(a[1] - a[0])) if len(a) > 1 else 1.0
        half = max(int(round(self.min_gap / 2 / step)), 1)
        from numpy.lib.stride_tricks import sliding_window_view

        padded = np.pad(r, ((0, 0), (half, half)), mode="edge")
        depth = sliding_window_view(padded, 2 * half + 1, axis=1).min(axis=2)
        # The middle of the run of deep directions (within ``depth_tol`` of the deepest) that
        # lies nearest the heading: the middle of the door, not its edge.
        near_best = depth >= depth.max(axis=1, keepdims=True) - self.depth_tol
        out = np.zeros(len(r))
        for i, mask in enumerate(near_best):
            edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
            centres = (a[edges[0::2]] + a[edges[1::2] - 1]) / 2
            out[i] = centres[np.argmin(np.abs(centres))]
        return out

    def __call__(self, ranges: Any, colours: Any) -> np.ndarray:
        r = np.array(ranges, dtype=np.float64)
        r[np.isnan(r)] = np.inf
        c = np.asarray(colours, dtype=np.int64)
        parts = self.route.parts(r, c)
        s = self.state(parts["d"], parts["target_seen"])
        route = self.route(r, c)
        finite = np.where(np.isfinite(r), r, 1e6)
        ahead = finite * np.cos(self.angles)
        lateral = finite * np.sin(self.angles)
        blocking = np.where((ahead > 0) & (np.abs(lateral) < self.radius + 0.08), ahead, np.inf)
        path = blocking.min(axis=1)
        danger = np.clip((self.slow - path) / (self.slow - self.stop), 0.0, 1.0)
        # A door post in the body's path: turn away from its side as the path closes.
        post = np.sign(lateral[np.arange(len(r)), np.argmin(blocking, axis=1)])
        omega = np.clip(self.gain * self.gap_heading(r) - post * self.omega_max * danger,
                        -self.omega_max, self.omega_max)
        door = np.column_stack([self.v_door * (1.0 - danger), omega])
        return np.where(s[:, None], door, route)
