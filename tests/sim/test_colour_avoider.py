"""The E4 colour demonstrator: the turning sense follows the nearest coloured return (held
while none is in view), it turns on the spot when the path closes, and a batch of robots in
both colour rooms drives a minute without touching anything."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.sim import COLOUR_IDS, BatchSim, hokuyo_240
from pipeline.sim.colour_avoider import ColourAvoider

RED, GREEN, WHITE = COLOUR_IDS["red"], COLOUR_IDS["green"], COLOUR_IDS["white"]


def test_sense_follows_the_nearest_colour_and_is_held():
    ctl = ColourAvoider(angles=(-1.0, 0.0, 1.0), radius=0.29)
    far = np.full((2, 3), 3.0)
    # robot 0: red nearer than green; robot 1: green only
    out = ctl(far, np.array([[RED, WHITE, GREEN], [WHITE, WHITE, GREEN]]))
    far[0, 0] = 2.0
    out = ctl(far, np.array([[RED, WHITE, GREEN], [WHITE, WHITE, GREEN]]))
    assert out[0, 1] < 0 < out[1, 1]
    held = ctl(far, np.full((2, 3), WHITE))  # nothing coloured in view: keep turning so
    np.testing.assert_array_equal(np.sign(held[:, 1]), [-1, 1])


def test_turns_on_the_spot_when_the_path_closes():
    ctl = ColourAvoider(angles=(-0.5, 0.0, 0.5), radius=0.29)
    blocked = ctl(np.array([[3.0, 0.45, 3.0]]), np.array([[WHITE, GREEN, WHITE]]))
    assert blocked[0, 0] == 0.0 and blocked[0, 1] == pytest.approx(ctl.omega_max)
    free = ctl(np.array([[3.0, 3.0, 3.0]]), np.array([[WHITE, WHITE, WHITE]]))
    assert free[0, 0] == ctl.v_max and free[0, 1] == pytest.approx(ctl.omega_min)


@pytest.mark.parametrize("room", ["red_boxes", "green_boxes"])
def test_no_collision_in_the_colour_rooms(room):
    sensor = hokuyo_240(no_return="inf")
    sim = BatchSim(room, 8, sensor, rng=np.random.default_rng(3), dt=0.25)
    angles = sensor.scan.angle_min + sensor.scan.angle_increment * np.arange(sensor.n_beams)
    ctl = ColourAvoider(angles=tuple(angles), radius=sim.robot.radius)
    omega = []
    for _ in range(240):
        command = ctl(sim.sense()[:, :sensor.n_beams], sim.colours)
        omega.append(command[:, 1])
        sim.step(command)
    assert (sim.contact_events == 0).all()
    expected = 1.0 if room == "green_boxes" else -1.0
    assert (np.sign(omega) == expected).all()
