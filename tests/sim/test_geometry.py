"""Ray casting and clearance against hand-computed geometry; compiled kernel = numpy reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.sim.geometry import (
    COLOUR_IDS,
    NO_HIT,
    Scene,
    box_corners,
    cast_rays_numpy,
    inside_polygon,
    point_clearance_numpy,
    polyline_segments,
    unit_directions,
)
from pipeline.sim.kernels import cast_rays, point_clearance

RED, GREEN, WHITE = COLOUR_IDS["red"], COLOUR_IDS["green"], COLOUR_IDS["white"]
ENGINES = [cast_rays, cast_rays_numpy]


def wall_x(x: float, colour: int = WHITE) -> Scene:
    """A long vertical wall at x."""
    return Scene.build([[x, -100.0, x, 100.0]], [colour])


@pytest.mark.parametrize("cast", ENGINES)
def test_wall_at_known_distance_and_angle(cast):
    scene = wall_x(2.0)
    angles = np.radians([0.0, 30.0, -60.0, 88.0])
    dist, colour = cast(np.zeros((4, 2)), unit_directions(angles), scene, 1000.0)
    np.testing.assert_allclose(dist, 2.0 / np.cos(angles), rtol=1e-12)
    assert np.all(colour == WHITE)


@pytest.mark.parametrize("cast", ENGINES)
def test_rays_pointing_away_or_beyond_range_miss(cast):
    scene = wall_x(2.0)
    dist, colour = cast(np.zeros((3, 2)), unit_directions(np.radians([180.0, 90.0, 0.0])),
                        scene, 1.5)
    assert np.all(np.isinf(dist)) and np.all(colour == NO_HIT)
    # max range is inclusive
    dist, _ = cast(np.zeros((1, 2)), unit_directions(np.array([0.0])), scene, 2.0)
    assert dist[0] == 2.0


@pytest.mark.parametrize("cast", ENGINES)
def test_parallel_ray_sees_through_a_wall_along_it(cast):
    scene = Scene.build([[1.0, 0.0, 3.0, 0.0]], [WHITE])  # along the x axis
    dist, _ = cast(np.array([[0.0, 0.0], [0.0, 1e-3]]), unit_directions(np.zeros(2)), scene, 10.)
    assert np.all(np.isinf(dist))


@pytest.mark.parametrize("cast", ENGINES)
def test_circle_front_tangent_and_from_inside(cast):
    scene = Scene.build(circles=[[3.0, 0.0, 1.0]], circle_colours=[RED])
    origins = np.array([[0.0, 0.0], [0.0, 0.0], [3.0, 0.5], [0.0, 0.0]])
    dirs = unit_directions(np.array([0.0, math.asin(1.0 / 3.0) - 1e-9, 1.0, math.pi]))
    dist, colour = cast(origins, dirs, scene, 10.0)
    assert dist[0] == pytest.approx(2.0, abs=1e-12)
    assert dist[1] == pytest.approx(math.sqrt(8.0), abs=1e-3)  # grazing: near the tangent point
    assert dist[2] == 0.0 and colour[2] == RED  # inside the circle
    assert np.isinf(dist[3]) and colour[3] == NO_HIT  # circle behind the ray


@pytest.mark.parametrize("cast", ENGINES)
def test_corner_of_two_walls_nearest_wins(cast):
    # a concave corner at (2, 1): a red wall x = 2 and a green wall y = 1
    scene = Scene.build([[2.0, -5.0, 2.0, 1.0], [-5.0, 1.0, 2.0, 1.0]], [RED, GREEN])
    angles = np.array([0.0, math.atan2(1.0, 2.0), math.pi / 2, math.radians(10.0)])
    dist, colour = cast(np.zeros((4, 2)), unit_directions(angles), scene, 10.0)
    np.testing.assert_allclose(dist, [2.0, math.sqrt(5.0), 1.0, 2.0 / math.cos(angles[3])],
                               rtol=1e-12)
    assert colour[0] == RED and colour[2] == GREEN and colour[3] == RED


@pytest.mark.parametrize("cast", ENGINES)
def test_box_outline_seen_from_outside(cast):
    segs = polyline_segments(box_corners((5.0, 0.0), (2.0, 1.0), 0.0), closed=True)
    scene = Scene.build(segs, [GREEN] * len(segs))
    dist, colour = cast(np.zeros((2, 2)), unit_directions(np.array([0.0, 0.5])), scene, 10.0)
    assert dist[0] == pytest.approx(4.0, abs=1e-12) and colour[0] == GREEN
    assert np.isinf(dist[1])


def random_scene(rng: np.random.Generator, n_segments: int, n_circles: int) -> Scene:
    a = rng.uniform(-5, 5, (n_segments, 2))
    segs = np.hstack([a, a + rng.normal(0, 1.5, (n_segments, 2))])
    circles = np.column_stack([rng.uniform(-5, 5, (n_circles, 2)),
                               rng.uniform(0.05, 0.8, n_circles)])
    return Scene.build(segs, rng.integers(0, 10, n_segments), circles,
                       rng.integers(0, 10, n_circles))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kernel_equals_numpy_reference_on_random_scenes(seed):
    rng = np.random.default_rng(seed)
    scene = random_scene(rng, 40, 15)
    origins = rng.uniform(-6, 6, (5000, 2))
    dirs = unit_directions(rng.uniform(-np.pi, np.pi, 5000))
    d_k, c_k = cast_rays(origins, dirs, scene, 6.0)
    d_n, c_n = cast_rays_numpy(origins, dirs, scene, 6.0)
    assert np.array_equal(np.isinf(d_k), np.isinf(d_n))
    finite = np.isfinite(d_k)
    assert finite.mean() > 0.5  # the scene is busy enough to test hits
    np.testing.assert_allclose(d_k[finite], d_n[finite], rtol=0, atol=1e-12)
    assert np.array_equal(c_k, c_n)

    points = rng.uniform(-6, 6, (2000, 2))
    (dist_k, n_k), (dist_n, n_n) = point_clearance(points, scene), point_clearance_numpy(
        points, scene)
    np.testing.assert_allclose(dist_k, dist_n, rtol=0, atol=1e-12)
    np.testing.assert_allclose(n_k, n_n, rtol=0, atol=1e-12)


@pytest.mark.parametrize("clearance", [point_clearance, point_clearance_numpy])
def test_point_clearance_and_normal(clearance):
    scene = Scene.build([[0.0, 0.0, 4.0, 0.0]], [WHITE], [[10.0, 0.0, 1.0]], [RED])
    points = np.array([[2.0, 0.5], [-3.0, 4.0], [10.0, 0.5], [12.0, 0.0]])
    dist, normal = clearance(points, scene)
    np.testing.assert_allclose(dist, [0.5, 5.0, -0.5, 1.0], atol=1e-12)
    np.testing.assert_allclose(normal[0], [0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(normal[1], [-0.6, 0.8], atol=1e-12)  # from the end point (0, 0)
    np.testing.assert_allclose(normal[3], [1.0, 0.0], atol=1e-12)


def test_inside_polygon_even_odd():
    square = box_corners((0.0, 0.0), (2.0, 2.0), 0.3)
    inside = inside_polygon(np.array([[0.0, 0.0], [0.9, 0.0], [1.5, 1.5], [5.0, 0.0]]), square)
    assert inside.tolist() == [True, True, False, False]
