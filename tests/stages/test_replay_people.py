"""Stage replay_people at a tiny size, and its family page: every (controller, people,
safety) variant is driven and reported with its success and people-collision split."""

from __future__ import annotations

import dataclasses

import pytest

from pipeline.params import ParamsError
from pipeline.viz.pages import people as page
from stages import replay_people


def test_stage_runs_every_variant_and_the_page_shows_them(repo_graph):
    params = dataclasses.replace(repo_graph.params["replay_people"], n_runs=2, n_workers=1,
                                 scenarios={"corridor_people": 90},
                                 controllers={"scripted_rule": {"kind": "scripted"}})
    out = replay_people.run({}, params)["people_closed_loop"]
    variants = out["results"]["corridor_people"]
    assert set(variants) == {"scripted_rule/reactive", "scripted_rule+safety/reactive",
                             "scripted_rule/non_reactive", "scripted_rule+safety/non_reactive"}
    for name, entry in variants.items():
        assert entry["n_runs"] == 2 and len(entry["runs"]) == 2
        split = entry["hit_while_stopped"] + entry["caused"] + entry["hit_while_moving_away"]
        assert split == entry["person_collisions"]
        assert (entry["median_overridden_s"] is None) == ("+safety" not in name)
        assert entry["success_rate"] == 0.0  # 10 s is too short to reach the corridor's end
    built = page.build({"people_closed_loop": out})
    assert "corridor_people/scripted_rule+safety/reactive/success_rate" in built.metrics
    assert "scripted_rule+safety" in built.headline and "reactive" in built.headline


def test_a_scenario_without_a_route_is_rejected():
    with pytest.raises(ParamsError, match="no route"):
        replay_people.Params(scenarios={"uci_room": 100})
