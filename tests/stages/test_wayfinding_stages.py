"""The wayfinding stages end to end at a tiny size: classifiers -> live test, policies ->
closed loop; what each artifact holds, and the params checks."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.models.tree_json import TreeTable
from pipeline.params import ParamsError
from stages import (
    wayfinding_classifiers,
    wayfinding_closed_loop,
    wayfinding_live_test,
    wayfinding_policies,
)


@pytest.fixture(scope="module")
def classifier_outputs() -> dict:
    params = wayfinding_classifiers.Params(n_batches=1, lanes=12, duration_s=6.0, n_folds=3,
                                           n_estimators=3, camera_estimators=5, inner_folds=2)
    return json.loads(json.dumps(wayfinding_classifiers.run({}, params)))


@pytest.fixture(scope="module")
def classifiers(classifier_outputs) -> dict:
    return classifier_outputs["wayfinding_classifiers"]


@pytest.fixture(scope="module")
def policies() -> dict:
    params = wayfinding_policies.Params(robots=4, episodes=1, episode_s=5.0, eval_robots=4)
    return json.loads(json.dumps(wayfinding_policies.run({}, params)["wayfinding_policies"]))


def test_classifiers_are_validated_by_run_and_stored_as_tables(classifiers):
    recall = classifiers["danger"]["per_class_recall"]
    assert recall["avoidance_needed"] is not None and recall["avoidance_needed"] > 0.8
    assert classifiers["kind"]["n_moving"] > 0 and classifiers["kind"]["n_static"] > 0
    kind = TreeTable(classifiers["models"]["kind"])
    assert len(kind.feature_names) == 1 + 4 * len(classifiers["lags"])
    left = TreeTable(classifiers["models"]["danger"]["left"])
    assert set(left.classes_.tolist()) <= set(range(5))


def test_camera_models_are_scored_beside_the_laser_on_the_same_rows(classifier_outputs):
    camera = classifier_outputs["wayfinding_camera"]
    methods = {"laser", "camera", "average", "weighted", "stacked", "camera_depth",
               "camera_random_split", "view_state"}
    assert set(camera["scan"]) == methods
    support = {m: s["support"] for m, s in camera["scan"].items()}
    assert all(v == support["laser"] for v in support.values())
    assert sum(support["laser"].values()) == camera["n_rows"]
    for side in ("left", "right"):
        scores = camera["sides"][side]
        assert set(scores) == methods
        # the labels are the laser's own states: its trees re-learn thresholds
        assert scores["laser"]["accuracy"] > 0.95
        # the image alone, a 54-degree view of a 180-degree state, is worse but not blind:
        # its mean recall over the four states beats one state for everything (0.25)
        assert scores["camera"]["accuracy"] < scores["laser"]["accuracy"]
        assert np.mean(list(scores["camera"]["recall"].values())) > 0.3
        assert scores["stacked"]["accuracy"] >= scores["camera"]["accuracy"]


def test_live_test_flags_collisions_before_contact(classifiers):
    params = wayfinding_live_test.Params(person_speeds=[0.8], angles_deg=[0.0],
                                         patrol_speeds=[0.3], meet_s=4.0)
    out = wayfinding_live_test.run({"wayfinding_classifiers": classifiers}, params)[
        "wayfinding_live_test"]
    assert out["n_encounters"] == 6
    collisions = [r for r in out["runs"] if r["trajectory"] == "collision"]
    assert len(collisions) == 2 and all(r["contact_s"] is not None for r in collisions)
    assert all(r["lead_s"] is not None and r["lead_s"] > 0 for r in collisions)
    assert all(r["contact_s"] is None for r in out["runs"] if r["trajectory"] == "safe")


def test_policies_are_q_tables_with_learning_curves(policies):
    assert set(policies["policies"]) == {"static", "moving", "both"}
    for table in policies["policies"].values():
        assert np.asarray(table["q"]).shape == (policies["n_obs"], len(policies["actions"]))
        assert len(table["curve"]) == 1
    assert set(policies["evaluation"]["static"]) == {"policy", "path_following"}


def test_closed_loop_gives_every_controller_and_people_kind_the_same_starts(classifiers,
                                                                           policies):
    params = wayfinding_closed_loop.Params(
        runs=2, max_s=3.0, scenarios={"second_room": {"goal": [2.8, 5.4]}, "clutter_room": {
            "goal": [8.4, 2.5], "file": "pipeline/planning/scenarios/clutter_room.toml"}})
    out = wayfinding_closed_loop.run({"wayfinding_classifiers": classifiers,
                                      "wayfinding_policies": policies}, params)[
        "wayfinding_closed_loop"]["results"]
    assert set(out["second_room"]) == {"reactive", "non_reactive"}
    assert set(out["clutter_room"]) == {"none"}  # no people: run once
    runs = [r for kinds in out.values() for ctrls in kinds.values() for r in ctrls.values()]
    assert len(runs) == 3 * 3
    room = [r for ctrls in out["second_room"].values() for r in ctrls.values()]
    assert all(r["starts"] == room[0]["starts"] for r in room)
    clutter = out["clutter_room"]["none"]
    assert set(clutter) == {"path_following", "scripted_safety", "learned_policies"}
    assert clutter["path_following"]["summary"]["n_runs"] == 2
    assert len(clutter["learned_policies"]["timeline"]) == 30
    assert {"t", "mode", "state", "action", "q"} <= set(clutter["learned_policies"]["timeline"][0])
    assert all(0.0 <= r["safety_share"] <= 1.0 for r in clutter["scripted_safety"]["runs"])
    assert "safety_share" not in clutter["path_following"]["runs"][0]


def test_the_people_kind_overrides_the_scenario_s_own():
    from pipeline.sim.scenario import load_scenario

    room = load_scenario("second_room")
    worlds = dict(wayfinding_closed_loop.people_worlds(room, ["reactive", "non_reactive"]))
    assert worlds["reactive"].people == "reactive"
    assert worlds["non_reactive"].people == "non_reactive"
    assert worlds["reactive"].movers == room.movers
    clutter = load_scenario(wayfinding_closed_loop.ROOT / "pipeline/planning/scenarios/"
                            "clutter_room.toml")
    assert [k for k, _ in wayfinding_closed_loop.people_worlds(clutter, ["reactive"])] == ["none"]


def test_closed_loop_params_are_checked():
    with pytest.raises(ParamsError, match="people"):
        wayfinding_closed_loop.Params(people=["curious"])
    with pytest.raises(ParamsError, match="safety"):
        wayfinding_closed_loop.Params(safety={"slow_factor": 2.0})
    with pytest.raises(ParamsError, match="controllers"):
        wayfinding_closed_loop.Params(controllers=["teleport"])
    with pytest.raises(ParamsError, match="goal"):
        wayfinding_closed_loop.Params(scenarios={"second_room": {"gaol": [1, 2]}})
    with pytest.raises(ParamsError, match="clearance"):
        wayfinding_closed_loop.Params(clearance_m=0.0)


def test_closed_loop_plans_with_the_danger_states_passing_clearance():
    from pipeline.planning.astar import passing_clearance

    assert wayfinding_closed_loop.Params().clearance_m == pytest.approx(passing_clearance(),
                                                                        abs=1e-4)


def test_recorded_tables_are_deterministic_given_the_seed():
    params = wayfinding_classifiers.Params(n_batches=1, lanes=4, duration_s=2.0)
    first = wayfinding_classifiers.record_table(params)
    again = wayfinding_classifiers.record_table(params)
    other = wayfinding_classifiers.record_table(wayfinding_classifiers.Params(
        n_batches=1, lanes=4, duration_s=2.0, seed=1))
    assert first.equals(again)
    assert not first.equals(other)


def test_camera_params_are_checked():
    with pytest.raises(ValueError, match="camera_width 60 must split"):
        wayfinding_classifiers.Params(camera_width=60)
    with pytest.raises(ValueError, match="inner_folds must be >= 2"):
        wayfinding_classifiers.Params(inner_folds=1)


def test_the_kind_cut_is_chosen_on_inner_folds_and_stored(classifiers):
    kind = classifiers["kind"]
    assert kind["threshold"] == "inner" and len(kind["fold_cuts"]) == 3
    assert 0.0 < classifiers["models"]["kind"]["moving_cut"] < 1.0
    with pytest.raises(ValueError, match="kind_threshold"):
        wayfinding_classifiers.Params(kind_threshold="test_folds")


def test_kind_cut_balances_the_two_recalls_on_the_training_rows_alone():
    from sklearn.ensemble import RandomForestClassifier

    rng = np.random.default_rng(0)
    groups = np.repeat(np.arange(60), 20)
    y = np.repeat(rng.random(60) < 0.15, 20)            # a rare "moving" class, whole runs
    X = (y[:, None] * 0.8 + rng.normal(0, 1.0, (len(y), 3)))  # overlapping classes
    cut = wayfinding_classifiers.kind_cut(
        lambda: RandomForestClassifier(10, min_samples_leaf=5, random_state=0), X, y, groups, 3)
    # the forest's 0.5 favours the common class; the chosen cut lies below it
    assert cut < 0.5


def test_camera_models_are_stored_and_read_back(classifier_outputs):
    from pipeline.models.camera_danger import CameraDanger

    camera = classifier_outputs["wayfinding_camera"]
    models = CameraDanger(camera["models"])
    n_laser = len(camera["models"]["laser_features"])
    n_image = len(camera["models"]["image_features"])
    X_laser, X_image = np.zeros((2, n_laser)), np.zeros((2, n_image))
    for side in ("left", "right"):
        p = models.fused_proba(side, X_laser, X_image)
        assert p.shape == (2, len(camera["models"]["sides"][side]["classes"]))
        assert np.allclose(p.sum(axis=1), 1.0)
        assert set(models.predict(side, X_laser, X_image)) <= {1, 2, 3, 4}


def test_the_fused_loop_runs_on_the_stored_camera_models(classifier_outputs, policies):
    params = wayfinding_closed_loop.Params(
        runs=2, max_s=2.0, people=["reactive"], controllers=["learned_policies", "learned_fused"],
        scenarios={"second_room": {"goal": [2.8, 5.4]}})
    out = wayfinding_closed_loop.run({**classifier_outputs, "wayfinding_policies": policies},
                                     params)["wayfinding_closed_loop"]
    room = out["results"]["second_room"]["reactive"]
    assert set(room) == {"learned_policies", "learned_fused"}
    assert room["learned_fused"]["starts"] == room["learned_policies"]["starts"]
    assert len(room["learned_fused"]["timeline"]) == 20
    assert out["planner"]["shield"] and out["planner"]["replan_seen_m"] > 0
