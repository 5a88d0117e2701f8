"""Stage replay_people at a tiny size, and its family page: every (controller, people,
safety) variant is driven and reported with its success and people-collision split."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from pipeline.params import ParamsError
from pipeline.viz.pages import people as page
from stages import replay_people


def test_stage_runs_every_variant_and_the_page_shows_them(repo_graph):
    params = dataclasses.replace(repo_graph.params["replay_people"], n_runs=2, n_workers=1,
                                 scenarios={"corridor_people": 45},
                                 controllers={"scripted_rule": {"kind": "scripted"}})
    out = replay_people.run({}, params)["people_closed_loop"]
    variants = out["results"]["corridor_people"]
    assert set(variants) == {f"scripted_rule{s}/{p}" for s in ("", "+safety", "+safety+forecast")
                             for p in ("reactive", "non_reactive")} | {"scripted_rule/none"}
    assert variants["scripted_rule/none"]["person_collisions"] == 0  # nobody there
    for name, entry in variants.items():
        assert entry["n_runs"] == 2 and len(entry["runs"]) == 2
        split = entry["hit_while_stopped"] + entry["caused"] + entry["hit_while_moving_away"]
        assert split == entry["person_collisions"]
        assert (entry["median_overridden_s"] is None) == ("+safety" not in name)
        assert (entry["median_forecast_only_s"] is None) == ("+forecast" not in name)
        assert entry["success_rate"] == 0.0  # 5 s is too short to reach the corridor's end
    built = page.build({"people_closed_loop": out})
    assert "corridor_people/scripted_rule+safety/reactive/success_rate" in built.metrics
    assert "scripted_rule+safety" in built.headline and "reactive" in built.headline
    assert "The people or the room? corridor_people, scripted_rule" in built.headline


def test_the_worker_count_changes_no_result(repo_graph):
    """The runner may give the stage one worker (its jobs run here, one after another) or two
    (a pool of processes): the same results and the same recorded paths either way."""
    params = dataclasses.replace(repo_graph.params["replay_people"], n_runs=2,
                                 scenarios={"corridor_people": 45},
                                 controllers={"scripted_rule": {"kind": "scripted"}})
    one, two = (replay_people.run({}, dataclasses.replace(params, n_workers=n))
                for n in (1, 2))
    assert json.dumps(one["people_closed_loop"], sort_keys=True) == \
        json.dumps(two["people_closed_loop"], sort_keys=True)
    assert sorted(one["people_runs"]) == sorted(two["people_runs"])
    for name, path in one["people_runs"].items():
        with np.load(path) as a, np.load(two["people_runs"][name]) as b:
            assert sorted(a.files) == sorted(b.files)
            for key in a.files:
                np.testing.assert_array_equal(a[key], b[key], err_msg=f"{name}: {key}")


def test_a_scenario_without_a_route_is_rejected():
    with pytest.raises(ParamsError, match="no route"):
        replay_people.Params(scenarios={"uci_room": 100})


def test_controllers_restrict_their_variants_and_bad_ones_are_rejected(repo_graph):
    base = repo_graph.params["replay_people"]
    params = dataclasses.replace(base, controllers={
        "scripted_rule": {"kind": "scripted", "scenarios": ["second_room"],
                          "people": ["reactive"], "safety": ["layer", "forecast"]}})
    jobs = replay_people.make_jobs({}, params)
    assert [j.controller for j in jobs] == ["scripted_rule+safety/reactive",
                                            "scripted_rule+safety+forecast/reactive"]
    assert jobs[0].safety["forecast_s"] == 0.0 and jobs[1].safety["forecast_s"] == 0.5
    with pytest.raises(ParamsError, match="safety"):
        replay_people.Params(safety=["sometimes"])
    with pytest.raises(ParamsError, match="controllers.x.people"):
        replay_people.Params(controllers={"x": {"kind": "scripted", "people": ["robots"]}})


def test_a_run_that_goes_back_along_the_route_turned_round():
    route = np.array([[0.0, 1.0], [10.0, 1.0]])
    out_and_back = np.column_stack([np.r_[np.linspace(0, 4, 40), np.linspace(4, 2.5, 15)],
                                    np.ones(55)])
    wobble = np.column_stack([np.r_[np.linspace(0, 4, 40), np.linspace(4, 3.5, 5)],
                              np.ones(45)])
    np.testing.assert_allclose(replay_people.along_route(out_and_back, route)[-1], 2.5)
    assert replay_people.turned_round(out_and_back, route)
    assert not replay_people.turned_round(wobble, route)  # 0.5 m back is not turning round
    there_and_back = np.column_stack([np.r_[np.linspace(0, 9.5, 40), np.linspace(9.5, 5, 15)],
                                      np.ones(55)])
    assert not replay_people.turned_round(there_and_back, route)  # after the end: not counted


def test_a_scenario_policy_overrides_the_layer_in_that_scenario_only(repo_graph):
    base = repo_graph.params["replay_people"]
    params = dataclasses.replace(
        base, scenarios={"second_room": 100, "corridor_people": 100},
        scenario_policy={"corridor_people": {"yield_speed": 0.2, "hold_s": 0.0}},
        controllers={"scripted_rule": {"kind": "scripted", "people": ["reactive"],
                                       "safety": ["layer"]}})
    jobs = {j.scenario: j for j in replay_people.make_jobs({}, params)}
    assert jobs["corridor_people"].safety["yield_speed"] == 0.2
    assert jobs["corridor_people"].safety["hold_s"] == 0.0
    assert jobs["second_room"].safety.get("yield_speed", 0.0) == 0.0
    assert jobs["second_room"].safety["hold_s"] == base.policy["hold_s"]
    with pytest.raises(ParamsError, match="scenario_policy"):
        replay_people.Params(scenario_policy={"uci_room": {"yield_speed": 0.2}})
    with pytest.raises(ParamsError, match="scenario_policy.second_room"):
        replay_people.Params(scenario_policy={"second_room": {"yield_speed": -1.0}})
