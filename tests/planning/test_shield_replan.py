"""The wayfinding loop's guards against driving into what it sees (issue 15): the shield on the
policies' actions, and replans that avoid the readings off the static map. Real grid, planner,
follower and scan geometry; the danger and kind answers are scripted."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.planning import observation as ob
from pipeline.planning.grid import rasterise, with_points
from pipeline.planning.shield import Shield
from pipeline.planning.wayfinder import AVOID, Wayfinder
from pipeline.sim.geometry import Scene, polyline_segments
from pipeline.sim.scenario import Scenario

ANGLES = np.radians(np.arange(-90.0, 91.0))
COMMANDS = ob.actions(0.35)


def wall_ahead(distance: float) -> np.ndarray:
    """Ranges (1, 181) of a flat wall ``distance`` m ahead (the x = distance line)."""
    with np.errstate(divide="ignore"):
        r = distance / np.cos(ANGLES)
    return np.where((np.abs(ANGLES) < np.radians(80)) & (r <= 3.5), r, np.inf)[None, :]


def test_the_shield_blocks_driving_into_a_near_wall_but_not_turning_or_backing_off():
    shield = Shield(radius=0.105, horizon_s=0.5, margin_m=0.05)
    blocked, after = shield.blocked(wall_ahead(0.25), ANGLES, COMMANDS)
    name = dict(zip(ob.ACTION_NAMES, blocked[0], strict=True))
    assert name["ahead"] and name["veer_left"] and name["veer_right"]
    assert not name["spin_left"] and not name["spin_right"] and not name["back_off"]
    # ahead at 0.35 m/s for 0.5 s would reach the wall: no clearance left
    assert after[0, ob.ACTION_NAMES.index("ahead")] < 0.0
    far, _ = shield.blocked(wall_ahead(3.0), ANGLES, COMMANDS)
    assert not far.any()


def test_the_shield_judges_each_robot_s_own_command():
    shield = Shield(radius=0.105)
    ranges = np.vstack([wall_ahead(0.25), wall_ahead(3.0)])
    per_robot = np.array([[[0.35, 0.0]], [[0.35, 0.0]]])
    blocked, _ = shield.blocked(ranges, ANGLES, per_robot)
    assert blocked[:, 0].tolist() == [True, False]
    with pytest.raises(ValueError):
        Shield(radius=0.0)


class Scripted:
    def __init__(self, states, moving):
        self.states, self.moving, self.angles = np.array(states), np.array(moving), ANGLES

    def reset(self):
        pass

    def update(self, ranges, poses):
        return self.states.copy(), self.moving.copy()


def box_grid():
    seg = polyline_segments([[0, 0], [8, 0], [8, 3], [0, 3]], True)
    return rasterise(Scenario("box", Scene.build(seg, [1] * len(seg))), 0.1, 0.2)


def table(action: str) -> np.ndarray:
    q = np.full((ob.N_OBS, len(ob.ACTION_NAMES)), -1.0)
    q[:, ob.ACTION_NAMES.index(action)] = 1.0
    q[:, ob.ACTION_NAMES.index("spin_left")] = 0.5  # the second best
    return q


def test_a_vetoed_policy_action_gives_way_to_the_best_unblocked_one():
    grid = box_grid()
    policies = {k: table("ahead") for k in ("static", "moving", "both")}
    poses = np.array([[1.0, 1.5, 0.0], [1.0, 1.5, 0.0]])
    perception = Scripted([[3, 3], [3, 3]], [[False, False], [False, False]])
    guarded = Wayfinder(grid, np.array([[7.0, 1.5]] * 2), perception, policies,
                        shield=Shield(0.105))
    guarded.start(poses)
    ranges = np.vstack([wall_ahead(0.25), wall_ahead(3.0)])
    commands = guarded(ranges, poses)
    assert list(guarded.mode) == [AVOID, AVOID]
    # robot 0 faces a wall 0.25 m away: "ahead" is vetoed, the next best (spin_left) drives;
    # robot 1's way is clear: its policy's "ahead" stands
    assert np.allclose(commands[0], COMMANDS[ob.ACTION_NAMES.index("spin_left")])
    assert np.allclose(commands[1], COMMANDS[ob.ACTION_NAMES.index("ahead")])
    assert guarded.shielded.tolist() == [1, 0]
    unguarded = Wayfinder(grid, np.array([[7.0, 1.5]] * 2), perception, policies)
    unguarded.start(poses)
    assert np.allclose(unguarded(ranges, poses)[0], COMMANDS[0])


def test_an_unknown_row_s_path_command_is_vetoed_too():
    grid = box_grid()
    nan = {k: np.full((ob.N_OBS, len(ob.ACTION_NAMES)), np.nan)
           for k in ("static", "moving", "both")}
    poses = np.array([[1.0, 1.5, 0.0]])
    wayfinder = Wayfinder(grid, np.array([[7.0, 1.5]]), Scripted([[3, 3]], [[False, False]]),
                          nan, shield=Shield(0.105))
    wayfinder.start(poses)
    command = wayfinder(wall_ahead(0.2), poses)[0]
    # the follower would drive on at the wall; the most clearance is kept by backing off
    assert np.allclose(command, COMMANDS[ob.ACTION_NAMES.index("back_off")])


def test_seen_points_close_cells_of_a_copy_of_the_grid():
    grid = box_grid()
    person = np.array([[4.0, 1.5]])
    seen = with_points(grid, person, 0.3)
    r, c = grid.cell_of(person[0])
    assert seen.occupied[r, c] and not grid.occupied[r, c]
    assert seen.clearance[r, c + 5] < grid.clearance[r, c + 5]  # 0.5 m off: nearer now
    assert with_points(grid, np.empty((0, 2)), 0.3) is grid


def test_a_replan_goes_round_what_the_laser_sees_standing_on_the_path():
    grid = box_grid()
    policies = {k: table("spin_left") for k in ("static", "moving", "both")}
    pose = np.array([[2.0, 1.5, 0.0]])
    # a person-sized blob 1 m straight ahead, on the planned straight line to the goal
    angles = ANGLES
    d = np.full(181, np.inf)
    centre = np.array([1.0, 0.0])
    direction = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    b = direction @ centre
    disc = b ** 2 - (centre @ centre - 0.25 ** 2)
    hit = disc >= 0
    d[hit] = b[hit] - np.sqrt(disc[hit])
    ranges = d[None, :]
    paths = {}
    for seen_m in (0.0, 1.5):
        perception = Scripted([[1, 1]], [[True, True]])
        wayfinder = Wayfinder(grid, np.array([[7.0, 1.5]]), perception, policies,
                              replan_seen=seen_m, inflate=0.205)
        wayfinder.start(pose)
        wayfinder.mode[:] = AVOID  # avoiding; safe for safe_steps -> replan
        for _ in range(4):
            wayfinder(ranges, pose)
        assert wayfinder.replans[0] == 1
        paths[seen_m] = wayfinder.follow.paths[0]
    # the map-only replan runs straight through the person; the seen one keeps off it
    person = pose[0, :2] + centre
    gap = {k: np.min(np.hypot(*(p - person).T)) for k, p in paths.items()}
    assert gap[0.0] < 0.1 and gap[1.5] > 0.25 + 0.2
