"""BM_prox's terms, inversions and dt rule: learned on small simulated data, checked against
pgmpy's learner and pgmpy's variable elimination, and against what each quantity must do."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.models.bayesmap.information import (
    conditional_mutual_information,
    transition_counts,
)
from pipeline.models.bayesmap.inversion import (
    action_distribution,
    decide,
    goal_table,
    known_location_table,
    pair_goal_table,
)
from pipeline.models.bayesmap.network import (
    learn_transition_with_pgmpy,
    map_network,
    pgmpy_action_distribution,
)
from pipeline.models.bayesmap.prox_map import BEHAVIOURS, BMProx, behaviour_goals, loc, mirrored
from pipeline.models.bayesmap.terms import GaussianSensorModel, GaussianTransition, TransitionCPT
from pipeline.sim.koala_runs import record_placements


@pytest.fixture(scope="module")
def placements():
    return record_placements(12, np.random.default_rng(0))


@pytest.fixture(scope="module")
def transitions():
    """A synthetic random-behaviour log: Rot −1/+1 move Dir by −1/+1, Rot 0 approaches."""
    rng = np.random.default_rng(1)
    lt = rng.integers(0, 36, 4000)
    a = rng.integers(0, 3, 4000)
    d, p = lt // 3 - 5, lt % 3
    d1 = (d + (a - 1) + rng.choice([-1, 0, 0, 0, 1], 4000) + 5) % 12 - 5
    p1 = np.clip(p + (a == 1) * rng.integers(0, 2, 4000), 0, 2)
    return lt, a, (d1 + 5) * 3 + p1


def test_sensor_model_locates_the_wall_at_prox_1_and_2(placements):
    X, y = placements
    model = GaussianSensorModel().fit(X, y)
    Xt, yt = record_placements(5, np.random.default_rng(7))
    pred = model.predict(Xt)
    assert np.mean(pred % 3 == yt % 3) > 0.95
    near = yt % 3 > 0
    assert np.mean((pred == yt)[near]) > 0.9
    proba = model.predict_proba(Xt)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    assert model.stds_.min() >= model.min_std


def test_sensor_model_rejects_bad_labels_naming_them():
    X = np.zeros((4, 16))
    with pytest.raises(ValueError, match=r"0\.\.35; got \[40\]"):
        GaussianSensorModel().fit(X, np.array([0, 0, 40, 40]))
    with pytest.raises(ValueError, match="fewer than 2 recordings"):
        GaussianSensorModel().fit(X, np.array([0, 0, 1, 1]))


def test_cpt_equals_pgmpy_learner(transitions):
    lt, a, lt1 = transitions
    cpt = TransitionCPT(alpha=0.5).fit(np.c_[lt, a], lt1)
    ref = learn_transition_with_pgmpy(lt, a, lt1, 36, 3, 0.5)
    np.testing.assert_allclose(cpt.table_, ref, atol=1e-12, rtol=0)
    np.testing.assert_allclose(cpt.table_.sum(axis=2), 1.0)


def test_gaussian_transition_learns_the_rotation_and_wraps_dir(transitions):
    lt, a, lt1 = transitions
    g = GaussianTransition(shrinkage=5.0).fit(np.c_[lt, a], lt1)
    np.testing.assert_allclose(g.table_.sum(axis=2), 1.0)
    # From Dir 6 (behind), Rot +1 mostly ends at Dir -5 (6 + 1 wraps), Rot -1 at Dir 5.
    up = g.table_[loc(6, 1), 2].reshape(12, 3).sum(axis=1)
    down = g.table_[loc(6, 1), 0].reshape(12, 3).sum(axis=1)
    assert np.argmax(up) == 0 and np.argmax(down) == 10
    assert abs(g.means_[loc(0, 0), 2, 0] - 1.0) < 0.2


def test_table_answers_equal_pgmpy_to_1e12(placements, transitions):
    X, y = placements
    lt, a, lt1 = transitions
    bm = BMProx(GaussianSensorModel().fit(X, y),
                GaussianTransition().fit(np.c_[lt, a], lt1), dt=0.7)
    rng = np.random.default_rng(3)
    for b in BEHAVIOURS:
        goals = behaviour_goals(b)
        for r in rng.choice(len(X), 3, replace=False):
            ll = bm.sensor.log_likelihood(X[r][None])[0]
            post = bm.posterior(X[r])
            model = map_network(bm.prediction.table_, np.exp(ll - ll.max()),
                                goals[bm.current_prox(post)])
            np.testing.assert_allclose(bm.action_distribution(b, post),
                                       pgmpy_action_distribution(model), atol=1e-12, rtol=0)
    model = map_network(bm.prediction.table_, np.ones(36), goals[0])
    table = known_location_table(goal_table(bm.prediction.table_, goals[0]))
    for location in (0, 17, 35):
        np.testing.assert_allclose(table[location], pgmpy_action_distribution(model, location),
                                   atol=1e-12, rtol=0)


def test_inversion_turns_towards_the_goal(transitions):
    lt, a, lt1 = transitions
    table = GaussianTransition().fit(np.c_[lt, a], lt1).table_
    goal = np.zeros(36)
    goal[loc(0, 2)] = 1.0
    # Ball at Dir -1 (ahead-left, clockwise positive): Rot +1 raises Dir to 0.
    p = action_distribution(np.eye(36)[loc(-1, 2)], goal_table(table, goal))
    assert np.argmax(p) == 2 and p[2] > 0.5
    p = action_distribution(np.eye(36)[loc(1, 2)], goal_table(table, goal))
    assert np.argmax(p) == 0


def test_mirror_maps_left_to_right_and_is_an_involution():
    lt = np.array([loc(-3, 1), loc(6, 2), loc(0, 0)])
    a = np.array([0, 1, 2])
    m_lt, m_a, _ = mirrored(lt, a, lt)
    assert m_lt.tolist() == [loc(3, 1), loc(6, 2), loc(0, 0)] and m_a.tolist() == [2, 1, 0]
    back = mirrored(m_lt, m_a, m_lt)
    assert back[0].tolist() == lt.tolist() and back[1].tolist() == a.tolist()


def test_conditional_mi_is_zero_for_dirac_and_uniform_and_positive_between():
    n = 36
    dirac = np.zeros((n, 3, n))
    dirac[np.arange(n), :, np.arange(n)] = 50.0  # the action changes nothing
    uniform = np.full((n, 3, n), 5.0)              # the end is independent of the action
    assert conditional_mutual_information(dirac) == pytest.approx(0.0, abs=1e-12)
    assert conditional_mutual_information(uniform) == pytest.approx(0.0, abs=1e-12)
    informative = np.zeros((n, 3, n))
    for act in range(3):
        informative[np.arange(n), act, (np.arange(n) + act) % n] = 50.0
    assert conditional_mutual_information(informative, correct_bias=False) == pytest.approx(
        np.log2(3))


def test_transition_counts_keep_only_windows_with_one_action():
    loc_log = np.arange(10)
    actions = np.array([0, 0, 0, 1, 1, 1, 1, 2, 2, 2])
    c = transition_counts(loc_log, actions, 2, 36, 3)
    # Windows (t, t+2) with a constant action: t = 0, 3, 4, 7.
    assert c.sum() == 4 and c[0, 0, 2] == 1 and c[3, 1, 5] == 1 and c[7, 2, 9] == 1


def test_bmprox_json_round_trip(placements, transitions):
    X, y = placements
    lt, a, lt1 = transitions
    bm = BMProx(GaussianSensorModel().fit(X, y),
                GaussianTransition(shrinkage=3.0).fit(np.c_[lt, a], lt1), dt=0.7)
    back = BMProx.from_json(bm.to_json())
    post = bm.posterior(X[5])
    np.testing.assert_array_equal(back.posterior(X[5]), post)
    np.testing.assert_array_equal(back.action_distribution("wall_left", post),
                                  bm.action_distribution("wall_left", post))
    with pytest.raises(ValueError, match="not a BMProx/1 model"):
        BMProx.from_json(json.dumps({"format": "x"}))


def test_seeking_question_equals_pgmpy_and_drives_straight_on(placements, transitions):
    """The wall followers' seeking phase asks P(Rot | p, L_t+dt = L_t), a goal over
    (L_t, L_t+dt): pgmpy's answer (G with both parents) equals the table's; with nothing in
    range the answer favours Rot 0 (turning changes Dir) where the follower's own goal turns."""
    from pipeline.models.bayesmap.prox_map import SEEK_GOAL

    X, y = placements
    lt, a, lt1 = transitions
    bm = BMProx(GaussianSensorModel().fit(X, y),
                GaussianTransition().fit(np.c_[lt, a], lt1), dt=0.7)
    far = X[y % 3 == 0][0]
    ll = bm.sensor.log_likelihood(far[None])[0]
    post = bm.posterior(far)
    assert bm.current_prox(post) == 0
    seek = bm.action_distribution("wall_left", post, seek=True)
    model = map_network(bm.prediction.table_, np.exp(ll - ll.max()), SEEK_GOAL)
    np.testing.assert_allclose(seek, pgmpy_action_distribution(model), atol=1e-12, rtol=0)
    assert np.argmax(seek) == 1 and seek[1] > 1.2 * max(seek[0], seek[2])
    assert not np.allclose(seek, bm.action_distribution("wall_left", post))
    # Near a wall the flag changes nothing: the follower's own goal decides.
    close = X[y == loc(-3, 1)][0]
    p = bm.posterior(close)
    np.testing.assert_array_equal(bm.action_distribution("wall_left", p, seek=True),
                                  bm.action_distribution("wall_left", p))


def test_avoidance_turns_away_from_an_obstacle_dead_ahead_at_prox_1(transitions):
    """At Prox 1 with the obstacle dead ahead, driving on closes in on it and one dt of turning
    cannot yet put it abeam: the goal must count Prox 1 off the axis (|Dir| ≥ 2) as safe, or
    every action looks alike and the robot drives on into contact."""
    lt, a, lt1 = transitions
    table = GaussianTransition().fit(np.c_[lt, a], lt1).table_
    q = goal_table(table, behaviour_goals("avoidance")[1])
    p = action_distribution(np.eye(36)[loc(0, 1)], q)
    assert p[1] < 0.5 * min(p[0], p[2])
    assert abs(p[0] - p[2]) < 0.05  # left and right alike


def test_jumps_of_the_nearest_obstacle_stay_out_of_the_gaussian():
    """Rot +1 moves Dir by +1; in a fifth of the cases another obstacle becomes the nearest
    (Dir jumps by 4). Kept in the Gaussian, the jumps blow up its ΔDir variance and the one-bin
    move loses its probability; with ``jump_dir`` they keep their own share at their own cell."""
    rng = np.random.default_rng(2)
    lt = np.full(500, loc(-3, 1))
    a = np.full(500, 2)
    jump = rng.random(500) < 0.2
    lt1 = np.where(jump, loc(1, 1), loc(-2, 1))
    plain = GaussianTransition().fit(np.c_[lt, a], lt1)
    split = GaussianTransition(jump_dir=3).fit(np.c_[lt, a], lt1)
    assert plain.covs_[loc(-3, 1), 2, 0, 0] > 1.0 > split.covs_[loc(-3, 1), 2, 0, 0]
    row = split.table_[loc(-3, 1), 2]
    assert row[loc(-2, 1)] > 0.6 > plain.table_[loc(-3, 1), 2, loc(-2, 1)]
    assert abs(row[loc(1, 1)] - jump.mean()) < 0.05
    np.testing.assert_allclose(split.table_.sum(axis=2), 1.0, atol=1e-12)


def test_ball_pushing_turns_towards_a_ball_abeam_the_published_goal_alone_may_not():
    """From the ball abeam (Dir 3 at Prox 2) one dt of turning cannot reach Dir 0: with the
    published goal L_t+dt = (0, 2) alone the answer comes from whichever action has a tail on
    (0, 2) — here driving straight on, by a stray 1e-3 — and the robot drives past the ball.
    The ball-pushing goal over (L_t, L_t+dt) also counts "nearer to ahead, still near": the
    turn towards the ball (Rot −1, clockwise: Dir 3 → 2) wins; and at Dir 0 it keeps Prox 2."""
    from pipeline.models.bayesmap.inversion import pair_goal_table
    from pipeline.models.bayesmap.prox_map import ball_pushing_goal

    table = np.zeros((36, 3, 36))
    for d in range(-5, 7):
        for p in range(3):
            for act in range(3):  # Rot −1 lowers Dir by one, Rot +1 raises it, Rot 0 keeps it
                end = (d + (act - 1) + 5) % 12 - 5
                table[loc(d, p), act, loc(end, p)] = 1.0
    table[loc(3, 2), 1] = 0.0
    table[loc(3, 2), 1, loc(3, 2)], table[loc(3, 2), 1, loc(0, 2)] = 1.0 - 1e-3, 1e-3
    abeam = np.eye(36)[loc(3, 2)]
    published = action_distribution(abeam, goal_table(table, np.eye(36)[loc(0, 2)]))
    assert np.argmax(published) == 1  # the stray tail decides: straight on past the ball
    goal = ball_pushing_goal()
    q = pair_goal_table(table, goal)
    p = action_distribution(abeam, q)
    assert np.argmax(p) == 0 and p[0] > 0.99
    # Mirror image: the ball abeam on the left (Dir −3) turns anticlockwise (Rot +1).
    assert np.argmax(action_distribution(np.eye(36)[loc(-3, 2)], q)) == 2
    # Ahead and close: only (0, 2) counts, so driving on (which keeps it) wins.
    assert np.argmax(action_distribution(np.eye(36)[loc(0, 2)], q)) == 1
    # Losing the ball (Prox 0 next) is never progress; from Prox 0 only (0, 2) is the goal.
    assert goal[loc(3, 2), loc(2, 0)] == 0.0 and goal[loc(3, 2), loc(2, 1)] == 1.0
    assert goal[loc(3, 0)].sum() == 1.0 and goal[loc(3, 0), loc(0, 2)] == 1.0
    np.testing.assert_array_equal(behaviour_goals("ball_pushing")[2], goal)


def test_tied_locations_share_one_gaussian_and_read_alike(placements):
    """Prox 0 is beyond the sensors' range: tied, its 12 Dir get one pooled Gaussian per sensor
    (so an out-of-range reading says nothing about Dir); untied, noise makes them differ."""
    X, y = placements
    far = tuple(range(0, 36, 3))
    apart = GaussianSensorModel().fit(X, y)
    tied = GaussianSensorModel(tied=far).fit(X, y)
    assert np.ptp(apart.means_[list(far)], axis=0).max() > 0.0
    np.testing.assert_array_equal(tied.means_[list(far)], np.repeat(tied.means_[:1], 12, 0))
    np.testing.assert_allclose(tied.means_[0], X[np.isin(y, far)].mean(axis=0))
    reading = X[y == loc(3, 0)][0]
    ll = tied.log_likelihood(reading[None])[0]
    np.testing.assert_allclose(ll[list(far)], ll[0])
    # The near locations are untouched, and still told apart.
    np.testing.assert_array_equal(tied.means_[loc(-3, 1)], apart.means_[loc(-3, 1)])
    assert tied.predict(X[y == loc(-3, 1)][:1])[0] == loc(-3, 1)


def test_filtered_posterior_keeps_where_a_lost_wall_went(placements, transitions):
    """Out of range every Dir reads alike: the reading's own posterior is flat over Dir at
    Prox 0, the filtered one (prior = the last posterior through the prediction term) keeps
    the wall on the left where it was last seen; and pgmpy with that prior as P(Lt) answers
    the behaviour question exactly as the table does."""
    X, y = placements
    lt, a, lt1 = transitions
    bm = BMProx(GaussianSensorModel(tied=tuple(range(0, 36, 3))).fit(X, y),
                GaussianTransition().fit(np.c_[lt, a], lt1), dt=0.7)
    seen = bm.posterior(X[y == loc(-3, 1)][0])
    assert np.argmax(seen) == loc(-3, 1)
    prior = bm.predict_location(seen, 1, 0.02)
    np.testing.assert_allclose(prior.sum(), 1.0)
    assert prior.min() >= 0.02 / 36 - 1e-15
    far = X[y == loc(3, 0)][0]  # nothing in range
    alone = bm.posterior(far).reshape(12, 3)[:, 0]
    filtered = bm.posterior(far, prior).reshape(12, 3)
    assert np.ptp(alone / alone.sum()) < 1e-9
    left = filtered[[0, 1, 2, 3, 4], :].sum()  # Dir -5..-1
    assert left > 0.8
    ll = bm.sensor.log_likelihood(far[None])[0]
    post = bm.posterior(far, prior)
    model = map_network(bm.prediction.table_, np.exp(ll - ll.max()),
                        behaviour_goals("wall_left")[bm.current_prox(post)], location_prior=prior)
    np.testing.assert_allclose(bm.action_distribution("wall_left", post),
                               pgmpy_action_distribution(model), atol=1e-12, rtol=0)


def _rotation_table() -> np.ndarray:
    """Rot −1 lowers Dir by one, Rot +1 raises it, Rot 0 keeps it (Prox kept)."""
    table = np.zeros((36, 3, 36))
    for d in range(-5, 7):
        for p in range(3):
            for act in range(3):
                table[loc(d, p), act, loc((d + (act - 1) + 5) % 12 - 5, p)] = 1.0
    return table


def _world_with(ball_xy: tuple[float, float], wall_x: float):
    from pipeline.sim.koala import KoalaWorld
    from pipeline.sim.koala_scenario import parse_koala_scenario

    scenario = parse_koala_scenario({"wall": [{"points": [[wall_x, -5.0], [wall_x, 5.0]],
                                               "surface": "wood", "height": 0.4}],
                                     "ball": {"position": list(ball_xy), "radius": 0.06}}, "t")
    return KoalaWorld(scenario, np.random.default_rng(1))


def test_the_object_in_the_location_tells_the_ball_beside_from_the_wall_ahead(placements):
    """The failure of the published map: the ball rolled along the wall to ≈ 50° on the
    robot's left, the wall 24 cm dead ahead. The wall's model locates the nearest obstacle at
    (Dir 0, Prox 2) — ball pushing's goal met, the robot drives on into the wall. With the ball
    sensor model the ball-pushing question is asked about the ball: it is on the left (Dir < 0)
    and the answer turns towards it (Rot +1); a ball alone ahead is the ball, a wall a wall."""
    from pipeline.models.bayesmap.inversion import pair_goal_table
    from pipeline.models.bayesmap.prox_map import ball_pushing_goal
    from pipeline.sim.koala import record_ball_placements

    X, y = placements
    Xb, yb = record_ball_placements(12, np.random.default_rng(3))
    table = _rotation_table()
    pred = TransitionCPT(alpha=1e-9).fit(np.c_[np.arange(36).repeat(3), np.tile(np.arange(3), 36)],
                                         np.argmax(table.reshape(108, 36), axis=1))
    bm = BMProx(GaussianSensorModel().fit(X, y), pred, dt=0.7, ball_sensor=GaussianSensorModel(
        ).fit(Xb, yb))
    pose = np.array([3.76, 2.0, 0.0])
    beside = _world_with((3.94, 2.0 + 0.18 * np.tan(np.radians(50.0))), 4.0).proximity(pose)
    wall_post = bm.posterior(beside)
    assert np.argmax(wall_post) == loc(0, 2)          # the published map: the goal, met
    q = pair_goal_table(pred.table_, ball_pushing_goal())
    assert np.argmax(action_distribution(wall_post, q)) == 1          # drive on into the wall
    ball_post = bm.location_posterior("ball_pushing", beside)
    assert np.argmax(ball_post) // 3 - 5 < 0                           # the ball on the left
    assert np.argmax(bm.action_distribution("ball_pushing", ball_post)) == 2   # turn left
    # The other behaviours keep the wall's location.
    np.testing.assert_array_equal(bm.location_posterior("wall_left", beside), wall_post)
    ahead = _world_with((2.0 + 0.24 + 0.06, 2.0), 9.0).proximity(np.array([2.0, 2.0, 0.0]))
    wall = _world_with((0.0, -4.0), 2.24).proximity(np.array([2.0, 2.0, 0.0]))
    assert bm.object_posterior(ahead) > 0.99 and bm.object_posterior(wall) < 0.01
    assert np.argmax(bm.location_posterior("ball_pushing", ahead)) == loc(0, 2)
    # A ball lights fewer sensors than a wall at the same place.
    assert (ahead > 100).sum() < (wall > 100).sum()
    back = BMProx.from_json(bm.to_json())
    np.testing.assert_array_equal(back.location_posterior("ball_pushing", beside), ball_post)
    assert BMProx.from_json(BMProx(bm.sensor, pred, 0.7).to_json()).ball_sensor is None
    with pytest.raises(ValueError, match="ball sensor"):
        BMProx(bm.sensor, pred, 0.7).object_posterior(beside)


def test_pinned_at_a_wall_the_ball_beside_is_located_only_with_the_wall_in_the_model(placements):
    """Issue 9 (s8), the 60-s ball-pushing failures traced: the ball rolled along the wall to
    ≈ 50° on the left, the robot pressed against the wall at 16.3 cm (closer than any
    placement), heading 6-13°. The ball's model alone reads the wall's readings as the ball at
    (Dir +1, Prox 2) and turns right, away from the ball, whether or not the sensors pressed
    onto the wall read it. With ``ball_with_wall`` (each sensor the nearer of the ball and a
    wall, the wall's location marginalised) and the pressed sensors reading the wall, the
    ball is on the left and the answer turns to it; a ball alone ahead is located as before."""
    import dataclasses
    import math

    from pipeline.sim.koala import KoalaWorld, record_ball_placements
    from pipeline.sim.koala_scenario import parse_koala_scenario

    X, y = placements
    Xb, yb = record_ball_placements(12, np.random.default_rng(3))
    pred = TransitionCPT(alpha=1e-9).fit(np.c_[np.arange(36).repeat(3), np.tile(np.arange(3), 36)],
                                         np.argmax(_rotation_table().reshape(108, 36), axis=1))
    bm = BMProx(GaussianSensorModel().fit(X, y), pred, dt=0.7,
                ball_sensor=GaussianSensorModel().fit(Xb, yb))
    both = dataclasses.replace(bm, ball_with_wall=True)

    def world(ball: tuple[float, float], pressed: bool, seed: int) -> KoalaWorld:
        scenario = parse_koala_scenario({"wall": [{"points": [[4.0, -5.0], [4.0, 5.0]],
                                                   "surface": "wood", "height": 0.4}],
                                         "ball": {"position": list(ball), "radius": 0.06}}, "t")
        return KoalaWorld(scenario, np.random.default_rng(seed), pressed_reads_surface=pressed)

    for heading in (6.0, 9.0, 13.0):
        pose = np.array([4.0 - 0.163, 2.0, math.radians(heading)])
        dx = 4.0 - 0.06 - pose[0]
        ball = (3.94, 2.0 + math.sqrt(0.22 ** 2 - dx ** 2))   # touching the robot and the wall
        for seed in range(2):
            for pressed in (False, True):
                post = bm.location_posterior("ball_pushing", world(ball, pressed, seed)
                                             .proximity(pose))
                assert np.argmax(post) == loc(1, 2)                      # on the right: wrong
                assert np.argmax(bm.action_distribution("ball_pushing", post)) == 0
            post = both.location_posterior("ball_pushing", world(ball, True, seed).proximity(pose))
            assert np.argmax(post) // 3 - 5 < 0 and np.argmax(post) % 3 == 2   # left, close
            assert np.argmax(both.action_distribution("ball_pushing", post)) == 2  # turn left
    ahead = world((2.0 + 0.24 + 0.06, 2.0), True, 0).proximity(np.array([2.0, 2.0, 0.0]))
    assert np.argmax(both.location_posterior("ball_pushing", ahead)) == loc(0, 2)
    np.testing.assert_array_equal(both.location_posterior("wall_left", ahead),
                                  bm.location_posterior("wall_left", ahead))
    back = BMProx.from_json(both.to_json())
    assert back.ball_with_wall and "ball_with_wall" not in json.loads(bm.to_json())
    np.testing.assert_allclose(back.location_posterior("ball_pushing", ahead),
                               both.location_posterior("ball_pushing", ahead), atol=1e-12)


def test_avoidance_progress_goal_turns_away_where_the_cells_goal_is_flat(transitions):
    """Issue 9: with the obstacle dead ahead at Prox 1 no action reaches |Dir| ≥ 2 in one dt,
    and a wall abeam at Prox 2 counted safe let the robot drive on beside it; the progress goal
    (safe, or farther / turned away within dt) makes both answers turn away."""
    lt, a, lt1 = transitions
    table = GaussianTransition().fit(np.c_[lt, a], lt1).table_
    goal = behaviour_goals("avoidance", "progress")[1]
    assert goal.shape == (36, 36)
    assert goal[loc(0, 1), loc(1, 1)] == 1.0 and goal[loc(0, 1), loc(0, 1)] == 0.0
    assert goal[loc(-3, 2), loc(-4, 2)] == 1.0 and goal[loc(-3, 2), loc(-3, 2)] == 0.0
    assert goal[loc(6, 2), loc(6, 2)] == 1.0 and goal[:, loc(5, 0)].all()  # behind; far
    pair = pair_goal_table(table, goal)
    flat = goal_table(table, behaviour_goals("avoidance")[1])
    ahead = action_distribution(np.eye(36)[loc(0, 1)], pair)
    assert ahead[1] < 0.35 * min(ahead[0], ahead[2]) and abs(ahead[0] - ahead[2]) < 0.05
    # A wall abeam on the left at Prox 2: Rot −1 (a right turn) puts it behind; the cells goal
    # finds driving on as good as turning away.
    abeam = action_distribution(np.eye(36)[loc(-3, 2)], pair)
    old = action_distribution(np.eye(36)[loc(-3, 2)], flat)
    assert abeam[0] > 0.7 and abeam[0] > 3 * abeam[1] and abs(old[0] - old[1]) < 0.1
    with pytest.raises(ValueError, match="unknown avoidance_goal 'x'"):
        behaviour_goals("avoidance", "x")


def assert_answers_equal_pgmpy(bm: BMProx, behaviour: str, X: np.ndarray,
                               rows: tuple[int, ...] = (3, 200, 400)) -> None:
    """The behaviour's table answer at recorded readings equals pgmpy's inference on the map's
    network with the same soft evidence and the goal chosen by the current Prox."""
    for r in rows:
        ll = bm.sensor.log_likelihood(X[r][None])[0]
        post = bm.posterior(X[r])
        goal = bm.goals(behaviour)[bm.current_prox(post)]
        model = map_network(bm.prediction.table_, np.exp(ll - ll.max()), goal)
        np.testing.assert_allclose(bm.action_distribution(behaviour, post),
                                   pgmpy_action_distribution(model), atol=1e-12, rtol=0)


def assert_goal_choice_survives_json(bm: BMProx, choice: str, behaviour: str) -> None:
    """A map built with the goal choice "progress" reads back with it and the same tables; a
    model written before the choice existed reads as the published cells goal."""
    back = BMProx.from_json(bm.to_json())
    assert getattr(back, choice) == "progress"
    np.testing.assert_array_equal(back.tables[behaviour], bm.tables[behaviour])
    old = json.loads(bm.to_json())
    del old[choice]
    assert getattr(BMProx.from_json(json.dumps(old)), choice) == "cells"


def test_progress_goal_answers_equal_pgmpy_and_survive_json(placements, transitions):
    X, y = placements
    lt, a, lt1 = transitions
    bm = BMProx(GaussianSensorModel().fit(X, y),
                GaussianTransition().fit(np.c_[lt, a], lt1), dt=0.7, avoidance_goal="progress")
    assert_answers_equal_pgmpy(bm, "avoidance", X)
    assert_goal_choice_survives_json(bm, "avoidance_goal", "avoidance")


def test_wall_progress_goal_turns_back_to_a_wall_lost_out_of_range(placements, transitions):
    """Issue 9 (s8): the follower's cell (Dir -2 at Prox 1 from Prox 0) is out of one dt's
    reach from a wall lost behind-left (Dir -4, Prox 0); the progress goal (the cell, or the Dir
    offset and |Prox - 1| no larger, one smaller) answers "turn back towards it" (Rot +1 for the
    left follower, its mirror image for the right one), equal to pgmpy, and survives JSON."""
    X, y = placements
    lt, a, lt1 = transitions
    bm = BMProx(GaussianSensorModel().fit(X, y), GaussianTransition().fit(np.c_[lt, a], lt1),
                dt=0.7, wall_goal="progress")
    goal = bm.goals("wall_left")[0]
    assert goal.shape == (36, 36) and goal[:, loc(-2, 1)].all()
    assert goal[loc(-4, 0), loc(-3, 0)] == 1.0 and goal[loc(-4, 0), loc(-4, 1)] == 1.0
    assert goal[loc(-4, 0), loc(-5, 0)] == 0.0 and goal[loc(-4, 0), loc(-4, 0)] == 0.0
    assert goal[loc(-4, 1), loc(-3, 2)] == 0.0  # Dir nearer, Prox off the target's
    at_target = bm.goals("wall_left")[1][loc(-3, 1)]
    assert at_target.sum() == 1.0 and at_target[loc(-3, 1)] == 1.0  # there: only staying
    np.testing.assert_array_equal(bm.goals("wall_right")[0][loc(4, 0)],
                                  goal[loc(-4, 0)].reshape(12, 3)[(np.arange(12) * -1 + 10)
                                                                  % 12].reshape(-1))
    left = known_location_table(bm.tables["wall_left"][0])[loc(-4, 0)]
    right = known_location_table(bm.tables["wall_right"][0])[loc(4, 0)]
    assert np.argmax(left) == 2 and np.argmax(right) == 0, (left, right)
    assert_answers_equal_pgmpy(bm, "wall_left", X)
    assert_goal_choice_survives_json(bm, "wall_goal", "wall_right")
    with pytest.raises(ValueError, match="unknown wall_goal 'x'"):
        behaviour_goals("wall_left", wall_goal="x")


def test_decide_draws_as_published_or_takes_the_argmax_keeping_a_tied_held_action():
    p = np.array([0.2, 0.3, 0.5])
    draws = [decide(p, np.random.default_rng(4)) for _ in range(1)]
    assert draws == [int(np.random.default_rng(4).choice(3, p=p))]  # the same stream as before
    rng = np.random.default_rng(0)
    assert {decide(p, rng, "argmax", held=0) for _ in range(20)} == {2}
    tied = np.array([0.49, 0.02, 0.49])
    assert {decide(tied, rng, "argmax", held=2) for _ in range(20)} == {2}
    assert {decide(tied, rng, "argmax", held=1) for _ in range(50)} == {0, 2}
    near = np.array([0.47, 0.06, 0.47 + 1e-3])
    assert decide(near, rng, "argmax", held=0) == 2
    assert decide(near, rng, "argmax", held=0, tie=0.01) == 0
    with pytest.raises(ValueError, match="unknown decision rule 'best'"):
        decide(p, rng, "best")
