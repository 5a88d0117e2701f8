"""Scripted demonstrators and the model adapter, on plain arrays and the real UCI logs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.io.uci import ACTIONS, SENSOR_COLUMNS, read_uci, sensor_matrix
from pipeline.sim.controllers import (
    ACTION_COMMANDS,
    UCI_RING_ANGLE_INCREMENT,
    UCI_RING_ANGLE_MIN,
    ColourTurner,
    FreerSideAvoider,
    LaserRightWallFollower,
    ModelController,
    UciWallFollower,
    action_commands,
    beam_angles,
    uci_ring_angles,
    uci_wall_following_rule,
)
from pipeline.sim.geometry import COLOUR_IDS

LOGS = Path(__file__).resolve().parents[2] / "logs" / "uci"
FORWARD, SLIGHT_RIGHT, SHARP_RIGHT, SLIGHT_LEFT = ACTIONS


@pytest.fixture(scope="module")
def uci() -> dict:
    out = {}
    for n in (24, 4):
        X, actions = sensor_matrix(read_uci(LOGS / f"sensor_readings_{n}.data", n).table)
        out[n] = (X, actions)
    return out


def ring_with(front: np.ndarray, left: np.ndarray, background: float = 5.0) -> np.ndarray:
    """A 24-sonar ring whose front arc (S11..S15) has minimum ``front`` and left arc (S18..S20)
    minimum ``left``; other sensors read ``background``, the arcs' other sensors more."""
    ring = np.full((len(front), 24), background)
    ring[:, 10:15] = front[:, None] + 0.3
    ring[:, 12] = front  # S13
    ring[:, 17:20] = left[:, None] + 0.2
    ring[:, 18] = left  # S19
    return ring


# ---- the UCI rule -------------------------------------------------------------------------

def test_rule_reproduces_the_published_labels(uci):
    X, labels = uci[4]
    predicted = uci_wall_following_rule(X["SD_front"], X["SD_left"])
    assert np.mean(predicted == labels) >= 0.999
    assert np.array_equal(predicted, labels)  # in fact every one of the 5456 rows


def test_wall_follower_reproduces_labels_from_constructed_rings(uci):
    X, labels = uci[4]
    ring = ring_with(X["SD_front"].to_numpy(), X["SD_left"].to_numpy())
    assert np.mean(UciWallFollower().actions(ring) == labels) >= 0.999


def test_wall_follower_reproduces_labels_from_the_real_ring(uci):
    ring, labels = uci[24]
    assert np.mean(UciWallFollower().actions(ring.to_numpy()) == labels) >= 0.999


def test_rule_thresholds_are_parameters_and_inclusive():
    front = np.array([0.9, 0.901, 2.0, 2.0, 2.0, 2.0, 2.0])
    left = np.array([0.3, 0.3, 0.494, 0.495, 0.9, 0.902, np.nan])
    assert list(uci_wall_following_rule(front, left)) == [
        SHARP_RIGHT, SLIGHT_RIGHT, SLIGHT_RIGHT, FORWARD, FORWARD, SLIGHT_LEFT, SLIGHT_LEFT]
    moved = UciWallFollower(front_sharp=1.5, left_near=0.2, left_far=0.6)
    ring = ring_with(np.array([1.2, 2.0, 2.0]), np.array([0.3, 0.3, 0.7]))
    assert list(moved.actions(ring)) == [SHARP_RIGHT, FORWARD, SLIGHT_LEFT]
    with pytest.raises(ValueError, match="left_near"):
        UciWallFollower(left_near=1.0, left_far=0.5)


def test_wall_follower_commands_and_ring_checks():
    ring = ring_with(np.array([0.5, 2.0, 2.0, 2.0]), np.array([2.0, 0.3, 0.7, 2.0]))
    commands = UciWallFollower()(ring)
    assert commands.shape == (4, 2)
    assert np.allclose(commands, [[0.1, -1.0], [0.2, -0.3], [0.3, 0.0], [0.2, 0.3]])
    ring[3, 17:20] = np.inf  # lost the wall (no echo): turn left, towards where it was
    assert UciWallFollower().actions(ring)[3] == SLIGHT_LEFT
    with pytest.raises(ValueError, match="24 beams"):
        UciWallFollower()(np.ones((2, 16)))


def test_action_commands_mapping():
    out = action_commands([SLIGHT_LEFT, FORWARD, FORWARD], {**ACTION_COMMANDS,
                                                             FORWARD: (0.5, 0.1)})
    assert out.tolist() == [[0.2, 0.3], [0.5, 0.1], [0.5, 0.1]]
    assert action_commands([]).shape == (0, 2)
    with pytest.raises(ValueError, match="Reverse"):
        action_commands(["Reverse"])


def test_ring_geometry():
    angles = np.degrees(uci_ring_angles())
    assert angles[12] == 0 and angles[18] == 90 and angles[6] == -90 and angles[0] == -180
    scan = np.degrees(beam_angles(UCI_RING_ANGLE_MIN, UCI_RING_ANGLE_INCREMENT, 24))
    assert np.allclose(scan, angles)


# ---- laser right-wall follower ------------------------------------------------------------

def wall_scan(d: float, phi: float, angles: np.ndarray, range_max: float = 3.5) -> np.ndarray:
    """Ranges to a straight wall on the right at distance d, robot heading phi away from it."""
    ranges = np.full(len(angles), np.inf)
    s = np.sin(phi + angles)
    hit = s < -1e-9
    ranges[hit] = -d / s[hit]
    ranges[ranges > range_max] = np.inf
    return ranges


@pytest.mark.parametrize("angle_min", [0.0, -math.pi])
def test_laser_wall_estimate_and_pd_sign(angle_min):
    inc = 2 * math.pi / 360
    angles = beam_angles(angle_min, inc, 360)
    ctrl = LaserRightWallFollower(angle_min=angle_min, angle_increment=inc, target=0.5)
    scans = np.stack([wall_scan(0.5, 0.0, angles), wall_scan(0.8, 0.0, angles),
                      wall_scan(0.3, 0.0, angles), wall_scan(0.5, 0.3, angles),
                      wall_scan(0.5, -0.3, angles)])
    d, phi = ctrl.wall(scans)
    assert np.allclose(d, [0.5, 0.8, 0.3, 0.5, 0.5], atol=0.02)
    assert np.allclose(phi, [0, 0, 0, 0.3, -0.3], atol=0.02)
    cmd = ctrl(scans)
    assert abs(cmd[0, 1]) < 0.03 and cmd[0, 0] == pytest.approx(ctrl.v_max)
    assert cmd[1, 1] < 0 < cmd[2, 1]  # too far: turn right, towards the wall; too near: left
    assert cmd[3, 1] < 0 < cmd[4, 1]  # heading away: turn back; heading in: turn away


def test_laser_front_obstacle_slows_and_turns_left_and_lost_wall_searches():
    inc = 2 * math.pi / 360
    angles = beam_angles(0.0, inc, 360)
    ctrl = LaserRightWallFollower(angle_min=0.0, angle_increment=inc)
    corner = wall_scan(0.5, 0.0, angles)
    ahead = np.abs(angles) < 0.6
    corner[ahead] = 0.3 / np.cos(angles[ahead])  # a wall 0.3 m ahead: below stop_distance
    half = corner.copy()
    half[ahead] = 0.575 / np.cos(angles[ahead])  # half way between stop and slow distance
    empty = np.full(360, np.inf)
    cmd = ctrl(np.stack([corner, half, empty]))
    assert cmd[0, 0] == 0 and cmd[0, 1] == pytest.approx(ctrl.omega_max)
    assert 0 < cmd[1, 0] < ctrl.v_max and cmd[1, 1] > 0.5 * ctrl.omega_max
    assert cmd[2].tolist() == [ctrl.search_v, ctrl.search_omega]
    too_close = wall_scan(0.5, 0.0, angles)
    too_close[np.abs(angles + math.pi / 2) < 0.9] = -np.inf  # REP 117: nearer than range_min
    assert ctrl(too_close[None])[0, 1] > 0.3  # hugging the wall: turn away, not search


def test_laser_follower_holds_the_wall_in_closed_loop():
    """Unicycle along an infinite wall y = 0 (robot above it, wall on its right), heading
    east: from 1.0 m and 20 deg off it settles at the target distance."""
    inc = 2 * math.pi / 360
    angles = beam_angles(0.0, inc, 360)
    ctrl = LaserRightWallFollower(angle_min=0.0, angle_increment=inc, target=0.5)
    y, theta, dt = 1.0, 0.35, 0.1
    for _ in range(600):
        v, omega = ctrl(wall_scan(y, theta, angles)[None])[0]
        y += v * math.sin(theta) * dt
        theta += omega * dt
    assert y == pytest.approx(0.5, abs=0.02) and abs(theta) < 0.02


def test_laser_geometry_must_cover_right_side():
    ctrl = LaserRightWallFollower(angle_min=-0.5, angle_increment=0.01)
    with pytest.raises(ValueError, match="no beam at -90"):
        ctrl(np.ones((1, 100)))


# ---- freer-side avoider and colour turner -------------------------------------------------

def test_freer_side_avoider():
    angles = np.radians(np.arange(-90, 91, 30))  # 7 beams, right to left
    ctrl = FreerSideAvoider(angles=angles, range_max=2.0)
    free = np.full(7, 2.0)
    wall_right = free.copy()
    wall_right[:3] = 0.4  # obstacles on the right
    wall_left = free[::-1].copy()
    wall_left[4:] = 0.4
    blocked = free.copy()
    blocked[3] = 0.2  # dead ahead, sides equal: tie -> left
    cmd = ctrl(np.stack([free, wall_right, wall_left, blocked]))
    assert cmd[0].tolist() == [ctrl.v_max, 0.0]
    assert cmd[1, 1] > 0 > cmd[2, 1]  # away from the obstacles: towards the freer side
    assert cmd[1, 1] == pytest.approx(-cmd[2, 1])
    assert cmd[3, 0] == 0 and cmd[3, 1] == pytest.approx(ctrl.omega_max)
    right_turner = FreerSideAvoider(angles=angles, range_max=2.0, tie_turn=-1)
    assert right_turner(blocked[None])[0, 1] == pytest.approx(-ctrl.omega_max)
    too_close = wall_right.copy()
    too_close[:3] = -np.inf  # REP 117 too close: as near as can be
    cmd = ctrl(too_close[None])
    assert np.isfinite(cmd).all() and cmd[0, 1] == pytest.approx(ctrl.omega_max)
    with pytest.raises(ValueError, match="7 beams"):
        ctrl(np.ones((1, 5)))


def test_colour_turner():
    angles = np.radians([-60, -20, 0, 20, 60])
    ctrl = ColourTurner(angles=angles)
    ranges = np.array([[2.0, 2.0, 0.4, 2.0, 2.0],   # red ahead -> left
                       [2.0, 0.4, 2.0, 2.0, 2.0],   # green ahead-right -> right
                       [2.0, 0.5, 0.3, 2.0, 2.0],   # both: the nearer (red) wins
                       [2.0, 2.0, 1.5, 2.0, 2.0],   # red but too far: straight on
                       [0.3, 2.0, 2.0, 2.0, 2.0]])  # green outside the field of view
    r, g, w = COLOUR_IDS["red"], COLOUR_IDS["green"], COLOUR_IDS["white"]
    colours = np.array([[w, w, r, w, w], [w, g, w, w, w], [w, g, r, w, w], [w, w, r, w, w],
                        [g, w, w, w, w]])
    cmd = ctrl(ranges, colours)
    assert cmd[:, 1].tolist() == [1.0, -1.0, 1.0, 0.0, 0.0]
    assert cmd[:, 0].tolist() == [0.05, 0.05, 0.05, 0.2, 0.2]
    with pytest.raises(ValueError, match="colours shape"):
        ctrl(ranges, colours[:, :3])


# ---- model adapter ------------------------------------------------------------------------

class RecordingModel:
    """A stand-in classifier: records the frame it was given, predicts by a fixed rule."""

    def __init__(self, rule, categorical: bool = True):
        self.rule, self.seen, self.categorical = rule, None, categorical

    def predict(self, X: pd.DataFrame):
        self.seen = X
        y = self.rule(X)
        return pd.Series(pd.Categorical(y, categories=ACTIONS)) if self.categorical else y


def test_model_controller_feature_sets(uci):
    ring, labels = uci[24]
    simplified, _ = uci[4]
    rows = ring.to_numpy()[:200]
    for features in ("24", "4", "2"):
        model = RecordingModel(lambda X: uci_wall_following_rule(
            X["SD_front"], X["SD_left"]) if "SD_front" in X else np.full(len(X), FORWARD))
        ctrl = ModelController(model, features=features)
        commands = ctrl(rows)
        assert list(model.seen.columns) == list(SENSOR_COLUMNS[int(features)])
        expected = simplified if features != "24" else ring
        assert np.allclose(model.seen.to_numpy(), expected[model.seen.columns].to_numpy()[:200])
        if features != "24":
            assert np.array_equal(ctrl.actions(rows), labels[:200])
            assert np.allclose(commands, action_commands(labels[:200]))


def test_model_controller_no_echo_and_checks():
    model = RecordingModel(lambda X: np.full(len(X), SHARP_RIGHT))
    ring = np.full((2, 24), np.inf)
    ModelController(model, features="4")(ring)
    assert (model.seen.to_numpy() == 5.0).all()
    with pytest.raises(ValueError, match="features"):
        ModelController(model, features="8")
    with pytest.raises(TypeError, match="predict"):
        ModelController(object())
    bad = RecordingModel(lambda X: np.full(len(X), "Reverse"), categorical=False)
    with pytest.raises(ValueError, match="Reverse"):
        ModelController(bad)(np.ones((1, 24)))
