import numpy as np
import pytest

from pipeline.sim import Scene, load_scenario
from pipeline.sim.range_bearing import RangeBearing

EMPTY = Scene.build()


def test_sector_is_ceil_of_bearing_plus_180_over_60():
    rab = RangeBearing()
    # Bearings lie in (-180°, 180°]: -180° is 180°, sector 6.
    degrees = np.array([-180.0, -179.0, -121.0, -119.0, -1.0, 0.5, 1.0, 59.0, 61.0, 179.0,
                        180.0, 540.0])
    expected = [6, 1, 1, 2, 3, 4, 4, 4, 5, 6, 6, 6]
    assert rab.sectors(np.radians(degrees)).tolist() == expected


def test_bearing_is_relative_to_the_heading_and_range_is_one_metre():
    rab = RangeBearing()
    # Robot at the origin facing +y; targets ahead (0°), to its right (-90°), behind-left,
    # and one just out of range.
    poses = np.array([[0.0, 0.0, np.pi / 2]] * 4)
    targets = np.array([[[0.0, 0.9]], [[0.5, 0.0]], [[-0.3, -0.3]], [[0.0, 1.01]]])
    bits, distance = rab.read(poses, targets, EMPTY)
    assert bits.tolist() == [[0, 0, 1, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0, 0, 0, 0, 0, 1],
                             [0, 0, 0, 0, 0, 0]]
    np.testing.assert_allclose(distance[:3], [0.9, 0.5, np.hypot(0.3, 0.3)])
    assert distance[3] == np.inf


def test_walls_block_the_line_of_sight_and_two_preys_set_two_sectors():
    wall = Scene.build(segments=[[0.5, -1.0, 0.5, 1.0]], segment_colours=[0])
    rab = RangeBearing()
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    behind_wall = np.array([[[0.8, 0.0], [-0.4, 0.0]], [[0.3, 0.1], [-0.4, 0.0]]])
    bits, distance = rab.read(poses, behind_wall, wall)
    # Robot 0 only sees the prey behind it (sector 1 or 6: bearing ±180° -> sector 6).
    assert bits[0].tolist() == [0, 0, 0, 0, 0, 1] and distance[0] == pytest.approx(0.4)
    assert bits[1].sum() == 2 and distance[1] == pytest.approx(np.hypot(0.3, 0.1))
    # The thesis arena's central box hides robots on opposite sides of it.
    scene = load_scenario("arena_thesis").scene
    bits, _ = rab.read(np.array([[1.1, 2.0, 0.0]]), np.array([[[2.9, 2.0]]]), scene)
    assert bits.sum() == 0


def test_bad_shapes_and_ranges_are_rejected():
    with pytest.raises(ValueError, match="range_max"):
        RangeBearing(range_max=0.0)
    with pytest.raises(ValueError, match="poses must have shape"):
        RangeBearing().read(np.zeros((2, 3)), np.zeros((3, 1, 2)), EMPTY)
