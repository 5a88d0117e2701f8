import numpy as np
import pytest

from pipeline.sim.follow_coupling import FollowEnvironment, FollowTask
from pipeline.sim.prey import RandomWheelPrey
from pipeline.sim.robot import FOOTBOT


def test_prey_wheels_change_every_40_steps_within_their_bounds():
    prey = RandomWheelPrey(5, np.random.default_rng(0), min_speed=0.05, max_speed=0.15)
    draws = np.array([prey.wheels().copy() for _ in range(120)])
    assert ((draws >= 0.05) & (draws <= 0.15)).all()
    changes = np.flatnonzero(np.any(np.diff(draws, axis=0) != 0, axis=(1, 2))) + 1
    assert changes.tolist() == [40, 80]
    with pytest.raises(ValueError, match="min_speed"):
        RandomWheelPrey(1, np.random.default_rng(0), min_speed=0.2, max_speed=0.15)


def test_predator_sees_its_preys_and_nobody_overlaps():
    env = FollowEnvironment("arena_thesis", 40, np.random.default_rng(3), FollowTask(n_preys=2),
                            noise=0.03)
    rng = np.random.default_rng(4)
    close, seen = np.inf, 0.0
    for _ in range(400):
        bits, pmax = env.sense()
        assert bits.shape == (40, 12) and bits.dtype == np.uint8
        seen += env.on_target().mean()
        env.act(rng.integers(0, 2, (40, 2), dtype=np.uint8))
        preys = env.prey_positions()
        gaps = np.hypot(*(preys - env.sim.poses[:, None, :2]).transpose(2, 0, 1))
        between = np.hypot(*(preys[:, 0] - preys[:, 1]).T)
        close = min(close, gaps.min(), between.min())
    assert close >= 2 * FOOTBOT.radius - 1e-9  # the discs block each other both ways
    assert 0.0 < seen / 400 < 1.0
    # The preys moved: they are robots with random wheel speeds of at least 5 cm/s.
    assert np.hypot(*(env.prey_sim.poses[:, :2] - env.prey_sim.poses[:, :2].mean(0)).T).max() > 0


def test_on_target_needs_a_detected_prey_at_the_minimum_distance():
    task = FollowTask(min_distance=0.5, rab_range=1.0)
    env = FollowEnvironment("arena_thesis", 3, np.random.default_rng(0), task, noise=0.0)
    env.sim.reset(start_poses=np.array([[0.5, 0.5, 0.0], [0.5, 0.5, 0.0], [0.5, 0.5, 0.0]]))
    env.prey_sim.reset(start_poses=np.array([[0.8, 0.5, 0.0], [1.2, 0.5, 0.0],
                                             [2.0, 0.5, 0.0]]))
    env._sync()
    bits, _ = env.sense()
    assert env.on_target().tolist() == [0.0, 1.0, 0.0]  # too close, on target, out of range
    assert bits[:, 6:].sum(axis=1).tolist() == [1, 1, 0]
    # The predator's IR ring sees the prey 0.3 m - 2 radii ahead of it.
    assert bits[0, :6].sum() == 0 and env.last_readings.max() == 0.0
    env.prey_sim.reset(start_poses=np.array([[0.62, 0.5, 0.0], [1.2, 0.5, 0.0],
                                             [2.0, 0.5, 0.0]]))
    env._sync()
    env.sense()
    assert env.last_readings[0].max() > 0.1

