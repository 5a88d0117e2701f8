"""An occupancy grid rasterised from a scenario's static geometry.

Why rasterise the known map: the planner needs free space before the robot has seen it. A cell
is occupied when its centre is nearer than ``inflate`` (robot radius + margin) to a wall,
circle or box edge, or lies inside a box or polygon; so A* can treat the robot as a point.
Moving obstacles are not in the grid (they are the avoidance layer's business).
The grid built from scans and poses (issue 8) is the drop-in replacement for a robot that
does not know its map: anything with the same three fields works for :mod:`astar`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.sim.geometry import inside_polygon
from pipeline.sim.kernels import point_clearance
from pipeline.sim.scenario import Scenario


@dataclass(frozen=True)
class OccupancyGrid:
    """``occupied`` (rows = y, cols = x) bool; cell (r, c) spans x in origin_x + c·res .. +res."""

    occupied: np.ndarray
    origin: tuple[float, float]
    resolution: float
    clearance: np.ndarray | None = None  # metres from each cell centre to the nearest surface

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape

    def cell_of(self, xy: np.ndarray) -> tuple[int, int]:
        """(row, col) of a world point, clipped to the grid."""
        c = int(np.clip((xy[0] - self.origin[0]) // self.resolution, 0, self.shape[1] - 1))
        r = int(np.clip((xy[1] - self.origin[1]) // self.resolution, 0, self.shape[0] - 1))
        return r, c

    def centres(self, cells: np.ndarray) -> np.ndarray:
        """World (x, y) of cell centres, cells (P, 2) of (row, col)."""
        cells = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
        return np.column_stack([self.origin[0] + (cells[:, 1] + 0.5) * self.resolution,
                                self.origin[1] + (cells[:, 0] + 0.5) * self.resolution])


def rasterise(scenario: Scenario, resolution: float = 0.1, inflate: float = 0.2,
              margin: float = 0.5) -> OccupancyGrid:
    """The grid of ``scenario``'s static obstacles over its bounds (+ ``margin``)."""
    if not (resolution > 0 and inflate >= 0):
        raise ValueError(f"need resolution > 0 and inflate >= 0, got {resolution}, {inflate}")
    x0, y0, x1, y1 = scenario.scene.bounds
    x0, y0, x1, y1 = x0 - margin, y0 - margin, x1 + margin, y1 + margin
    nx, ny = int(np.ceil((x1 - x0) / resolution)), int(np.ceil((y1 - y0) / resolution))
    cx = x0 + (np.arange(nx) + 0.5) * resolution
    cy = y0 + (np.arange(ny) + 0.5) * resolution
    points = np.stack(np.meshgrid(cx, cy), axis=-1).reshape(-1, 2)
    clearance, _ = point_clearance(points, scenario.scene)
    occupied = clearance < inflate
    for solid in scenario.solids:
        occupied |= inside_polygon(points, solid)
    return OccupancyGrid(occupied.reshape(ny, nx), (float(x0), float(y0)), float(resolution),
                         np.where(occupied, 0.0, clearance).reshape(ny, nx))


def with_points(grid: OccupancyGrid, points: np.ndarray, inflate: float) -> OccupancyGrid:
    """``grid`` with surface points (P, 2) it does not know (what the laser sees off the map:
    a person standing in the way) added: cells nearer than ``inflate`` to one are occupied and
    the clearance is the nearer of the map's and the points'. The grid itself is unchanged."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(points) == 0:
        return grid
    ny, nx = grid.shape
    res = grid.resolution
    cx = grid.origin[0] + (np.arange(nx) + 0.5) * res
    cy = grid.origin[1] + (np.arange(ny) + 0.5) * res
    # only the window the points can reach (their clearance matters up to a few metres)
    reach = inflate + 1.0
    cols = np.flatnonzero((cx >= points[:, 0].min() - reach) & (cx <= points[:, 0].max() + reach))
    rows = np.flatnonzero((cy >= points[:, 1].min() - reach) & (cy <= points[:, 1].max() + reach))
    occupied = grid.occupied.copy()
    clearance = None if grid.clearance is None else grid.clearance.copy()
    if len(cols) == 0 or len(rows) == 0:
        return grid
    gx, gy = np.meshgrid(cx[cols], cy[rows])
    d = np.full(gx.shape, np.inf)
    for chunk in np.array_split(points, max(1, len(points) // 64)):
        d = np.minimum(d, np.min(np.hypot(gx[..., None] - chunk[:, 0], gy[..., None] - chunk[:, 1]),
                                 axis=-1))
    window = np.ix_(rows, cols)
    occupied[window] |= d < inflate
    if clearance is not None:
        clearance[window] = np.where(occupied[window], 0.0, np.minimum(clearance[window], d))
    return OccupancyGrid(occupied, grid.origin, grid.resolution, clearance)
