"""The safety layer: the labeller's geometry per side, and the override per danger state."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.features.danger import (
    AVOIDANCE_NEEDED,
    DANGEROUS,
    SAFE,
    TERMINAL,
    danger_labels,
)
from pipeline.sim import BatchSim, Scenario, Scene, SonarRing, hokuyo_240
from pipeline.sim.geometry import polyline_segments
from pipeline.sim.safety import SafetyLayer, SafetyPolicy, ScanDanger, safety_override


def test_scan_danger_matches_the_labeller_on_random_scans():
    laser = hokuyo_240()
    rng = np.random.default_rng(3)
    ranges = rng.uniform(0.0, 4.5, (40, laser.n_beams))
    ranges[rng.random(ranges.shape) < 0.05] = np.inf
    ranges[rng.random(ranges.shape) < 0.02] = -np.inf
    ranges[rng.random(ranges.shape) < 0.02] = np.nan
    left, right, _, _ = ScanDanger(laser.angle_min, laser.angle_increment, laser.n_beams,
                                   laser.range_min, laser.range_max).sides(ranges)
    labels = danger_labels(ranges, laser.angle_min, laser.angle_increment, laser.range_min,
                           laser.range_max)
    np.testing.assert_array_equal(left, labels["left_state"].to_numpy())
    np.testing.assert_array_equal(right, labels["right_state"].to_numpy())


def test_override_per_state():
    commands = np.array([[0.3, 0.2]] * 4)
    left = np.array([SAFE, AVOIDANCE_NEEDED, DANGEROUS, SAFE])
    right = np.array([SAFE, SAFE, SAFE, TERMINAL])
    near = np.ones(4)
    policy = SafetyPolicy(slow_factor=0.5, turn_rate=0.8, reverse_speed=0.05)
    out = safety_override(commands, left, right, near, near, policy)
    np.testing.assert_allclose(out[0], [0.3, 0.2])  # safe: untouched
    np.testing.assert_allclose(out[1], [0.15, 0.1])  # slowed along the same arc
    np.testing.assert_allclose(out[2], [0.0, -0.8])  # danger on the left: stop, turn right
    np.testing.assert_allclose(out[3], [-0.05, 0.8])  # terminal on the right: back, turn left


def test_tie_turns_towards_the_farther_side():
    out = safety_override(np.array([[0.3, 0.0]]), np.array([DANGEROUS]), np.array([DANGEROUS]),
                          np.array([0.4]), np.array([0.3]))
    assert out[0, 1] > 0  # the right is nearer: turn left


def test_policy_rejects_bad_values():
    with pytest.raises(ValueError, match="slow_factor"):
        SafetyPolicy(slow_factor=1.5)


def _corridor_with_wall_ahead() -> Scenario:
    walls = np.vstack([polyline_segments(np.array([[0, 0], [4, 0], [4, 2], [0, 2]], float),
                                         True)])
    return Scenario("box", Scene.build(walls, [1] * len(walls)))


def test_layer_stops_a_robot_driving_at_a_wall_and_hands_back():
    laser = hokuyo_240(mount_x=0.2)
    sim = BatchSim(_corridor_with_wall_ahead(), 2, SonarRing(), rng=np.random.default_rng(0),
                   laser=laser, start_poses=np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0]]))
    assert sim.n_outputs == 24 + laser.n_beams

    def straight(readings):
        assert readings.shape[1] == 24  # the wrapped controller sees only its own sensor
        return np.tile([0.3, 0.0], (len(readings), 1))

    layer = SafetyLayer(straight, laser, 24, sim.dt)
    log = sim.run(layer, 200)
    assert log.contact_events.sum() == 0  # without the layer it drives into the far wall
    assert layer.engagements.min() >= 1 and layer.overridden.min() > 0
    # Turned away from the wall, it drives on: control was handed back.
    assert (layer.overridden < layer.steps).all()
    bare = BatchSim(_corridor_with_wall_ahead(), 1, SonarRing(), rng=np.random.default_rng(0),
                    start_poses=np.array([[1.0, 1.0, 0.0]])).run(straight, 200)
    assert bare.contact_events[0] >= 1


def test_a_laser_beside_the_ring_leaves_the_ring_and_the_run_unchanged():
    def drive(readings):
        s = readings[:, :24]
        return np.column_stack([np.full(len(s), 0.25), np.clip(s[:, 18] - 0.8, -0.5, 0.5)])

    scenario = _corridor_with_wall_ahead()
    starts = np.array([[1.0, 1.0, 0.3], [2.0, 0.8, 2.0]])
    ring = SonarRing(noise_std=0.02)
    alone = BatchSim(scenario, 2, ring, rng=np.random.default_rng(5), start_poses=starts)
    laser = hokuyo_240(noise_std=0.01)
    both = BatchSim(scenario, 2, ring, rng=np.random.default_rng(5), start_poses=starts,
                    laser=laser)
    a = alone.run(drive, 60, record_readings=True)
    b = both.run(drive, 60, record_readings=True)
    np.testing.assert_array_equal(a.readings, b.readings[..., :24])
    np.testing.assert_array_equal(a.poses, b.poses)
    assert np.isfinite(b.readings[..., 24:]).any()
