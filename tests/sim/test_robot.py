"""Differential-drive kinematics and the collision rules, with both engines."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.sim import BatchSim, SonarRing
from pipeline.sim.geometry import Scene
from pipeline.sim.kernels import point_clearance
from pipeline.sim.robot import DiffDrive, integrate_arc, twist_to_wheels, wheels_to_twist
from pipeline.sim.scenario import Scenario

ENGINES = ["numba", "numpy"]
EMPTY = Scenario("empty", Scene.build())
ROBOT = DiffDrive(radius=0.3, wheel_base=0.5, v_max=2.0, omega_max=4.0)


def make_sim(pose, scenario=EMPTY, n=1, engine="numba", robot=ROBOT, dt=0.1, **kwargs):
    poses = np.tile(np.asarray(pose, dtype=float), (n, 1)) if np.ndim(pose) == 1 else pose
    return BatchSim(scenario, n, SonarRing(rays_per_cone=1), rng=np.random.default_rng(0),
                    dt=dt, robot=robot, engine=engine, start_poses=poses, **kwargs)


def drive(sim, command, steps):
    track = []
    for _ in range(steps):
        sim.step(np.tile(command, (sim.n_robots, 1)))
        track.append(sim.poses.copy())
    return np.array(track)


@pytest.mark.parametrize("engine", ENGINES)
def test_straight_line_and_pure_rotation(engine):
    sim = make_sim((1.0, 2.0, math.pi / 6), engine=engine)
    drive(sim, [0.5, 0.0], 10)
    np.testing.assert_allclose(sim.poses[0], [1.0 + 0.5 * math.cos(math.pi / 6),
                                              2.0 + 0.5 * math.sin(math.pi / 6), math.pi / 6],
                               atol=1e-12)
    sim = make_sim((1.0, 2.0, 0.0), engine=engine)
    track = drive(sim, [0.0, 1.0], 40)  # 4 rad: wraps past π
    np.testing.assert_allclose(track[:, 0, :2], np.tile([1.0, 2.0], (40, 1)), atol=1e-15)
    assert track[-1, 0, 2] == pytest.approx(4.0 - 2 * math.pi)
    assert np.all(np.abs(track[:, 0, 2]) <= math.pi)


@pytest.mark.parametrize("engine", ENGINES)
def test_circle_of_radius_v_over_omega_closes_after_one_period(engine):
    v, w = 0.3, 0.6
    period = 2 * math.pi / w
    sim = make_sim((0.0, 0.0, 0.0), engine=engine, dt=period / 37)  # coarse steps on purpose
    track = drive(sim, [v, w], 37)
    centre = np.array([0.0, v / w])
    np.testing.assert_allclose(np.hypot(*(track[:, 0, :2] - centre).T), v / w, atol=1e-12)
    np.testing.assert_allclose(track[-1, 0], [0.0, 0.0, 0.0], atol=1e-12)


def test_euler_would_not_close_but_the_arc_does():
    pose = np.zeros((1, 3))
    for _ in range(8):
        pose = integrate_arc(pose, np.array([[1.0, math.pi / 4]]), 1.0)
    np.testing.assert_allclose(pose, np.zeros((1, 3)), atol=1e-12)  # an octagon's 8 chords


def test_wheel_speeds_and_limits():
    twist = wheels_to_twist(np.array([[0.2, 0.4]]), 0.5)
    np.testing.assert_allclose(twist, [[0.3, 0.4]])
    np.testing.assert_allclose(twist_to_wheels(twist, 0.5), [[0.2, 0.4]])
    a, b = make_sim((0.0, 0.0, 0.0)), make_sim((0.0, 0.0, 0.0))
    a.step_wheels(np.array([[0.2, 0.4]]))
    b.step(np.array([[0.3, 0.4]]))
    np.testing.assert_allclose(a.poses, b.poses, atol=1e-15)
    c = make_sim((0.0, 0.0, 0.0))
    c.step(np.array([[50.0, -50.0]]))  # clipped to v_max 2, omega_max 4
    d = make_sim((0.0, 0.0, 0.0))
    d.step(np.array([[2.0, -4.0]]))
    np.testing.assert_array_equal(c.poses, d.poses)


def test_actuator_noise_is_multiplicative_and_seeded():
    noisy = DiffDrive(radius=0.3, wheel_base=0.5, noise_v=0.1, noise_omega=0.1)
    runs = [drive(make_sim((0.0, 0.0, 0.0), robot=noisy), [0.5, 0.2], 50) for _ in range(2)]
    np.testing.assert_array_equal(runs[0], runs[1])
    clean = drive(make_sim((0.0, 0.0, 0.0)), [0.5, 0.2], 50)
    assert np.abs(runs[0] - clean).max() > 1e-3
    still = drive(make_sim((0.0, 0.0, 0.0), robot=noisy), [0.0, 0.0], 5)
    assert np.all(still == 0.0)  # multiplicative: no command, no motion


WALL = Scenario("wall", Scene.build([[2.0, -10.0, 2.0, 10.0]], [1]))


@pytest.mark.parametrize("engine", ENGINES)
def test_stop_mode_rejects_steps_into_the_wall_one_event_many_steps(engine):
    sim = make_sim((0.0, 0.0, 0.0), WALL, engine=engine)
    log = sim.run(lambda r: np.array([[0.5, 0.0]]), 100)
    x = log.poses[:, 0, 0]
    assert x.max() <= 2.0 - 0.3 and x[-1] > 2.0 - 0.3 - 0.05  # stops within one step
    assert np.all(point_clearance(log.poses[:, 0, :2], WALL.scene)[0] >= 0.3)
    assert sim.contact_events[0] == 1
    first = int(np.argmax(log.contact[:, 0]))
    assert first > 0 and log.contact[first:, 0].all() and sim.contact_steps[0] == 101 - first
    # back off: contact ends; drive in again: a second event
    drive(sim, [-0.5, 0.0], 5)
    assert not sim.contact[0]
    drive(sim, [0.5, 0.0], 10)
    assert sim.contact_events[0] == 2


@pytest.mark.parametrize("engine", ENGINES)
def test_slide_mode_moves_along_the_wall_stop_mode_does_not(engine):
    heading = math.radians(45.0)
    stop = make_sim((1.5, 0.0, heading), WALL, engine=engine)
    slide = make_sim((1.5, 0.0, heading), WALL, engine=engine, collision="slide")
    drive(stop, [0.5, 0.0], 30)
    track = drive(slide, [0.5, 0.0], 30)
    assert stop.poses[0, 1] < 0.4  # stuck where it touched
    assert slide.poses[0, 1] > 1.0 and track[:, 0, 0].max() <= 2.0 - 0.3
    assert slide.contact_events[0] == 1 and slide.contact_steps[0] > 20
    # slid at the tangential speed v·sin 45°
    dy = np.diff(track[-10:, 0, 1])
    np.testing.assert_allclose(dy, 0.05 * math.sin(heading), rtol=1e-9)


@pytest.mark.parametrize("engine", ENGINES)
def test_shared_world_robots_collide_with_each_other(engine):
    poses = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, math.pi]])
    sim = make_sim(poses, n=2, engine=engine, shared_world=True)
    track = drive(sim, [0.5, 0.0], 40)
    gaps = np.hypot(*(track[:, 0, :2] - track[:, 1, :2]).T)
    assert gaps.min() >= 0.6 and gaps[-1] < 0.7
    assert np.all(sim.contact_events == 1)
    # in separate worlds they pass through each other's place
    apart = make_sim(poses, n=2, engine=engine)
    drive(apart, [0.5, 0.0], 40)
    assert apart.poses[0, 0] == pytest.approx(2.0) and not apart.contact.any()


@pytest.mark.parametrize("engine", ENGINES)
def test_friction_brakes_the_slide_by_mu_times_the_push(engine):
    # 45° into the wall: the step's normal and tangential parts are equal, v·dt·sin 45° each.
    heading = math.radians(45.0)
    part = 0.05 * math.sin(heading)
    for mu, expected in ((0.25, part * (1 - 0.25)), (0.8, part * (1 - 0.8)), (1.5, 0.0)):
        sim = make_sim((1.5, 0.0, heading), WALL, engine=engine, collision="slide",
                       friction=mu)
        track = drive(sim, [0.5, 0.0], 30)
        dy = np.diff(track[-10:, 0, 1])
        np.testing.assert_allclose(dy, expected, rtol=1e-9, atol=1e-12)
        assert track[:, 0, 0].max() <= 2.0 - 0.3
    with pytest.raises(ValueError, match="friction"):
        make_sim((1.5, 0.0, heading), WALL, collision="slide", friction=-0.1)
