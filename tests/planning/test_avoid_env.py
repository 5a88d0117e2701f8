"""The avoidance environment: Gymnasium spaces, hand-over to the policy, success and contact."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from pipeline.planning import observation as ob
from pipeline.planning.avoid_env import AvoidanceEnv
from pipeline.planning.encounters import Encounter


def scripted(env: AvoidanceEnv, plan: list[int], encounters) -> dict:
    obs, info = env.reset(seed=0, options={"encounters": encounters})
    assert isinstance(env.single_observation_space, gym.spaces.Discrete)
    assert env.observation_space.contains(obs)
    done_at = np.full(env.num_envs, -1)
    returns = np.zeros(env.num_envs)
    step = np.zeros(env.num_envs, dtype=int)
    while not env.finished:
        action = np.array([plan[min(k, len(plan) - 1)] for k in step])
        assert env.action_space.contains(action)
        obs, reward, terminated, truncated, info = env.step(action)
        returns += reward
        step += info["active"]
        done_at[(done_at < 0) & (terminated | truncated)] = env.k
        assert np.all(reward[~info["active"]] == 0.0)
    return {"returns": returns, "success": env.success, "collided": env.collided,
            "done_at": done_at}


def test_detour_round_a_static_obstacle_succeeds_and_driving_on_collides():
    obstacle = Encounter(kind="static", obstacle_x=2.0, obstacle_offset=-0.1,
                         obstacle_radius=0.25)
    veer = [ob.ACTION_NAMES.index(a) for a in ["veer_left"] * 6 + ["ahead"] * 8
            + ["veer_right"] * 6 + ["ahead"] * 40]
    env = AvoidanceEnv(2, "static", episode_s=10.0, seed=0)
    detour = scripted(env, veer, [obstacle, obstacle])
    assert detour["success"].all() and not detour["collided"].any()
    assert np.all(detour["done_at"] < env.steps) and np.all(detour["returns"] > 0)
    straight = scripted(env, [ob.ACTION_NAMES.index("ahead")], [obstacle, obstacle])
    assert straight["collided"].all() and not straight["success"].any()
    assert np.all(straight["returns"] < detour["returns"] - 10)


def test_observation_codes_round_trip_and_bad_kind_is_rejected():
    states = np.array([[1, 3], [4, 0], [2, 2]])
    moving = np.array([[False, True], [True, False], [False, False]])
    bearing = np.radians([0.0, -80.0, 30.0])
    codes = ob.encode(states, moving, bearing)
    assert codes.max() < ob.N_OBS and len(set(codes.tolist())) == 3
    assert ob.decode(codes[0]) == {"left": 0, "right": 2, "kind": 1, "goal": 2}
    assert ob.decode(codes[1]) == {"left": 3, "right": 0, "kind": 1, "goal": 0}
    with pytest.raises(ValueError, match="kind"):
        AvoidanceEnv(2, "cats")


def test_reactive_people_steer_round_a_robot_that_stands_still():
    """A person on a collision track: the blind one walks into the stopped robot, the
    reactive one steers round it; an unknown kind of people is an error."""
    person = Encounter(kind="moving", robot_speed=0.0, person_speed=0.8, miss_m=-0.5,
                       meet_s=3.0)
    hit = {}
    for people in ("non_reactive", "reactive"):
        env = AvoidanceEnv(1, "moving", episode_s=8.0, seed=0, people=people)
        env.reset(seed=0, options={"encounters": [person]})
        touched = False
        for _ in range(env.steps):
            env.sim.step(np.zeros((1, 2)))  # the robot stands where the person is headed
            touched |= bool(env.sim.contact[0])
        hit[people] = touched
    assert hit == {"non_reactive": True, "reactive": False}
    with pytest.raises(ValueError, match="people"):
        AvoidanceEnv(1, "moving", people="curious")
