"""Moving obstacles: scripted paths, seeded random walks, and robots meeting them."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.sim import BatchSim, SonarRing
from pipeline.sim.geometry import COLOUR_IDS, Scene
from pipeline.sim.kernels import cast_rays
from pipeline.sim.movers import PathMover, RandomWalker
from pipeline.sim.robot import DiffDrive
from pipeline.sim.scenario import Scenario

SQUARE = [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]]  # perimeter 6 m


def test_looping_path_positions():
    m = PathMover(SQUARE, speed=1.0, radius=0.2, loop=True)
    for t, expected in [(0.0, [0, 0]), (1.0, [1, 0]), (2.5, [2, 0.5]), (4.0, [1, 1]),
                        (5.5, [0, 0.5]), (6.0, [0, 0]), (7.0, [1, 0])]:
        np.testing.assert_allclose(m.position(t), expected, atol=1e-12)


def test_back_and_forth_path_positions_and_offset():
    m = PathMover([[0.0, 0.0], [3.0, 0.0]], speed=1.5, radius=0.2, loop=False, offset=0.75)
    for t, x in [(0.0, 0.75), (1.5, 3.0), (2.0, 2.25), (3.5, 0.0), (4.0, 0.75)]:
        np.testing.assert_allclose(m.position(t), [x, 0.0], atol=1e-12)


def walker_scenario(n_walkers: int = 2) -> Scenario:
    walkers = tuple(RandomWalker(start=(1.0 + k, 1.0), speed=0.8, bounds=(0.0, 0.0, 3.0, 2.0),
                                 radius=0.2, turn_std=1.5) for k in range(n_walkers))
    path = PathMover(SQUARE, speed=0.5, radius=0.2, colour="orange")
    return Scenario("walkers", Scene.build(), movers=(path, *walkers))


def mover_tracks(seed: int, n_robots: int = 3, steps: int = 200) -> np.ndarray:
    sim = BatchSim(walker_scenario(), n_robots, SonarRing(rays_per_cone=1),
                   rng=np.random.default_rng(seed), start_poses=np.tile([10.0, 10.0, 0.0],
                                                                        (n_robots, 1)))
    log = sim.run(lambda r: np.zeros((n_robots, 2)), steps, record_movers=True)
    return log


def test_moving_obstacles_follow_their_path_in_the_simulator():
    log = mover_tracks(0)
    path = walker_scenario().movers[0]
    expected = np.array([path.position(t) for t in log.t])
    for world in range(3):  # the scripted mover is the same in every world
        np.testing.assert_allclose(log.movers[:, world, 0], expected, atol=1e-12)


def test_random_walk_is_deterministic_for_a_seed_and_stays_in_bounds():
    a, b, c = mover_tracks(5), mover_tracks(5), mover_tracks(6)
    np.testing.assert_array_equal(a.movers, b.movers)
    assert np.abs(a.movers[:, :, 1:] - c.movers[:, :, 1:]).max() > 0.1
    walks = a.movers[:, :, 1:]
    assert walks[..., 0].min() >= 0.0 and walks[..., 0].max() <= 3.0
    assert walks[..., 1].min() >= 0.0 and walks[..., 1].max() <= 2.0
    # each world walks on its own; the walkers really move (0.8 m/s for 200 steps)
    assert np.abs(walks[:, 0] - walks[:, 1]).max() > 0.1
    step = np.hypot(*np.diff(walks[:, 0, 0], axis=0).T)
    np.testing.assert_allclose(step[step > 0.0889], 0.8 / 9, rtol=1e-9)  # reflections shorten


def test_a_person_walking_into_a_robot_makes_contact_and_the_robot_can_move_away():
    person = PathMover([[0.0, 0.0], [4.0, 0.0]], speed=1.0, radius=0.25, loop=False,
                       colour="orange")
    scenario = Scenario("person", Scene.build(), movers=(person,))
    robot = DiffDrive(radius=0.3, wheel_base=0.5)
    sim = BatchSim(scenario, 1, SonarRing(), rng=np.random.default_rng(0), dt=0.1, robot=robot,
                   start_poses=np.array([[1.5, 0.0, 0.0]]), colours=True)
    readings = sim.sense()[0]
    assert readings[0] == pytest.approx(1.5 - 0.25 - 0.29)  # S1 (behind) sees them coming
    assert sim.colours[0, 0] == COLOUR_IDS["orange"]
    for _ in range(10):  # standing still: the person walks into the robot
        sim.step(np.zeros((1, 2)))
    assert sim.contact[0] and sim.contact_events[0] == 1
    stuck = sim.poses.copy()
    sim.step(np.array([[-1.0, 0.0]]))  # backing into the person is refused
    np.testing.assert_array_equal(sim.poses, stuck)
    x0 = sim.poses[0, 0]
    sim.step(np.array([[1.0, 0.0]]))  # moving away from it is allowed
    assert sim.poses[0, 0] > x0


@pytest.mark.parametrize("engine", ["numba", "numpy"])
def test_robots_see_the_movers_of_their_own_world_only(engine):
    walker = RandomWalker(start=(1.5, 1.0), speed=0.8, bounds=(0.5, 0.0, 2.5, 2.0), radius=0.3,
                          turn_std=2.0)
    scenario = Scenario("one walker", Scene.build(), movers=(walker,))
    sonar = SonarRing(rays_per_cone=1)
    sim = BatchSim(scenario, 3, sonar, rng=np.random.default_rng(1), engine=engine,
                   start_poses=np.tile([-1.0, 1.0, 0.0], (3, 1)))
    for _ in range(60):
        sim.step(np.zeros((3, 2)))
    readings = sim.sense()
    origins, directions = sonar.rays()  # heading 0: body frame = world frame shifted
    for world in range(3):
        alone = Scene.build(circles=[[*sim.movers.positions[world, 0], 0.3]], circle_colours=[5])
        expected, _ = cast_rays(origins + [-1.0, 1.0], directions, alone, sonar.range_max)
        np.testing.assert_allclose(readings[world], sonar.readings(expected), atol=1e-12)
    assert len({tuple(r) for r in readings.round(6)}) == 3  # three different walks


def test_external_movers_stay_where_the_caller_puts_them():
    import dataclasses

    from pipeline.sim import BatchSim, IRRing, load_scenario
    from pipeline.sim.movers import ExternalMover

    base = load_scenario("arena_thesis")
    scenario = dataclasses.replace(base, movers=(ExternalMover(radius=0.1),))
    sim = BatchSim(scenario, 2, IRRing(), rng=np.random.default_rng(0), dt=0.1,
                   start_poses=np.array([[1.0, 0.5, 0.0], [3.0, 0.5, np.pi]]))
    ext = sim.movers.external
    sim.movers.positions[:, ext] = [[[1.6, 0.5]], [[0.5, 3.0]]]
    for _ in range(30):
        sim.step(np.array([[0.2, 0.0], [0.2, 0.0]]))
    np.testing.assert_allclose(sim.movers.positions[:, ext], [[[1.6, 0.5]], [[0.5, 3.0]]])
    # Robot 0 stopped at the disc (radius 0.29 + 0.1 from its centre); robot 1 drove on.
    assert 1.1 < sim.poses[0, 0] <= 1.6 - 0.39 + 1e-9 and sim.poses[1, 0] < 2.5
