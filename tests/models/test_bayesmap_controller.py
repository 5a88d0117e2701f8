"""BM_prox's one closed-loop controller (issue 9): it decides as bayes_maps' policy did before
it moved there, its settings travel with the model JSON, a model without them drives the loop
every consumer ran before (drawn, unfiltered), and the stage's loop follows a board steadier
than the published one."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from pipeline.models.bayesmap.controller import (
    PUBLISHED,
    Controller,
    DecisionSettings,
    hold_steps,
    with_loop,
)
from pipeline.models.bayesmap.inversion import decide
from pipeline.models.bayesmap.prox_map import BMProx
from pipeline.params import build
from stages import bayes_maps


@pytest.fixture(scope="module")
def learned_map():
    params = build(bayes_maps.Params, {}, "test [bayes_maps]")
    bm, drive, *_, lag = bayes_maps._learn(params, 0)
    return params, bm, drive, lag


def _old_policy(params, bm, b: str, hold: int, rng: np.random.Generator):
    """bayes_maps.behaviour_policy as it was before the controller (commit be3420e), verbatim
    but for the argmax rule's lookup (``bayes_maps._argmax_min_prox``, unchanged)."""
    state = {"k": 0, "a": 1, "p": 1.0 / 3.0, "found": not params.wall_seek, "prior": None}

    def policy(readings: np.ndarray) -> tuple[int, float]:
        if state["k"] % hold == 0:
            post = bm.location_posterior(b, readings, state["prior"])
            prox = bm.current_prox(post)
            state["found"] = state["found"] or prox > 0
            p = bm.action_distribution(b, post, seek=not state["found"])
            min_prox = bayes_maps._argmax_min_prox(params, b)
            rule = "argmax" if min_prox is not None and prox >= min_prox else "draw"
            state["a"] = decide(p, rng, rule, state["a"], params.argmax_tie)
            state["p"] = float(p[state["a"]])
            if params.filter_location and b in params.filter_behaviours:
                state["prior"] = bm.predict_location(post, state["a"], params.filter_mix)
        state["k"] += 1
        return state["a"], state["p"]

    return policy


@pytest.mark.parametrize("variant", [
    {},                                                          # the stage's loop
    {"argmax_behaviours": [], "filter_location": False, "wall_seek": False},   # all drawn
    {"filter_behaviours": ["wall_left", "wall_right", "avoidance", "ball_pushing"],
     "argmax_min_prox": 2, "wall_argmax_min_prox": None, "argmax_tie": 0.0},
])
def test_the_controller_decides_as_the_old_bayes_maps_policy(learned_map, variant):
    """In closed loop from the same starts under the same seeds, every behaviour's actions,
    their probabilities and the poses equal the old policy's, for the stage's settings and two
    others (drawn everywhere; everything filtered, the argmax only at Prox 2, no tie)."""
    from pipeline.sim.koala import KoalaWorld
    from pipeline.sim.koala_runs import run_policy
    from pipeline.sim.koala_scenario import load_koala_scenario

    params, bm, drive, lag = learned_map
    params = dataclasses.replace(params, **{k: tuple(v) if isinstance(v, list) else v
                                            for k, v in variant.items()})
    starts = {"ball_pushing": None, "wall_left": (1.33, 0.51, 1.79),
              "wall_right": (1.0, 0.6, 0.3), "avoidance": (0.34, 1.0, math.pi)}
    turned = 0
    for b in bayes_maps.BEHAVIOURS:
        scenario = params.ball_scenario if b == "ball_pushing" else params.room
        for seed in (0, 1):
            logs = []
            for make in (_old_policy, bayes_maps.behaviour_policy):
                rng = np.random.default_rng(seed)
                sc = load_koala_scenario(scenario)
                pose = np.array(sc.start if starts[b] is None else starts[b], dtype=float)
                world = KoalaWorld(sc, rng, pose=pose)
                logs.append(run_policy(world, make(params, bm, b, lag, rng), 120, drive))
            old, new = logs
            np.testing.assert_array_equal(new.actions, old.actions)
            np.testing.assert_array_equal(new.probability, old.probability)
            np.testing.assert_array_equal(new.poses, old.poses)
            turned += int((old.actions != 1).sum())
    assert turned > 0  # the runs decide something: not a robot driving straight


def test_decision_settings_survive_json_and_old_json_loads_as_the_old_loop(learned_map):
    params, bm, _drive, _lag = learned_map
    settings = bayes_maps.decision_settings(params)
    assert settings.argmax_min_prox == {"wall_left": 0, "wall_right": 0, "avoidance": 1}
    assert settings.filter_behaviours == params.filter_behaviours and settings.seek
    assert bm.decision == settings
    back = BMProx.from_json(bm.to_json())
    assert back.decision == settings and back.wall_goal == bm.wall_goal
    assert DecisionSettings.from_dict(json.loads(json.dumps(settings.to_dict()))) == settings
    # A model written before the settings existed drives the old loop: drawn, unfiltered.
    old = json.loads(bm.to_json())
    del old["decision"]
    legacy = BMProx.from_json(json.dumps(old))
    assert legacy.decision == PUBLISHED
    assert PUBLISHED.argmax_min_prox == {} and PUBLISHED.filter_behaviours == ()
    readings = _readings_near_a_wall(params)
    ctl = Controller(legacy, "wall_left", np.random.default_rng(3))
    ref_rng = np.random.default_rng(3)
    for r in readings:
        ctl.decide(r)
        post = legacy.posterior(r)
        assert ctl.prior is None
        np.testing.assert_array_equal(ctl.posterior, post)
        p = legacy.action_distribution("wall_left", post, seek=not ctl.found)
        assert ctl.action == int(ref_rng.choice(3, p=p))


def _readings_near_a_wall(params, n: int = 30) -> list[np.ndarray]:
    from pipeline.sim.koala import KoalaWorld
    from pipeline.sim.koala_scenario import load_koala_scenario

    world = KoalaWorld(load_koala_scenario(params.room), np.random.default_rng(0),
                       pose=np.array([0.4, 1.0, math.pi / 2]))
    out = []
    for _ in range(n):
        out.append(world.proximity())
        world.step(0.08, 0.3, 0.1)
    return out


def test_bad_settings_are_rejected_naming_the_setting():
    with pytest.raises(ValueError, match="unknown behaviours"):
        DecisionSettings(filter_behaviours=("wall_up",))
    with pytest.raises(ValueError, match="argmax_min_prox"):
        DecisionSettings(argmax_min_prox={"avoidance": 3})
    with pytest.raises(ValueError, match="argmax_tie"):
        DecisionSettings(argmax_tie=1.0)
    with pytest.raises(ValueError, match="prox_loop"):
        with_loop(None, "mine")
    assert hold_steps(0.7, 0.1) == 7 and hold_steps(0.02, 0.1) == 1


def _follow(bm, seed: int, env: str = "E0") -> list:
    from pipeline.evaluation.koala_interaction import follow_and_observe
    from pipeline.models.bayesmap.interaction import lum_sectors
    from pipeline.sim.koala import SENSOR_ANGLES_DEG
    from pipeline.sim.koala_runs import Drive

    steady: list = []
    follow_and_observe(bm, env, np.random.default_rng(seed), 120, 2, 0.5, Drive(),
                       lum_sectors(np.asarray(SENSOR_ANGLES_DEG)), hold_steps(bm.dt, 0.1),
                       steadiness=steady)
    return steady


def test_published_loop_of_the_recognition_runs_is_the_old_one(learned_map):
    """follow_and_observe on the published loop without seeking equals the loop it ran before
    the controller (the unfiltered posterior, the cells goal, the action drawn), step by step."""
    from pipeline.evaluation.koala_interaction import follow_and_observe
    from pipeline.models.bayesmap.interaction import lum_sectors
    from pipeline.sim.koala import SENSOR_ANGLES_DEG
    from pipeline.sim.koala_runs import Drive

    _params, bm, _drive, _lag = learned_map
    published = with_loop(bm, "published", seek=False)
    assert published.wall_goal == "cells" and published.decision.argmax_min_prox == {}
    cells = dataclasses.replace(bm, wall_goal="cells")
    sectors = lum_sectors(np.asarray(SENSOR_ANGLES_DEG))
    hold = hold_steps(bm.dt, 0.1)
    for seed in range(3):
        trace: dict = {}
        follow_and_observe(published, "H0", np.random.default_rng(seed), 60, 2, 0.5, Drive(),
                           sectors, hold, trace)
        for k in range(0, 60, hold):  # the old loop's decisions on the same readings
            post = cells.posterior(trace["ir"][k])
            np.testing.assert_array_equal(trace["belief"][k], post)
            p = cells.action_distribution("wall_left", post)
            np.testing.assert_allclose(trace["action_distribution"][k], p, rtol=0, atol=0)


def test_the_stage_loop_follows_the_board_steadier_than_the_published_one(learned_map):
    """The progress goal with the argmax (the model's loop) against the published cells goal
    drawn, on the same placements along E0's board: the heading to the board spreads less and
    the robot turns less, the board staying in the band."""
    _params, bm, _drive, _lag = learned_map
    rows = {}
    for loop in ("model", "published"):
        map_ = with_loop(bm, loop, seek=False)
        rows[loop] = np.asarray([r for s in range(4) for r in _follow(map_, 10 + s)],
                                dtype=np.float64)
    spread = {k: np.degrees(v[:, 0].std()) for k, v in rows.items()}
    turning = {k: v[:, 2].mean() for k, v in rows.items()}
    assert spread["model"] < spread["published"], spread
    assert turning["model"] < turning["published"], turning
    assert rows["model"][:, 1].mean() > 0.9


def test_placement_prior_puts_the_wall_abeam_on_the_followers_side():
    from pipeline.models.bayesmap.controller import placement_prior
    from pipeline.models.bayesmap.prox_map import loc

    left, right = placement_prior("wall_left", 0.02), placement_prior("wall_right", 0.02)
    assert left.sum() == pytest.approx(1.0) and right.sum() == pytest.approx(1.0)
    assert left.min() > 0.0  # readings that say otherwise can still win
    assert left[loc(-3, 1)] == left.max() and right[loc(3, 1)] == right.max()
    assert left[loc(3, 1)] == left.min() and left[loc(-3, 2)] == left.min()
    with pytest.raises(ValueError, match="wall follower"):
        placement_prior("avoidance", 0.02)


def _placed_run(bm, placed: bool, behaviour: str = "wall_left", seed: int = 0) -> np.ndarray:
    """Wall following beside E1's board (y 2.5, x 2.5-7) from the start traced in issue 9
    (s9): 0.40 m from it (the sensors reach ~0.38 m), heading 5 degrees away; the left
    follower heading +x, the right one -x (the board on its right); the true distance."""
    from pipeline.models.bayesmap.controller import placement_prior
    from pipeline.sim.koala import KoalaWorld
    from pipeline.sim.koala_runs import Drive
    from pipeline.sim.koala_scenario import load_koala_scenario

    drive, hold = Drive(), hold_steps(bm.dt, 0.1)
    pose = (np.array([3.5, 2.5 - 0.40, -math.radians(5.0)]) if behaviour == "wall_left"
            else np.array([6.0, 2.5 - 0.40, math.pi + math.radians(5.0)]))
    world = KoalaWorld(load_koala_scenario("env_E1"), np.random.default_rng(seed), pose=pose)
    controller = Controller(bm, behaviour, np.random.default_rng(seed))
    if placed:
        controller.place(placement_prior(behaviour, controller.settings.filter_mix))
    distance = []
    for k in range(200):
        if k % hold == 0:
            controller.decide(world.proximity())
        world.step(drive.v, (controller.action - 1) * drive.omega, drive.dt)
        distance.append(world.nearest_obstacle()[0])
    return np.asarray(distance)


@pytest.mark.parametrize("behaviour", ["wall_left", "wall_right"])
def test_a_follower_placed_at_the_edge_of_reach_heading_away_keeps_the_board(learned_map,
                                                                              behaviour):
    """Seeking (the map not told where it was placed) drives on and drifts off a board it
    never perceived; placed, the location starts abeam and the follower turns to the board."""
    _params, bm, _drive, _lag = learned_map
    seeking, placed = _placed_run(bm, False, behaviour), _placed_run(bm, True, behaviour)
    assert seeking[-20:].min() > 0.45
    assert np.all((placed[-50:] > 0.25) & (placed[-50:] < 0.45)), placed[-50:]


def test_settings_missing_a_key_load_with_its_published_default():
    settings = DecisionSettings(filter_behaviours=("wall_left",),
                                argmax_min_prox={"wall_left": 0}, argmax_tie=0.05)
    full = settings.to_dict()
    assert DecisionSettings.from_dict(full) == settings
    partial = {k: v for k, v in full.items() if k != "argmax_tie"}
    loaded = DecisionSettings.from_dict(partial)
    assert loaded.argmax_tie == PUBLISHED.argmax_tie
    assert loaded.filter_behaviours == ("wall_left",)


def test_an_unknown_prox_loop_in_params_is_rejected_naming_the_key():
    from pipeline.params import ParamsError
    from stages import bayes_arena, bayes_light, bayes_recognition

    for stage in (bayes_recognition, bayes_arena, bayes_light):
        with pytest.raises(ParamsError, match=r"prox_loop"):
            build(stage.Params, {"prox_loop": "mine"}, f"[{stage.STAGE.name}]")
