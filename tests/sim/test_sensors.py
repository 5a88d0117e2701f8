"""Sonar ring numbering and cones, laser presets and invalid readings, ARGoS IR values, light."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.sim import BatchSim, IRRing, Laser, SonarRing, hokuyo_240, lds_360
from pipeline.sim.geometry import COLOUR_IDS, NO_HIT, Scene
from pipeline.sim.robot import FOOTBOT
from pipeline.sim.scenario import Scenario
from pipeline.sim.sensors import light_intensity


def sense_once(scene: Scene, sensor, pose, robot=None, **kwargs) -> np.ndarray:
    extra = {"robot": robot} if robot is not None else {}
    sim = BatchSim(Scenario("test", scene), 1, sensor, rng=np.random.default_rng(0),
                   start_poses=np.array([pose]), **extra, **kwargs)
    return sim.sense()[0], sim


def wall_facing(direction: float, distance: float, colour: str = "white") -> Scene:
    """A long wall perpendicular to ``direction`` (rad) at ``distance`` from the origin."""
    c, s = math.cos(direction), math.sin(direction)
    centre, along = np.array([c, s]) * distance, np.array([-s, c]) * 50.0
    return Scene.build([np.concatenate([centre - along, centre + along])],
                       [COLOUR_IDS[colour]])


@pytest.mark.parametrize(("side_deg", "sensor_number"),
                         [(0.0, 13), (90.0, 19), (-90.0, 7), (180.0, 1), (45.0, 16)])
def test_sonar_numbering_sees_each_side(side_deg, sensor_number):
    heading = 0.7  # any heading: the numbering is relative to it
    scene = wall_facing(heading + math.radians(side_deg), 1.5)
    readings, _ = sense_once(scene, SonarRing(), (0.0, 0.0, heading))
    assert int(np.argmin(readings)) + 1 == sensor_number
    assert readings.min() == pytest.approx(1.5 - 0.29, abs=1e-9)  # measured from the ring


def test_sonar_angles_and_scan_geometry():
    ring = SonarRing()
    angles = np.degrees(ring.beam_angles)
    np.testing.assert_allclose(angles, (np.arange(1, 25) - 13) * 15.0, atol=1e-12)
    scan = ring.scan
    assert scan.n_beams == 24 and scan.origin_radius == 0.29 and scan.range_max == 5.0
    assert scan.angle_min == pytest.approx(-math.pi)
    assert scan.angle_increment == pytest.approx(math.radians(15.0))
    assert scan.angle_max == pytest.approx(math.radians(165.0))


def test_sonar_cone_takes_the_minimum_over_its_rays():
    # a thin pole 5° off S13's axis: only an off-axis ray of the cone meets it
    bearing, dist = math.radians(5.0), 1.0
    origin = np.array([0.29, 0.0])
    pole = origin + dist * np.array([math.cos(bearing), math.sin(bearing)])
    scene = Scene.build(circles=[[pole[0], pole[1], 0.02]], circle_colours=[0])
    cone, _ = sense_once(scene, SonarRing(rays_per_cone=3), (0.0, 0.0, 0.0))
    one_ray, _ = sense_once(scene, SonarRing(rays_per_cone=1), (0.0, 0.0, 0.0))
    assert cone[12] == pytest.approx(dist - 0.02, abs=1e-9)
    assert one_ray[12] == 5.0


def test_sonar_no_echo_reads_range_max_and_noise_only_on_echoes():
    scene = wall_facing(0.0, 2.0)
    clean, _ = sense_once(scene, SonarRing(), (0.0, 0.0, 0.0))
    assert clean[0] == 5.0 and clean[6] == 5.0  # behind and right: nothing within 5 m
    noisy, _ = sense_once(scene, SonarRing(noise_std=0.05), (0.0, 0.0, 0.0))
    echo = clean < 5.0
    assert np.all(noisy[~echo] == 5.0)
    assert np.all(noisy[echo] != clean[echo]) and np.abs(noisy - clean).max() < 0.3
    again, _ = sense_once(scene, SonarRing(noise_std=0.05), (0.0, 0.0, 0.0))
    assert np.array_equal(noisy, again)  # same seed, same noise


def test_sonar_dropout_loses_echoes_at_the_given_rate():
    room = Scene.build([[-2.0, -2.0, 2.0, -2.0], [2.0, -2.0, 2.0, 2.0], [2.0, 2.0, -2.0, 2.0],
                        [-2.0, 2.0, -2.0, -2.0]], [1, 1, 1, 1])  # every sonar has an echo
    sim = BatchSim(Scenario("box", room), 50, SonarRing(dropout=0.15),
                   rng=np.random.default_rng(3), start_poses=np.zeros((50, 3)))
    readings = np.array([sim.sense() for _ in range(20)])
    lost = readings == 5.0
    assert abs(lost.mean() - 0.15) < 0.02
    assert np.all(readings[~lost] < 2.9)
    with pytest.raises(ValueError, match="dropout"):
        SonarRing(dropout=1.5)


def test_hit_colours_are_reported_per_beam():
    scene = Scene.build([[2.0, -1.0, 2.0, 1.0], [-1.0, 2.0, 1.0, 2.0]],
                        [COLOUR_IDS["red"], COLOUR_IDS["green"]])
    readings, sim = sense_once(scene, SonarRing(), (0.0, 0.0, 0.0), colours=True)
    assert sim.colours[0, 12] == COLOUR_IDS["red"] and sim.colours[0, 18] == COLOUR_IDS["green"]
    assert sim.colours[0, 0] == NO_HIT
    assert readings.shape == (48,) and np.array_equal(readings[24:], sim.colours[0])


def test_laser_presets_geometry():
    hok = hokuyo_240()
    assert hok.n_beams == 683 and hok.angle_increment == pytest.approx(2 * math.pi / 1024)
    assert math.degrees(hok.angle_min) == pytest.approx(-119.88, abs=0.01)
    assert hok.angle_max == pytest.approx(-hok.angle_min) and hok.beam_angles[341] == 0.0
    assert (hok.range_min, hok.range_max, hok.no_return, hok.too_close) == (0.02, 4.0, "inf",
                                                                            "-inf")
    lds = lds_360()
    scan = lds.scan
    assert scan.n_beams == 360 and scan.angle_min == 0.0
    assert scan.angle_increment == pytest.approx(math.radians(1.0))
    assert scan.angle_max == pytest.approx(math.radians(359.0))
    assert (scan.range_min, scan.range_max) == (0.12, 3.5) and lds.no_return == "zero"


@pytest.mark.parametrize(("no_return", "too_close", "far", "near"),
                         [("inf", "-inf", np.inf, -np.inf), ("nan", "zero", np.nan, 0.0),
                          ("zero", "zero", 0.0, 0.0), ("max", "nan", 4.0, np.nan)])
def test_laser_invalid_readings(no_return, too_close, far, near):
    laser = Laser(angle_min=0.0, angle_increment=math.pi / 2, n_beams=4, range_min=0.1,
                  range_max=4.0, no_return=no_return, too_close=too_close)
    # wall 1 m ahead, a post touching the scanner on the left, nothing behind or right
    scene = Scene.build([[1.0, -0.5, 1.0, 0.5]], [1], [[0.0, 0.08, 0.03]], [2])
    readings, _ = sense_once(scene, laser, (0.0, 0.0, 0.0), robot=FOOTBOT)
    assert readings[0] == pytest.approx(1.0)
    np.testing.assert_equal(readings[1], near)  # 0.05 m < range_min
    np.testing.assert_equal(readings[2:], [far, far])


def test_laser_noise_leaves_invalid_readings_alone():
    laser = Laser(angle_min=0.0, angle_increment=math.pi / 2, n_beams=4, range_min=0.1,
                  range_max=4.0, noise_std=0.05)
    scene = Scene.build([[1.0, -0.5, 1.0, 0.5]], [1], [[0.0, 0.08, 0.03]], [2])
    readings, _ = sense_once(scene, laser, (0.0, 0.0, 0.0), robot=FOOTBOT)
    assert readings[0] != 1.0 and abs(readings[0] - 1.0) < 0.25
    np.testing.assert_equal(readings[1:], [-np.inf, np.inf, np.inf])


def test_laser_rejects_unknown_invalid_behaviour():
    with pytest.raises(ValueError, match="'huge'"):
        Laser(0.0, 0.1, 3, 0.1, 4.0, no_return="huge")


def test_ir_formula_values():
    ring = IRRing()
    d = np.array([0.0, 0.005, 0.009889556, 0.02, 0.05, 0.099, np.inf])
    expected = [1.0, 1.0, 1.0, 0.0100527 / 0.020163144, 0.0100527 / 0.050163144,
                0.0100527 / 0.099163144, 0.0]
    np.testing.assert_allclose(ring.readings(d[None, :])[0], expected, rtol=1e-12)
    assert ring.readings(np.array([[0.0098]]))[0, 0] == 1.0


def test_ir_ring_geometry_and_range_from_the_body_surface():
    ring = IRRing()
    np.testing.assert_allclose(np.degrees(ring.beam_angles), 7.5 + 15.0 * np.arange(24))
    sensor_dir = math.radians(7.5 + 15.0 * 3)
    scene = wall_facing(sensor_dir, ring.body_radius + 0.05)
    readings, _ = sense_once(scene, ring, (0.0, 0.0, 0.0), robot=FOOTBOT)
    assert readings[3] == pytest.approx(0.0100527 / (0.05 + 0.000163144), rel=1e-9)
    assert readings[3] == readings.max()
    far, _ = sense_once(wall_facing(sensor_dir, ring.body_radius + 0.11), ring, (0, 0, 0),
                        robot=FOOTBOT)
    assert np.all(far == 0.0)  # beyond 0.1 m nothing


def test_ir_noise_is_uniform_and_clipped():
    ring = IRRing(noise_level=0.05)
    scene = wall_facing(math.radians(7.5), ring.body_radius + 0.005)  # saturated sensor 0
    readings, _ = sense_once(scene, ring, (0.0, 0.0, 0.0), robot=FOOTBOT)
    assert np.all((readings >= 0.0) & (readings <= 1.0))
    assert readings[0] <= 1.0 and np.any(readings[5:20] > 0.0)  # noise on empty sensors too
    assert np.abs(readings[5:20]).max() <= 0.05


def test_light_intensity_inverse_square_and_occlusion():
    lights = np.array([[2.0, 0.0, 4.0]])
    points = np.array([[0.0, 0.0], [1.0, 0.0]])
    np.testing.assert_allclose(light_intensity(points, lights), [1.0, 4.0])
    wall = Scene.build([[0.5, -1.0, 0.5, 1.0]], [1])
    np.testing.assert_allclose(light_intensity(points, lights, wall), [0.0, 4.0])
