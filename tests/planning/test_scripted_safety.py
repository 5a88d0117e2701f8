"""Issue 11's safety layer behind the wayfinder's hook: scans built beam by beam for the front
laser the wayfinding loop uses; the layer, the danger geometry and the wayfinder are real."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.planning.encounters import front_laser
from pipeline.planning.grid import rasterise
from pipeline.planning.scripted_safety import ScriptedSafety
from pipeline.planning.wayfinder import Wayfinder
from pipeline.sim.geometry import Scene, polyline_segments
from pipeline.sim.safety import SafetyPolicy
from pipeline.sim.scenario import Scenario

LASER = front_laser(noise_std=0.0)
ANGLES = np.asarray(LASER.beam_angles)


def scan(near_m: float | None, side: str = "left") -> np.ndarray:
    """Nothing within 3 m but, if ``near_m``, an obstacle at that range 10..30° to ``side``."""
    ranges = np.full(LASER.n_beams, 3.0)
    if near_m is not None:
        sign = 1.0 if side == "left" else -1.0
        ranges[(sign * ANGLES > np.radians(10)) & (sign * ANGLES < np.radians(30))] = near_m
    return ranges


def test_commands_pass_when_clear_and_slow_at_avoidance_needed():
    safety = ScriptedSafety(LASER, dt=0.1, policy=SafetyPolicy(slow_factor=0.5))
    commands = np.array([[0.3, 0.1], [0.3, 0.1]])
    out = safety(commands, np.stack([scan(None), scan(0.8)]))
    assert np.allclose(out[0], [0.3, 0.1])      # safe: unchanged
    assert np.allclose(out[1], [0.15, 0.05])    # avoidance needed ahead: both halved


def test_dangerous_stops_and_yields_then_turns_away_from_the_worse_side():
    safety = ScriptedSafety(LASER, dt=0.1, policy=SafetyPolicy(yield_s=0.3, turn_rate=0.8))
    ranges = np.stack([scan(0.3, "left"), scan(0.3, "right")])
    first = safety(np.array([[0.3, 0.0], [0.3, 0.0]]), ranges)
    assert np.allclose(first, 0.0)  # stop and yield
    for _ in range(4):
        out = safety(np.array([[0.3, 0.0], [0.3, 0.0]]), ranges)
    assert np.allclose(out[:, 0], 0.0)
    assert out[0, 1] < 0 < out[1, 1]  # away from the obstacle: right of a left one, and back
    assert list(safety.layer.engagements) == [1, 1]


def test_a_scan_of_the_wrong_width_is_an_error():
    safety = ScriptedSafety(LASER, dt=0.1)
    with pytest.raises(ValueError, match="beams"):
        safety(np.zeros((2, 2)), np.zeros((2, 10)))


def test_the_wayfinder_hook_filters_the_path_follower_and_resets_per_start():
    seg = polyline_segments([[0, 0], [8, 0], [8, 3], [0, 3]], True)
    grid = rasterise(Scenario("box", Scene.build(seg, [1] * len(seg))), 0.1, 0.2)
    safety = ScriptedSafety(LASER, dt=0.1, policy=SafetyPolicy(yield_s=10.0))
    wayfinder = Wayfinder(grid, np.array([[7.0, 1.5], [7.0, 1.5]]), None, None, safety=safety)
    poses = np.array([[1.0, 1.5, 0.0], [1.0, 1.5, 0.0]])
    wayfinder.start(poses)
    out = wayfinder(np.stack([scan(None), scan(0.3)]), poses)
    assert out[0, 0] > 0.2 and np.allclose(out[1], 0.0)  # robot 1 yields to its obstacle
    assert list(safety.layer.overridden) == [0, 1]
    wayfinder.start(poses)
    assert list(safety.layer.overridden) == [0, 0]
