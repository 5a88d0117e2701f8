"""The occupancy grid of simulated scans marks the scenario's walls and leaves free space free."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.features.occupancy import occupancy_grid
from pipeline.sim import load_scenario
from pipeline.sim.geometry import Scene, cast_rays_numpy, point_clearance_numpy, unit_directions

ANGLES = np.radians(np.arange(360.0))


@pytest.fixture(scope="module")
def room_scans():
    scenario = load_scenario("uci_room")
    rng = np.random.default_rng(0)
    points = rng.uniform([0.5, 0.5], [4.8, 3.0], (400, 2))
    clear, _ = point_clearance_numpy(points, scenario.scene)
    points = points[clear > 0.4][:60]
    poses = np.column_stack([points, rng.uniform(-np.pi, np.pi, len(points))])
    directions = unit_directions(poses[:, 2:3] + ANGLES[None, :])
    ranges, _ = cast_rays_numpy(poses[:, None, :2], directions, scenario.scene, 8.0)
    return scenario, poses, ranges.astype(np.float32)


def test_cells_on_walls_are_occupied_and_free_space_is_free(room_scans):
    scenario, poses, ranges = room_scans
    grid = occupancy_grid(ranges, ANGLES, poses, cell=0.05)
    # points along the outer wall (the file's first outline: 6 segments); walls lie on cell
    # edges here, so a wall point counts as marked when its cell or a neighbour is occupied
    seg = scenario.scene.segments[:6]
    u = np.linspace(0.05, 0.95, 40)
    wall = (seg[:, None, :2] + u[None, :, None] * (seg[:, None, 2:] - seg[:, None, :2]))
    wall = wall.reshape(-1, 2)
    boxes = Scene.build(segments=scenario.scene.segments[6:],
                        segment_colours=scenario.scene.segment_colours[6:])
    behind_furniture = point_clearance_numpy(wall, boxes)[0] < 0.02  # the boxes touch the wall
    assert behind_furniture.mean() < 0.15
    rows, cols = grid.cell_of(wall[~behind_furniture])
    near = np.max([grid.log_odds[rows + i, cols + j] for i in (-1, 0, 1) for j in (-1, 0, 1)],
                  axis=0)
    assert (near > 0).mean() > 0.95
    # the far side of a wall was never seen: not occupied, and unknown
    rows, cols = grid.cell_of(np.array([[-0.2, 1.5], [2.5, 3.7]]))
    assert (grid.log_odds[rows, cols] == 0).all()
    # free space: cells 0.3 m or more from any surface, near the robots' positions
    probe = poses[:, :2] + np.array([0.2, 0.0])
    clear, _ = point_clearance_numpy(probe, scenario.scene)
    rows, cols = grid.cell_of(probe[clear > 0.3])
    assert (grid.log_odds[rows, cols] < 0).mean() > 0.95


def test_invalid_readings_and_unposed_scans_are_ignored(room_scans):
    _, poses, ranges = room_scans
    base = occupancy_grid(ranges[:5], ANGLES, poses[:5], cell=0.1)
    noisy = np.vstack([ranges[:5], np.full((1, 360), np.nan, np.float32)])
    unposed = np.vstack([poses[:5], [np.nan, np.nan, np.nan]])
    again = occupancy_grid(noisy, ANGLES, unposed, cell=0.1)
    np.testing.assert_array_equal(base.log_odds, again.log_odds)
    with pytest.raises(ValueError, match="ranges"):
        occupancy_grid(ranges[:, :10], ANGLES, poses)
