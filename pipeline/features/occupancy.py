"""A log-odds occupancy grid from laser scans and the poses they were taken at (pure numpy).

Why here: the inspection recordings show it as the map of real logs (what the monitoring study
took from SLAM), and the wayfinding work may plan on it. It uses the poses as logged, so
odometry drift stays visible as smeared or doubled walls: this is a map of what the robot
believed, not a corrected one.

Each valid reading adds ``hit`` to the cell it ends in; the cells the beam crossed before it add
``miss`` (sampled every ``step`` along the beam, each (beam, cell) counted once per sample, so a
cell crossed lengthwise by a beam counts at most ``ceil(cell / step)`` times). Readings of +inf
(no return, REP 117) clear free space up to ``free_range`` only when ``clear_no_return``;
readings that are NaN, -inf or outside [range_min, range_max] are ignored. Values are clamped to
[-clamp, clamp]. Cost: about (beams x mean range / step) samples; ``beam_every`` thins the beams
used for free space (hits always use every beam).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Chunk of scans processed at once: bounds the temporary sample arrays to a few hundred MB.
_CHUNK_SAMPLES = 8_000_000  # also keeps float32 sample counters exact (< 2**24)


@dataclass(frozen=True)
class OccupancyGrid:
    """``log_odds`` (H, W) float32; cell (i, j) covers x in origin_x + j*cell .. +cell and y in
    origin_y + i*cell .. +cell (row index grows with y)."""

    log_odds: np.ndarray
    origin: tuple[float, float]
    cell: float

    def cell_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) of world points (P, 2); may lie outside the grid."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        cols = np.floor((xy[:, 0] - self.origin[0]) / self.cell).astype(np.int64)
        rows = np.floor((xy[:, 1] - self.origin[1]) / self.cell).astype(np.int64)
        return rows, cols

    def probability(self) -> np.ndarray:
        return 1.0 / (1.0 + np.exp(-self.log_odds.astype(np.float64)))


def _valid(ranges: np.ndarray, range_min: float, range_max: float) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return np.isfinite(ranges) & (ranges >= range_min) & (ranges <= range_max) & (ranges > 0)


def beam_origins(poses: np.ndarray, laser_xy: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """(N, 2) world position of a scanner mounted at ``laser_xy`` on robots at ``poses``."""
    poses = np.asarray(poses, dtype=np.float64)
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    return np.column_stack([poses[:, 0] + c * laser_xy[0] - s * laser_xy[1],
                            poses[:, 1] + s * laser_xy[0] + c * laser_xy[1]])


def occupancy_grid(ranges: np.ndarray, angles: np.ndarray, poses: np.ndarray, *,
                   laser_xy: tuple[float, float] = (0.0, 0.0), range_min: float = 0.0,
                   range_max: float = np.inf, cell: float = 0.05, step: float | None = None,
                   max_range: float = 10.0, hit: float = 0.85, miss: float = -0.4,
                   clamp: float = 5.0, beam_every: int = 1, clear_no_return: bool = False,
                   free_range: float = 3.0, margin: float = 0.5) -> OccupancyGrid:
    """The grid of scans ``ranges`` (N, B) at robot-frame beam ``angles`` (B,) from ``poses``
    (N, 3) world (x, y, theta). Readings beyond ``max_range`` are ignored (far readings of old
    scanners are the least accurate and cost the most). Rows with a NaN pose are skipped."""
    ranges = np.asarray(ranges, dtype=np.float32)
    angles = np.asarray(angles, dtype=np.float64).reshape(-1)
    poses = np.asarray(poses, dtype=np.float64)
    if ranges.ndim != 2 or ranges.shape[1] != len(angles) or poses.shape != (len(ranges), 3):
        raise ValueError(f"need ranges (N, B), angles (B,), poses (N, 3); got {ranges.shape}, "
                         f"{angles.shape}, {poses.shape}")
    if cell <= 0 or max_range <= 0 or beam_every < 1:
        raise ValueError(f"need cell > 0, max_range > 0, beam_every >= 1; got {cell}, "
                         f"{max_range}, {beam_every}")
    step = cell if step is None else step
    keep = np.isfinite(poses).all(axis=1)
    ranges, poses = ranges[keep], poses[keep]
    origins = beam_origins(poses, laser_xy)
    valid = _valid(ranges, range_min, min(range_max, max_range))
    free_r = np.where(valid, ranges, np.float32(0.0))
    if clear_no_return:
        free_r = np.where(np.isposinf(ranges), np.float32(free_range), free_r)
    heading = poses[:, 2:3] + angles[None, :]  # (N, B)
    cos, sin = np.cos(heading), np.sin(heading)
    hx = origins[:, 0:1] + cos * ranges
    hy = origins[:, 1:2] + sin * ranges
    hits = np.column_stack([hx[valid], hy[valid]])
    extent = np.vstack([hits, origins]) if len(hits) else origins
    if len(extent) == 0:
        return OccupancyGrid(np.zeros((1, 1), np.float32), (0.0, 0.0), float(cell))
    lo = extent.min(axis=0) - margin
    hi = extent.max(axis=0) + margin
    shape = (int(np.ceil((hi[1] - lo[1]) / cell)) + 1, int(np.ceil((hi[0] - lo[0]) / cell)) + 1)
    grid = OccupancyGrid(np.zeros(shape, np.float32), (float(lo[0]), float(lo[1])), float(cell))
    counts_miss = _free_counts(grid, origins, cos[:, ::beam_every], sin[:, ::beam_every],
                               free_r[:, ::beam_every], step)
    rows, cols = grid.cell_of(hits)
    counts_hit = np.bincount(rows * shape[1] + cols, minlength=shape[0] * shape[1])
    # A hit cell also lies on the beams that ended in it: only its hits count there, so a wall
    # seen at grazing angles is not erased by the beams that end on it.
    counts_miss[counts_hit > 0] = 0
    log_odds = hit * counts_hit + miss * counts_miss
    np.clip(log_odds, -clamp, clamp, out=log_odds)
    return OccupancyGrid(log_odds.reshape(shape).astype(np.float32), grid.origin, grid.cell)


def _free_counts(grid: OccupancyGrid, origins: np.ndarray, cos: np.ndarray, sin: np.ndarray,
                 free_r: np.ndarray, step: float) -> np.ndarray:
    """Per cell, how many free-space samples (every ``step`` along each beam, short of its end
    by one step) fell in it. Worked in cell units and float32: this loop is the grid's cost."""
    h, w = grid.log_odds.shape
    counts = np.zeros(h * w, dtype=np.float64)
    n_samples = np.maximum(np.floor(free_r / step).astype(np.int64) - 1, 0)  # (N, B)
    n_beams = cos.shape[1]
    # per beam: its origin and its step, in cells
    ox = np.repeat((origins[:, 0] - grid.origin[0]) / grid.cell, n_beams).astype(np.float32)
    oy = np.repeat((origins[:, 1] - grid.origin[1]) / grid.cell, n_beams).astype(np.float32)
    dx = (cos * (step / grid.cell)).astype(np.float32).ravel()
    dy = (sin * (step / grid.cell)).astype(np.float32).ravel()
    n_all = n_samples.ravel()
    ends = np.cumsum(n_all)
    start = 0
    while start < len(n_all):
        # as many beams as fit in one chunk of samples (at least one)
        stop = max(start + 1, int(np.searchsorted(ends, (ends[start - 1] if start else 0)
                                                  + _CHUNK_SAMPLES, side="right")))
        n = n_all[start:stop]
        total = int(n.sum())
        if total:
            k = np.arange(1, total + 1, dtype=np.float32)
            k -= np.repeat((np.cumsum(n) - n).astype(np.float32), n)
            col = np.repeat(ox[start:stop], n) + np.repeat(dx[start:stop], n) * k
            row = np.repeat(oy[start:stop], n) + np.repeat(dy[start:stop], n) * k
            col = col.astype(np.int64)
            row = row.astype(np.int64)
            inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
            counts += np.bincount((row * w + col)[inside], minlength=h * w)
        start = stop
    return counts
