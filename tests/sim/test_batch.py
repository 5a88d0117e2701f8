"""Batched stepping: a batch is N single runs; compiled and numpy engines agree on whole runs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.sim import BatchSim, RunLog, SonarRing, lds_360, load_scenario
from pipeline.sim.robot import DiffDrive

NOISY = DiffDrive(radius=0.29, wheel_base=0.45, noise_v=0.05, noise_omega=0.05)


def follower(readings: np.ndarray) -> np.ndarray:
    """A crude left-wall follower on the 24-sonar ring (row-wise, so robots are independent)."""
    s = readings[:, :24]
    front, left, front_left = s[:, 10:15].min(1), s[:, 17:20].min(1), s[:, 15:17].min(1)
    v = np.full(len(s), 0.25)
    w = np.clip(1.5 * (left - 0.6), -0.8, 0.8)
    w = np.where(front_left < 0.55, -0.6, w)
    lost = left > 1.3
    v, w = np.where(lost, 0.15, v), np.where(lost, 0.6, w)
    ahead = front < 0.75
    return np.column_stack([np.where(ahead, 0.05, v), np.where(ahead, -0.9, w)])


def second_room_anywhere():
    """second_room with start regions round the room (its own, at its route's beginning, hold
    too few robots for a shared world of five)."""
    scenario = load_scenario("second_room")
    regions = np.array([[0.8, 0.8, 1.1, 2.6], [4.0, 0.8, 6.0, 1.0], [6.0, 1.1, 6.2, 2.2]])
    return dataclasses.replace(scenario, start=dataclasses.replace(scenario.start,
                                                                   regions=regions))


def run(n, rng, steps=300, **kwargs) -> RunLog:
    """A noisy run of ``n`` robots following walls among second_room's walking people."""
    sim = BatchSim(second_room_anywhere(), n, SonarRing(noise_std=0.02), rng=rng, robot=NOISY,
                   **kwargs)
    return sim.run(follower, steps, record_readings=True, record_movers=True)


@pytest.mark.parametrize(("n", "parallel"), [(4, False), (20, True)])
def test_batch_of_independent_worlds_equals_single_runs(n, parallel):
    batch = run(n, np.random.default_rng(11), parallel=parallel)
    for i in (0, n - 1):
        world_rng = np.random.default_rng(11).spawn(n)[i]
        single = run(1, [world_rng])
        np.testing.assert_array_equal(single.poses[:, 0], batch.poses[:, i])
        np.testing.assert_array_equal(single.readings[:, 0], batch.readings[:, i])
        np.testing.assert_array_equal(single.movers[:, 0], batch.movers[:, i])
        assert single.contact_steps[0] == batch.contact_steps[i]
    assert len({tuple(p) for p in batch.poses[0]}) == n  # random starts differ per world
    assert batch.contact_steps.sum() > 0  # the walking people do run into robots


@pytest.mark.parametrize(("shared", "collision"),
                         [(False, "stop"), (False, "slide"), (True, "stop"), (True, "slide")])
def test_compiled_and_numpy_engines_agree_on_whole_runs(shared, collision):
    logs = [run(5, np.random.default_rng(3), steps=150, shared_world=shared, collision=collision,
                engine=engine) for engine in ("numba", "numpy")]
    np.testing.assert_allclose(logs[0].poses, logs[1].poses, rtol=0, atol=1e-12)
    np.testing.assert_allclose(logs[0].readings, logs[1].readings, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(logs[0].contact, logs[1].contact)
    np.testing.assert_array_equal(logs[0].contact_events, logs[1].contact_events)


def test_parallel_and_serial_kernels_agree():
    sims = [BatchSim("arena_clutter", 40, lds_360(), rng=np.random.default_rng(2),
                     parallel=parallel) for parallel in (True, False)]
    rng = np.random.default_rng(0)
    for _ in range(50):
        readings = [sim.sense() for sim in sims]
        np.testing.assert_array_equal(readings[0], readings[1])
        commands = np.column_stack([rng.uniform(0, 0.5, 40), rng.uniform(-1, 1, 40)])
        for sim in sims:
            sim.step(commands)
    np.testing.assert_array_equal(sims[0].poses, sims[1].poses)
    np.testing.assert_array_equal(sims[0].contact_steps, sims[1].contact_steps)


def test_run_log_rows_and_metadata():
    sim = BatchSim("uci_room", 3, SonarRing(), rng=np.random.default_rng(0), colours=True,
                   light=True)
    start = sim.poses.copy()
    log = sim.run(follower, 50, record_readings=True)
    assert log.t.shape == (50,) and log.poses.shape == (50, 3, 3)
    assert log.commands.shape == (50, 3, 2) and log.contact.shape == (50, 3)
    assert log.readings.shape == (50, 3, 24 + 24 + 1) and log.movers is None
    np.testing.assert_allclose(log.t, np.arange(50) / 9)
    np.testing.assert_array_equal(log.poses[0], start)
    np.testing.assert_array_equal(log.commands[0], follower(log.readings[0]))
    np.testing.assert_array_equal(log.final_poses, sim.poses)
    assert log.scan.n_beams == 24 and log.scenario == "uci_room" and log.dt == 1 / 9
    assert np.all(log.readings[..., -1] == 0.0)  # uci_room has no lights
    quiet = sim.run(follower, 10, record=False)
    assert quiet.poses.shape == (0, 3, 3) and sim.time == pytest.approx(60 / 9)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="'bounce'"):
        BatchSim("arena_box", 1, SonarRing(), rng=np.random.default_rng(0), collision="bounce")
    sim = BatchSim("arena_box", 2, SonarRing(), rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"\(2, 2\)"):
        sim.step(np.zeros((3, 2)))
    with pytest.raises(TypeError, match="2 Generators"):
        BatchSim("arena_box", 2, SonarRing(), rng=[np.random.default_rng(0)])
