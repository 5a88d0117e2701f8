"""Success by route (reach the end of an open route without a collision) and collisions with
people split into those a stopped robot suffered and those it caused."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.evaluation.closed_loop import people_contacts, run_metrics
from pipeline.sim.contour import followed_contour
from pipeline.sim.geometry import Scene, polyline_segments
from pipeline.sim.scenario import Scenario, StartSpec

DT = 1 / 9
ROUTE = np.array([[1.0, 1.0], [7.0, 1.0]])


def corridor() -> Scenario:
    walls = polyline_segments(np.array([[0, 0], [8, 0], [8, 2], [0, 2]], float), True)
    return Scenario("c", Scene.build(walls, [1] * len(walls)),
                    start=StartSpec(np.array([[0.8, 0.8, 1.2, 1.2]])), route=ROUTE)


def drive(x_end: float, n: int = 300, back_to: float | None = None):
    x = np.linspace(1.0, x_end, n)
    if back_to is not None:
        x = np.concatenate([x, np.linspace(x_end, back_to, n)])
    poses = np.column_stack([x, np.ones_like(x), np.zeros_like(x)])
    return np.arange(len(x)) * DT, poses


def verdict(t, poses, contact=None):
    n = len(t)
    contour = followed_contour(corridor(), 0.29, (0.4, 1.0))
    return run_metrics(t, poses, np.zeros((n, 2)), np.zeros(n, bool) if contact is None
                       else contact, contour=contour, min_laps=0, goal="route")


def test_reaching_the_end_succeeds_and_stopping_short_does_not():
    assert verdict(*drive(7.0))["success"]
    short = verdict(*drive(5.0))
    assert not short["success"] and not short["route_complete"]


def test_a_collision_fails_the_route():
    t, poses = drive(7.0)
    contact = np.zeros(len(t), bool)
    contact[100:105] = True
    m = verdict(t, poses, contact)
    assert m["route_complete"] and m["collisions"] == 1 and not m["success"]


def test_going_back_after_the_end_still_counts_the_end_reached():
    # The goal is reaching the last waypoint within the run; what follows does not undo it.
    m = verdict(*drive(7.0, back_to=3.0))
    assert m["route_complete"]


def test_route_goal_needs_an_open_route():
    t, poses = drive(7.0)
    with pytest.raises(ValueError, match="open route"):
        run_metrics(t, poses, np.zeros((len(t), 2)), np.zeros(len(t), bool), min_laps=0,
                    goal="route")


def test_people_collisions_split_by_who_moved():
    T = 50
    poses = np.tile([2.0, 1.0, 0.0], (T, 1))  # facing +x
    commands = np.tile([0.3, 0.0], (T, 1))
    commands[19] = [0.0, 0.0]  # stopped in the step that ends in the second contact
    movers = np.tile([[5.0, 1.0]], (T, 1, 1))
    movers[10, 0] = [2.5, 1.0]  # touching ahead while driving forwards: caused
    movers[20, 0] = [2.5, 1.0]  # touching while stopped
    movers[40, 0] = [1.5, 1.0]  # touching from behind while driving forwards
    contact = np.zeros(T, bool)
    contact[[10, 20, 30, 40]] = True  # the contact at 30 is with a wall (no person near)
    out = people_contacts(commands, contact, poses, movers, np.array([0.25]), 0.29)
    assert out == {"person_collisions": 3, "hit_while_stopped": 1, "caused": 1,
                   "hit_while_moving_away": 1}
