"""The bayes_maps stage at a tiny size: it runs, its numbers are where the report expects them,
the table answers match pgmpy, and the same seed gives the same artifact."""

from __future__ import annotations

import json

import pytest

from pipeline.io.artifacts import to_json
from pipeline.params import ParamsError, build
from pipeline.viz.bayesmap_report import (
    DT_CURVE_PNG,
    TRAJECTORIES_PNG,
    bayesmap_figures,
    bayesmap_fragment,
)
from stages import bayes_maps

TINY = {"placements_per_location": 4, "test_placements_per_location": 2, "random_minutes": 0.5,
        "max_lag": 8, "behaviour_runs": 1, "behaviour_steps": 25, "wall_steps": 25,
        "pgmpy_checks": 1}


@pytest.fixture(scope="module")
def tiny_result():
    params = build(bayes_maps.Params, TINY, "test [bayes_maps]")
    return params, bayes_maps.run({}, params)


def test_stage_outputs_and_checks(tiny_result):
    _params, out = tiny_result
    bm = out["bayes_maps"]["bm_prox"]
    assert set(bm["behaviours"]) == set(bayes_maps.BEHAVIOURS)
    assert len(bm["dt"]["curve"]) == 8
    assert bm["dt"]["chosen_lag"] == bm["dt"]["best_lag"]
    assert bm["pgmpy_check"]["max_abs_diff_perception"] <= 1e-12
    assert bm["pgmpy_check"]["max_abs_diff_known_location"] <= 1e-12
    assert bm["prediction"]["cpt_max_abs_diff_vs_pgmpy_learner"] <= 1e-12
    assert out["bayesmap_prox_model"]["format"] == "BMProx/1"
    # Issue 9: the exported model carries the goals and the decision the followers are judged
    # with here, so every consumer's loop drives the same way (controller.Controller).
    assert _params.wall_goal == "progress" == out["bayesmap_prox_model"]["wall_goal"]
    assert out["bayesmap_prox_model"]["decision"] == bayes_maps.decision_settings(
        _params).to_dict() == bm["exported_decision"]
    # The object in ball pushing's location: a ball sensor model, checked on fresh placements.
    ball = bm["sensor_model"]["ball"]
    assert "ball_sensor" in out["bayesmap_prox_model"] and ball["n_test"] == 36 * 2
    assert ball["object_accuracy_ball_prox_1_2"] > 0.8
    assert ball["object_accuracy_wall_prox_1_2"] > 0.8


def test_stage_is_deterministic_under_its_seed(tiny_result):
    params, out = tiny_result
    again = bayes_maps.run({}, params)
    strip = lambda r: {k: v for k, v in r["bm_prox"].items() if k != "pgmpy_check"}  # noqa: E731
    assert to_json(strip(again["bayes_maps"])) == to_json(strip(out["bayes_maps"]))


def test_report_fragment_shows_the_curve_and_the_headline_numbers(tiny_result):
    _params, out = tiny_result
    result = json.loads(to_json(out["bayes_maps"]))
    html, metrics = bayesmap_fragment(result)
    assert f'src="figures/{DT_CURVE_PNG}"' in html and "I(L" in html and "ball_pushing" in html
    png = bayesmap_figures(result)[DT_CURVE_PNG]
    assert png.startswith(b"\x89PNG") and png == bayesmap_figures(result)[DT_CURVE_PNG]
    # One run of each behaviour: its path in the room, drawn from the stage's result.
    assert f'src="figures/{TRAJECTORIES_PNG}"' in html
    traj = result["bm_prox"]["trajectories"]
    assert set(traj) == set(bayes_maps.BEHAVIOURS) and traj["ball_pushing"]["ball"]
    assert traj["avoidance"]["ball"] is None and len(traj["avoidance"]["xy"]) == 25 // 2 + 1
    assert traj["wall_left"]["success"] == result["bm_prox"]["behaviours"]["wall_left"][
        "runs"][0]["success"]
    png = bayesmap_figures(result)[TRAJECTORIES_PNG]
    assert png.startswith(b"\x89PNG") and png == bayesmap_figures(result)[TRAJECTORIES_PNG]
    assert metrics["bm_prox.dt_s"] == out["bayes_maps"]["bm_prox"]["dt"]["chosen_dt_s"]
    assert 0.0 <= metrics["bm_prox.ball_pushing.success_rate"] <= 1.0


def test_bad_params_are_rejected_with_the_key():
    with pytest.raises(ParamsError, match="behaviour_stepz"):
        build(bayes_maps.Params, {"behaviour_stepz": 3}, "params.toml [bayes_maps]")
    with pytest.raises(ParamsError, match="no Koala scenario 'nowhere'"):
        build(bayes_maps.Params, {"room": "nowhere"}, "params.toml [bayes_maps]")


def test_map_seeds_rerun_every_behaviour_with_another_learned_map(tiny_result):
    params = build(bayes_maps.Params, {**TINY, "map_seeds": [1]}, "test [bayes_maps]")
    out = bayes_maps.run({}, params)["bayes_maps"]["bm_prox"]
    row = out["map_seeds"]["1"]
    assert set(row) == {"dt_s", *bayes_maps.BEHAVIOURS}
    assert all(0 <= row[b]["successes"] <= row[b]["n_runs"] == 1 for b in bayes_maps.BEHAVIOURS)
    assert tiny_result[1]["bayes_maps"]["bm_prox"]["map_seeds"] == {}


def test_the_location_filter_needs_the_action_held_for_dt():
    """The filter's motion step is the prediction term, P(L_t+dt | L_t, A held for dt): with
    the action redrawn every control step it would predict the wrong interval."""
    with pytest.raises(ParamsError, match="filter_location needs hold_for_dt"):
        build(bayes_maps.Params, {**TINY, "hold_for_dt": False}, "test [bayes_maps]")
    with pytest.raises(ParamsError, match="filter_mix"):
        build(bayes_maps.Params, {**TINY, "filter_mix": 0.0}, "test [bayes_maps]")
    build(bayes_maps.Params, {**TINY, "hold_for_dt": False, "filter_location": False},
          "test [bayes_maps]")


def test_the_decision_params_are_checked():
    with pytest.raises(ParamsError, match="argmax_behaviours: unknown \\['avoid'\\]"):
        build(bayes_maps.Params, {**TINY, "argmax_behaviours": ["avoid"]}, "test [bayes_maps]")
    with pytest.raises(ParamsError, match="argmax_min_prox"):
        build(bayes_maps.Params, {**TINY, "argmax_min_prox": 3}, "test [bayes_maps]")
    with pytest.raises(ParamsError, match="avoidance_goal"):
        build(bayes_maps.Params, {**TINY, "avoidance_goal": "nowhere"}, "test [bayes_maps]")
    with pytest.raises(ParamsError, match="wall_goal"):
        build(bayes_maps.Params, {**TINY, "wall_goal": "nowhere"}, "test [bayes_maps]")
    with pytest.raises(ParamsError, match="wall_argmax_min_prox"):
        build(bayes_maps.Params, {**TINY, "wall_argmax_min_prox": 3}, "test [bayes_maps]")
    with pytest.raises(ParamsError, match="pressed_behaviours: unknown \\['ball'\\]"):
        build(bayes_maps.Params, {**TINY, "pressed_behaviours": ["ball"]}, "test [bayes_maps]")


@pytest.fixture(scope="module")
def learned_map():
    params = build(bayes_maps.Params, {}, "test [bayes_maps]")
    bm, drive, *_, lag = bayes_maps._learn(params, 0)
    return params, bm, drive, lag


def test_avoidance_turns_away_from_a_wall_dead_ahead_and_a_corner(learned_map):
    """Issue 9: the stage's own avoidance policy (the progress goal, the argmax near an
    obstacle) started at Prox 1 facing a wall head-on (±10°), or facing a corner, never touches
    it over 10 s, under 5 run seeds each."""
    import math

    import numpy as np

    from pipeline.sim.koala import KoalaWorld
    from pipeline.sim.koala_runs import run_policy, touching
    from pipeline.sim.koala_scenario import load_koala_scenario

    params, bm, drive, lag = learned_map
    starts = [(0.34, 1.0, math.pi + math.radians(off)) for off in (-10, 0, 10)]
    starts.append((0.42, 0.42, math.radians(225.0)))  # the room's corner at (0, 0)
    for pose in starts:
        for seed in range(5):
            rng = np.random.default_rng(seed)
            world = KoalaWorld(load_koala_scenario(params.room), rng, pose=np.array(pose))
            log = run_policy(world, bayes_maps.behaviour_policy(params, bm, "avoidance", lag,
                                                               rng), 100, drive)
            assert not touching(log).any(), (pose, seed)
            assert log.distance.min() > 0.16 and np.ptp(log.poses[:, 0]) > 0.05


def test_the_wall_followers_argmax_drives_on_to_a_wall_from_a_start_facing_away(learned_map):
    """Issue 9 (s8): make all's failing right wall-following run started 0.51 m from the wall
    facing away; the drawn seek phase (0.76 / 0.12 / 0.12) wandered 30 s without a wall in
    range. The followers' argmax (from Prox 0) drives straight on while nothing is perceived,
    and has the wall in its band within the run under every run seed."""
    import dataclasses

    import numpy as np

    from pipeline.evaluation.koala_behaviours import measure
    from pipeline.sim.koala import KoalaWorld
    from pipeline.sim.koala_runs import run_policy
    from pipeline.sim.koala_scenario import load_koala_scenario

    params, bm, drive, lag = learned_map
    assert "wall_right" in params.argmax_behaviours and params.wall_argmax_min_prox == 0
    start = np.array([1.33, 0.51, 1.79])
    turned_while_seeking = {}
    for rule, which in (("argmax", params.argmax_behaviours), ("draw", ("avoidance",))):
        p = dataclasses.replace(params, argmax_behaviours=which)
        turned_while_seeking[rule] = 0
        for seed in range(5):
            rng = np.random.default_rng(seed)
            world = KoalaWorld(load_koala_scenario(p.room), rng, pose=start.copy())
            log = run_policy(world, bayes_maps.behaviour_policy(p, bm, "wall_right", lag, rng),
                             p.wall_steps, drive)
            seeking = np.cumsum(log.location % 3 > 0) == 0  # nothing within range yet
            turned_while_seeking[rule] += int((log.actions[seeking] != 1).sum())
            if rule == "argmax":
                assert measure("wall_right", log)["steps_to_wall"] < p.wall_steps, seed
    assert turned_while_seeking["argmax"] == 0 < turned_while_seeking["draw"]


def test_the_ball_pushing_hall_has_more_floor_ahead_than_a_full_size_run_can_push():
    """The configured ball-pushing scenario must leave the ball free for the whole run at the
    full size: a run (at most v x steps x dt of travel, the ball ahead of the body) ends before
    the ball reaches a wall; the 4 x 4 m room does not (its far wall 2.7 m from the ball)."""
    import math

    import numpy as np

    from pipeline.params import read_toml
    from pipeline.sim.koala_scenario import load_koala_scenario

    table = read_toml("params.toml")["bayes_maps"]
    params = build(bayes_maps.Params, {k: v for k, v in table.items() if k != "full"},
                   "params.toml [bayes_maps]")
    steps = table["full"]["behaviour_steps"]
    travel = params.v * steps * params.control_dt

    def free_floor(name: str) -> float:
        sc = load_koala_scenario(name)
        ball = np.asarray(sc.ball[:2])
        walls = np.asarray(sc.segments)
        # Nearest wall from the ball along any heading within ±20° of the start's (twice the
        # starts' heading jitter, 10°): the floor the ball can be pushed over straight on.
        x0, y0 = walls[:, [0, 2]].min(), walls[:, [1, 3]].min()
        x1, y1 = walls[:, [0, 2]].max(), walls[:, [1, 3]].max()
        th = sc.start[2]
        reach = []
        for a in np.radians(np.linspace(-20, 20, 9)) + th:
            d = [(x1 - ball[0]) / math.cos(a) if math.cos(a) > 1e-9 else math.inf,
                 (y1 - ball[1]) / math.sin(a) if math.sin(a) > 1e-9 else math.inf,
                 (y0 - ball[1]) / math.sin(a) if math.sin(a) < -1e-9 else math.inf,
                 (x0 - ball[0]) / math.cos(a) if math.cos(a) < -1e-9 else math.inf]
            reach.append(min(d))
        return min(reach) - sc.ball[2]

    assert free_floor(params.ball_scenario) > travel
    assert free_floor("bm_ball") < travel
