"""The Koala simulator: proximity by distance and surface, light with falloff, shadows by wall
height, mirror reflections, the ball pushed, and strict scenario files."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.sim.koala import (
    PROX_DISTANCES,
    KoalaWorld,
    bearing_to_dir,
    location_pair,
)
from pipeline.sim.koala_scenario import (
    KoalaScenarioError,
    load_koala_scenario,
    parse_koala_scenario,
)


def _wall_world(surface: str = "white", lamp: bool = False, noise: float = 0.0,
                wall_height: float = 0.5) -> KoalaWorld:
    data = {"wall": [{"points": [[1.0, -2.0], [1.0, 2.0]], "surface": surface,
                      "height": wall_height}]}
    if lamp:
        data["light"] = [{"position": [3.0, 0.0], "height": 0.4}]
    sc = parse_koala_scenario(data, "test.toml")
    return KoalaWorld(sc, np.random.default_rng(0), prox_noise=noise, light_noise=noise)


def test_proximity_rises_as_the_wall_comes_closer_and_depends_on_surface():
    w = _wall_world()
    front = [w.proximity(np.array([1.0 - d, 0.0, 0.0]))[[0, 8]].mean() for d in PROX_DISTANCES]
    assert front[0] < 5 < front[1] < front[2] <= 1023
    carpet = _wall_world("carpet")
    assert carpet.proximity(np.array([0.76, 0.0, 0.0]))[0] < 0.7 * front[2]
    # The back sensors see nothing of a wall ahead.
    assert np.all(w.proximity(np.array([0.76, 0.0, 0.0]))[[6, 7, 14, 15]] == 0)


def test_location_of_a_wall_on_the_left_is_dir_minus_3():
    w = _wall_world()
    # Heading -90° (facing -y): the wall at +x is on the robot's left.
    d, p = location_pair(w.location(np.array([0.65, 0.0, -math.pi / 2])))
    assert (int(d), int(p)) == (-3, 1)
    assert bearing_to_dir(math.pi) in (6, -6 + 12)


def test_light_falls_off_with_distance_and_faces_the_sensor():
    w = _wall_world("black", lamp=True)
    near = w.light(np.array([2.5, 0.0, 0.0]))
    far = w.light(np.array([1.5, 0.0, 0.0]))
    assert near[0] > far[0] > 0
    # Facing away, the front sensors see almost nothing; the back ones see the lamp.
    away = w.light(np.array([2.5, 0.0, math.pi]))
    assert away[0] < 0.2 * near[0] and away[7] > away[0]


def test_low_wall_casts_a_short_shadow_tall_wall_a_long_one():
    def reading(height: float, x: float) -> float:
        data = {"wall": [{"points": [[2.0, -1.0], [2.0, 1.0]], "height": height}],
                "light": [{"position": [3.0, 0.0], "height": 0.4}]}
        w = KoalaWorld(parse_koala_scenario(data, "t.toml"), np.random.default_rng(0),
                       light_noise=0.0)
        return float(w.light(np.array([x, 0.0, 0.0]))[[0, 8]].max())

    assert reading(0.15, 1.8) < 20          # just behind the low wall: shadow
    assert reading(0.15, 1.0) > 100         # a metre back: lit over the low wall
    assert reading(1.0, 1.0) < 20           # the tall wall's shadow reaches that far


def test_a_white_wall_reflects_the_lamp_and_carpet_does_not_as_a_mirror():
    def side_reading(surface: str) -> float:
        data = {"wall": [{"points": [[0.0, 1.0], [6.0, 1.0]], "surface": surface}],
                "light": [{"position": [4.0, 0.5], "height": 0.4}]}
        w = KoalaWorld(parse_koala_scenario(data, "t.toml"), np.random.default_rng(0),
                       light_noise=0.0)
        # Facing the wall (+y): the lamp is to the right; its mirror image is ahead-right.
        return float(w.light(np.array([2.0, 0.5, math.pi / 2]))[[0, 1, 8, 9]].sum())

    white, carpet, black = side_reading("white"), side_reading("carpet"), side_reading("black")
    assert white - black > 2 * (carpet - black) and carpet > black


def test_robot_pushes_the_ball_and_is_stopped_by_walls():
    w = KoalaWorld(load_koala_scenario("bm_ball"), np.random.default_rng(0))
    start = w.ball.copy()
    for _ in range(40):
        w.step(0.1, 0.0, 0.1)
    assert w.ball[0] > start[0] + 0.2 and abs(w.ball[1] - start[1]) < 1e-6
    wall = _wall_world()
    wall.pose = np.array([0.5, 0.0, 0.0])
    for _ in range(100):
        wall.step(0.2, 0.0, 0.1)
    assert wall.contact and wall.pose[0] <= 1.0 - 0.16 + 1e-9


def test_scenario_errors_name_the_file_and_key():
    with pytest.raises(KoalaScenarioError, match=r"t.toml \[\[wall\]\] #1: unknown key 'hieght'"):
        parse_koala_scenario({"wall": [{"points": [[0, 0], [1, 0]], "hieght": 1}]}, "t.toml")
    with pytest.raises(KoalaScenarioError, match="unknown surface 'whte'.*'white'"):
        parse_koala_scenario({"wall": [{"points": [[0, 0], [1, 0]], "surface": "whte"}]}, "t")
    with pytest.raises(KoalaScenarioError, match="no Koala scenario 'bm_rom'.*bm_room"):
        load_koala_scenario("bm_rom")


def test_a_ball_pushed_obliquely_into_a_wall_rolls_along_it_head_on_it_stops_the_robot():
    sc = parse_koala_scenario({"wall": [{"points": [[1.0, -3.0], [1.0, 3.0]]}],
                               "ball": {"position": [0.94, 0.0], "radius": 0.06}}, "test.toml")
    # Head-on: the ball is against the wall straight ahead and cannot give way.
    w = KoalaWorld(sc, np.random.default_rng(0))
    w.pose = np.array([0.94 - 0.22, 0.0, 0.0])
    w.step(0.1, 0.0, 0.1)
    assert w.contact and np.allclose(w.ball, [0.94, 0.0])
    # At 45° to the wall: the ball rolls along it (away from the robot), the robot keeps going.
    w = KoalaWorld(sc, np.random.default_rng(0))
    w.pose = np.array([0.94 - 0.22 * math.cos(math.pi / 4), -0.22 * math.sin(math.pi / 4),
                       math.pi / 4])
    start = w.pose.copy()
    for _ in range(5):
        w.step(0.1, 0.0, 0.1)
        assert not w.contact
    assert w.ball[1] > 0.05 and abs(w.ball[0] - 0.94) < 1e-9
    assert np.hypot(*(w.pose[:2] - start[:2])) > 0.04


def test_ball_placements_put_the_ball_at_the_labelled_location():
    """Around the ball (walls beyond range): the world's own nearest obstacle is the ball at
    the placement's (Dir, Prox), whatever the robot's heading."""
    from pipeline.sim.koala import (
        DIRS,
        N_PROX,
        PROX_DISTANCES,
        ball_placement_scenario,
        location_of,
        record_ball_placements,
    )

    X, y = record_ball_placements(3, np.random.default_rng(4), jitter_m=0.0, jitter_deg=0.0)
    assert X.shape == (36 * 3, 16) and np.bincount(y).tolist() == [3] * 36
    world = KoalaWorld(ball_placement_scenario(), np.random.default_rng(0))
    rng = np.random.default_rng(4)   # the same draws again: the poses
    for d in DIRS:
        for p in range(N_PROX):
            for _ in range(3):
                dist = PROX_DISTANCES[p] + rng.normal(0.0, 0.0) + 0.06
                bearing = -np.radians(30.0 * d + rng.normal(0.0, 0.0))
                th = rng.uniform(-np.pi, np.pi)
                pose = np.array([-dist * np.cos(th + bearing), -dist * np.sin(th + bearing), th])
                assert location_of(*world.nearest_obstacle(pose)) == (d + 5) * 3 + p


def test_a_sensor_pressed_onto_a_wall_reads_it_only_with_pressed_reads_surface():
    """The contact disc (16 cm) is smaller than the square body: pressed against a wall at
    16.3 cm, heading 13°, the sensor at 30° right sits 3 mm beyond the wall and its rays,
    cast from behind it, miss it (reads noise). With ``pressed_reads_surface`` it reads the
    surface at zero range, 1023 · ir; a robot clear of every wall reads the same either way."""
    sc = parse_koala_scenario({"wall": [{"points": [[4.0, -3.0], [4.0, 3.0]],
                                         "surface": "wood"}]}, "test.toml")
    pose = np.array([4.0 - 0.163, 0.0, math.radians(13.0)])
    blind = KoalaWorld(sc, np.random.default_rng(0), pose=pose.copy(), prox_noise=0.0)
    pressed = KoalaWorld(sc, np.random.default_rng(0), pose=pose.copy(), prox_noise=0.0,
                         pressed_reads_surface=True)
    pos, _ = blind.sensor_frames()
    beyond = pos[:, 0] > 4.0
    assert beyond[9] and beyond.sum() < 4                  # the right-front corner's sensors
    b, p = blind.proximity(), pressed.proximity()
    assert np.all(b[beyond] < 50)
    np.testing.assert_allclose(p[beyond], np.rint(1023.0 * sc.ir[0]))
    np.testing.assert_array_equal(p[~beyond], b[~beyond])
    clear = np.array([3.0, 0.0, 0.3])
    np.testing.assert_array_equal(blind.proximity(clear), pressed.proximity(clear))
