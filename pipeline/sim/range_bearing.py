"""Range-and-bearing sensor (ARGoS RAB), batched: which 60° sectors see another robot.

A robot sees a target when the target's centre is within ``range_max`` of its own centre
(ARGoS measures RAB ranges between the devices, i.e. centre to centre) and the straight line
between the centres crosses no wall or static obstacle (line of sight; other robots do not
occlude). The bearing b is the target's direction relative to the heading, anticlockwise, in
degrees in (-180, 180] (so -180° is 180°); its sector is ceil((b + 180) / 60) ∈ 1..6 (the
thesis' rule), and sector s sets bit s - 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.sim import kernels
from pipeline.sim.geometry import Scene


@dataclass(frozen=True)
class RangeBearing:
    range_max: float = 1.0  # m
    n_sectors: int = 6

    def __post_init__(self) -> None:
        if not self.range_max > 0.0 or self.n_sectors < 1:
            raise ValueError(f"RangeBearing needs range_max > 0 and n_sectors ≥ 1, got "
                             f"{self.range_max} and {self.n_sectors}")

    @property
    def sector_deg(self) -> float:
        return 360.0 / self.n_sectors

    def sectors(self, bearing: np.ndarray) -> np.ndarray:
        """1-based sector of bearings in radians (any shape): ceil((b° + 180) / width)."""
        degrees = np.degrees(np.arctan2(np.sin(bearing), np.cos(bearing)))
        degrees = np.where(degrees <= -180.0, 180.0, degrees)  # (-180, 180]
        # The clip only catches rounding at the ±180° ends.
        s = np.ceil((degrees + 180.0) / self.sector_deg).astype(np.int64)
        return np.clip(s, 1, self.n_sectors)

    def read(self, poses: np.ndarray, targets: np.ndarray, scene: Scene,
             range_max: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Poses (R, 3) of the sensing robots, target centres (R, P, 2) in each robot's world:
        (bits (R, n_sectors) uint8, distance (R,) to the nearest visible target, inf if none).
        ``range_max`` (R,) overrides the range per robot (robots of several task variants
        in one batch)."""
        poses = np.asarray(poses, np.float64)
        targets = np.asarray(targets, np.float64)
        r, p = targets.shape[:2]
        if poses.shape != (r, 3):
            raise ValueError(f"poses must have shape ({r}, 3) for targets {targets.shape}, got "
                             f"{poses.shape}")
        delta = targets - poses[:, None, :2]
        distance = np.hypot(delta[..., 0], delta[..., 1])
        reach = self.range_max if range_max is None else np.asarray(range_max, np.float64)
        near = distance <= np.broadcast_to(reach, (r,))[:, None]
        visible = near.copy()
        if near.any() and len(scene.segments) + len(scene.circles):
            i, j = np.nonzero(near)
            d = distance[i, j]
            safe = np.where(d > 0.0, d, 1.0)[:, None]
            hit, _ = kernels.cast_rays(poses[i, :2], delta[i, j] / safe, scene,
                                       float(np.max(reach)))
            visible[i, j] = hit >= d  # nothing in the way before the target's centre
        bearing = np.arctan2(delta[..., 1], delta[..., 0]) - poses[:, None, 2]
        sector = self.sectors(bearing)
        bits = np.zeros((r, self.n_sectors), np.uint8)
        rows = np.broadcast_to(np.arange(r)[:, None], (r, p))
        bits[rows[visible], sector[visible] - 1] = 1
        seen = np.where(visible, distance, np.inf).min(axis=1) if p else np.full(r, np.inf)
        return bits, seen
