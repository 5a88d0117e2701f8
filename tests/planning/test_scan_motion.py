"""Odometry-compensated scan differences: near zero for a static world seen from a moving,
turning robot; the walk of a moving obstacle; compiled and numpy versions agree."""

from __future__ import annotations

import numpy as np

from pipeline.features.scan_motion import (
    motion_features,
    nearest_is_mover,
    residuals,
    residuals_numpy,
)
from pipeline.sim.geometry import Scene, polyline_segments, unit_directions
from pipeline.sim.kernels import cast_rays

ANGLES = np.radians(np.arange(-90.0, 90.5, 1.0))


def scan(scene: Scene, pose: np.ndarray) -> np.ndarray:
    d = unit_directions(ANGLES + pose[2])
    r, _ = cast_rays(np.broadcast_to(pose[:2], d.shape), d, scene, 3.5)
    return r[None, :]


def world(person: tuple[float, float] | None) -> Scene:
    seg = np.vstack([polyline_segments([[-1, -1.5], [8, -1.5]], False),
                     polyline_segments([[-1, 1.5], [8, 1.5]], False)])
    circles = [[2.5, 0.3, 0.25]] + ([[*person, 0.25]] if person else [])
    return Scene.build(seg, [1, 1], circles, [0] * len(circles))


def test_static_world_residuals_vanish_after_odometry():
    p0, p1 = np.array([0.0, 0.0, 0.0]), np.array([0.1, 0.02, 0.15])
    r0, r1 = scan(world(None), p0), scan(world(None), p1)
    res = residuals(r1, r0, p1[None], p0[None], ANGLES)
    assert np.nanmedian(res) < 0.01 and np.nanpercentile(res, 95) < 0.03
    both = np.isfinite(r1) & np.isfinite(r0)
    raw = np.abs(r1[both] - r0[both])
    assert np.median(raw) > 5 * np.nanmedian(res)  # without compensation: large


def test_a_walking_person_shows_its_displacement():
    p0, p1 = np.array([0.0, 0.0, 0.0]), np.array([0.05, 0.0, 0.0])
    r0, r1 = scan(world((1.5, -0.6)), p0), scan(world((1.3, -0.6)), p1)
    f = motion_features(r1, p1[None], {1: (r0, p0[None])}, ANGLES)
    assert f["right_med1"][0] > 0.1 and f["right_moving_share1"][0] > 0.5
    assert f["left_med1"][0] < 0.03  # the static circle on the left
    assert np.isclose(f["right_nearest"][0], np.hypot(1.3 - 0.05, 0.6) - 0.25, atol=0.02)


def test_compiled_residuals_equal_numpy():
    rng = np.random.default_rng(0)
    r0 = rng.uniform(0.3, 3.0, (20, len(ANGLES)))
    r1 = r0 + rng.normal(0, 0.05, r0.shape)
    r1[:, 10] = np.inf
    p0 = rng.normal(0, 0.1, (20, 3))
    p1 = p0 + rng.normal(0, 0.05, (20, 3))
    assert np.allclose(residuals(r1, r0, p1, p0, ANGLES), residuals_numpy(r1, r0, p1, p0, ANGLES),
                       equal_nan=True)


def test_ground_truth_kind_by_colour():
    ranges = np.array([[np.inf, 2.0, 1.0, 1.1, 3.0]])
    colours = np.array([[-1, 1, 8, 1, 1]])
    angles = np.radians([-60.0, -30.0, 10.0, 20.0, 60.0])
    truth = nearest_is_mover(ranges, colours, angles, np.array([8]))
    assert truth["left"][0] and not truth["right"][0]
