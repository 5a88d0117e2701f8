"""A Gymnasium vector environment around the batched simulator: avoiding what is in the way.

Every sub-environment is one robot in its own encounter lane (``pipeline/planning/
encounters.py``) of one :class:`~pipeline.sim.batch.BatchSim`: a static obstacle, a person
walking towards it, or both, on its path (the lane's centre line). While the robot's danger
state is safe it follows the path (pure pursuit, as in the loop); the policy drives from the
first step a side reads "avoidance needed" or worse until the episode ends
(``info["active"]``: robots whose action this step applied; ``info["next_active"]``: robots
whose action the next step will apply):

* terminated, success: both sides safe again, at least ``progress_m`` further along the path
  than where the policy took over (backing off until nothing is near is not success), and the
  path's direction within 60° ahead; the reward then adds ``return_bonus`` minus
  ``path_weight`` × the distance to the path (the return to the path is what is rewarded);
* contact: ``-collision_penalty`` at its first step and a fifth of it every further step in
  contact; the episode goes on (so the learner meets the terminal state and learns to get
  out of it: the loop meets it too);
* truncated: the batch's time limit.

Progress along the path earns ``progress_weight`` per metre (a dense signal before the first
success; a potential-based term γΦ(s') − Φ(s) with Φ = distance along the path was tried and
taxed every step by (1 − γ)Φ, which taught the learner to end episodes by colliding). Every
step the policy drives costs dt·(``time_weight`` + ``distance_weight``·|v| +
``close_weight``·(1 - d/avoid_m)²), d the nearest reading (0 beyond ``avoid_m``). Observations are
ground truth here (danger labels of the scan, people known by their colour); the loop feeds the
learned classifiers' answers in their place.

People: ``people="non_reactive"`` (scripted walkers who do not look, the worst case) or
``"reactive"`` (they steer round the robot by social forces, ``pipeline/sim/movers.py``), the
kinds the closed loop meets.

Autoreset: none (``AutoresetMode.DISABLED``): the lanes of a batch are one world in time, so a
finished robot stays finished (reward 0) until :meth:`reset` draws a new batch of lanes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv

from pipeline.features.danger import AVOIDANCE_NEEDED, DangerParams
from pipeline.features.scan_motion import nearest_is_mover
from pipeline.planning import observation as ob
from pipeline.planning.encounters import (
    PERSON_COLOUR,
    WAYFINDER,
    Encounter,
    front_laser,
    lanes,
    random_encounters,
)
from pipeline.planning.perception import true_side_states
from pipeline.planning.pure_pursuit import PurePursuit
from pipeline.sim.geometry import COLOUR_IDS
from pipeline.sim.movers import PEOPLE_KINDS
from pipeline.sim.robot import wrap_angle


@dataclass(frozen=True)
class Reward:
    time_weight: float = 1.0
    distance_weight: float = 1.0
    close_weight: float = 2.0
    avoid_m: float = 1.0
    collision_penalty: float = 20.0
    return_bonus: float = 10.0
    path_weight: float = 5.0
    progress_weight: float = 5.0


class AvoidanceEnv(VectorEnv):
    metadata = {"autoreset_mode": AutoresetMode.DISABLED}

    def __init__(self, num_envs: int, kind: str, episode_s: float = 10.0, dt: float = 0.1,
                 cruise: float = 0.35, reward: Reward | None = None, goal_ahead_m: float = 2.0,
                 offset_max: float = 0.8, person_speed: tuple[float, float] = (0.3, 1.0),
                 progress_m: float = 1.0, seed: int = 0, people: str = "non_reactive") -> None:
        if kind not in ("static", "moving", "both"):
            raise ValueError(f"kind must be 'static', 'moving' or 'both', got {kind!r}")
        if people not in PEOPLE_KINDS:
            raise ValueError(f"people must be one of {PEOPLE_KINDS}, got {people!r}")
        self.people = people
        self.num_envs, self.kind, self.dt, self.cruise = num_envs, kind, dt, cruise
        self.steps = int(round(episode_s / dt))
        self.reward, self.goal_ahead_m = reward or Reward(), goal_ahead_m
        self.offset_max, self.person_speed = offset_max, tuple(person_speed)
        self.progress_m = progress_m
        self.actions = ob.actions(cruise)
        self.single_observation_space = gym.spaces.Discrete(ob.N_OBS)
        self.single_action_space = gym.spaces.Discrete(len(self.actions))
        self.observation_space = gym.spaces.MultiDiscrete([ob.N_OBS] * num_envs)
        self.action_space = gym.spaces.MultiDiscrete([len(self.actions)] * num_envs)
        self._rng = np.random.default_rng(seed)
        self.laser = front_laser()
        self.danger = DangerParams()

    # ---- gymnasium API ----------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        from pipeline.sim.batch import BatchSim

        if seed is not None:
            self._rng = np.random.default_rng(seed)
        encounters = (options or {}).get("encounters") or self._draw()
        if len(encounters) != self.num_envs:
            raise ValueError(f"need {self.num_envs} encounters, got {len(encounters)}")
        scenario, starts, self.lane_y = lanes(encounters, self.steps * self.dt)
        scenario = dataclasses.replace(scenario, people=self.people)
        self.sim = BatchSim(scenario, self.num_envs, self.laser, rng=self._rng, dt=self.dt,
                            robot=WAYFINDER, colours=True, start_poses=starts)
        self.follow = PurePursuit(self.num_envs, speed=self.cruise)
        for i, y in enumerate(self.lane_y):
            self.follow.set_path(i, np.array([[starts[i, 0], y], [starts[i, 0] + 12.0, y]]))
        self.k = 0
        self.engaged = np.zeros(self.num_envs, dtype=bool)
        self.done = np.zeros(self.num_envs, dtype=bool)
        self.success = np.zeros(self.num_envs, dtype=bool)
        self.collided = np.zeros(self.num_envs, dtype=bool)
        self._touching = np.zeros(self.num_envs, dtype=bool)
        obs = self._observe()
        self.engaged |= self.unsafe
        self.engage_x = np.where(self.engaged, self.sim.poses[:, 0], np.inf)
        return obs, {"next_active": self.engaged & ~self.done}

    def step(self, actions: np.ndarray):
        actions = np.asarray(actions, dtype=np.int64)
        active = self.engaged & ~self.done
        commands = self.follow(self.sim.poses)
        commands[active] = self.actions[actions[active]]
        commands[self.done] = 0.0
        x_before = self.sim.poses[:, 0].copy()
        self.sim.step(commands)
        self.k += 1
        obs = self._observe()
        r = self.reward
        reward = -self.dt * (r.time_weight + r.distance_weight * np.abs(commands[:, 0])
                             + r.close_weight * self._closeness)
        reward += r.progress_weight * (self.sim.poses[:, 0] - x_before)
        touching = self.sim.contact & active
        hit = touching & ~self._touching
        heading_ok = np.abs(self._bearing) < np.radians(60.0)
        progressed = self.sim.poses[:, 0] - self.engage_x >= self.progress_m
        back = active & ~touching & ~self.unsafe & heading_ok & progressed
        off_path = np.abs(self.sim.poses[:, 1] - self.lane_y)
        reward = np.where(touching, reward - r.collision_penalty / 5.0, reward)
        reward = np.where(hit, reward - 0.8 * r.collision_penalty, reward)
        reward = np.where(back, reward + r.return_bonus - r.path_weight * off_path, reward)
        reward = np.where(active, reward, 0.0)
        terminated = back
        self._touching = self.sim.contact.copy()
        truncated = active & ~terminated & (self.k >= self.steps)
        self.collided |= hit
        self.success |= back
        self.done |= terminated | truncated
        newly = ~self.engaged & self.unsafe & ~self.done
        self.engaged |= newly
        self.engage_x = np.where(newly, self.sim.poses[:, 0], self.engage_x)
        info = {"active": active, "next_active": self.engaged & ~self.done, "success": back,
                "collision": hit}
        return obs, reward, terminated, truncated, info

    @property
    def finished(self) -> bool:
        """Every robot done, or the batch's time is up."""
        return bool(self.k >= self.steps or self.done.all())

    # ---- internals --------------------------------------------------------------------

    def _draw(self) -> list[Encounter]:
        return random_encounters(self._rng, self.num_envs, kinds=(self.kind,),
                                 offset_max=self.offset_max, person_speed=self.person_speed)

    def _observe(self) -> np.ndarray:
        b = self.laser.n_beams
        readings = self.sim.sense()
        ranges, colours = readings[:, :b], readings[:, b:].astype(np.int64)
        angles = np.asarray(self.laser.beam_angles)
        states = true_side_states(ranges, angles, self.danger)
        moving = nearest_is_mover(ranges, colours, angles, np.array([COLOUR_IDS[PERSON_COLOUR]]))
        moving = np.column_stack([moving["left"], moving["right"]])
        poses = self.sim.poses
        target = np.column_stack([poses[:, 0] + self.goal_ahead_m, self.lane_y])
        rel = target - poses[:, :2]
        self._bearing = wrap_angle(np.arctan2(rel[:, 1], rel[:, 0]) - poses[:, 2])
        self.unsafe = states.max(axis=1) >= AVOIDANCE_NEEDED
        near = np.where(np.isfinite(ranges) & (ranges != 0), np.abs(ranges), np.inf)
        near = np.where(ranges == -np.inf, 0.0, near).min(axis=1)
        self._closeness = np.clip(1.0 - near / self.reward.avoid_m, 0.0, 1.0) ** 2
        return ob.encode(states, moving, self._bearing)
