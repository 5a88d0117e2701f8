"""The wayfinding loop, batched over robots: follow the planned path; when the fused danger
state reads "avoidance needed" or worse, the learned policy for the detected obstacle kind
drives; once the state has been safe for ``safe_steps`` steps, replan from where the robot is
(A* on the grid) and follow the new path.

Hand-back: the published "avoidance needed" (an obstacle within 1 m ahead) holds almost
everywhere in a 2 m corridor or a cluttered room, so a policy that drives until the state is
safe may never hand back. After ``avoid_max_steps`` in one spell the path follower takes over
anyway (with a new plan) and the policy may not take over again for ``cooldown_steps`` unless
the state is "dangerous" or worse.

Which policy: "static" when every unsafe side's obstacle is classified static, "moving" when
every one is a person, "both" when the two sides disagree. Without ``policies`` the robot
only follows its path (the reference controller). ``safety`` is the hook for a scripted
safety layer (issue 11's, through :mod:`pipeline.planning.scripted_safety`): a callable
``(commands (N, 2), ranges (N, B)) -> commands`` applied to the path follower's commands;
its ``reset(n)``, if it has one, is called at :meth:`Wayfinder.start`. A policy's row of
NaN (a state its training never visited) leaves the path follower's command in place.

Planning: ``clearance`` holds :func:`~pipeline.planning.astar.plan`'s clearance arguments
(``clearance_weight``, ``prefer_m``), the same for every controller; by default the path keeps
:func:`~pipeline.planning.astar.passing_clearance` from static obstacles where the map allows,
so that following it does not itself read "avoidance needed" (issue 15).

Map-aware hand-off: with ``known_map`` (a :class:`~pipeline.planning.known_map.KnownMap`),
a side the kind model calls static counts only what the map does not explain (its state is
capped by that of the unmapped readings, exact thresholds), and the scripted layer sees only
the unmapped readings: the planner already plans round the mapped clutter. Sides with a
moving obstacle keep the learned state.

Guards (issue 15, second_room's collisions with reactive people): with ``replan_seen`` > 0 a
replan also avoids the readings off the static map within that range (a person standing on
the path: :func:`~pipeline.planning.grid.with_points`, the map alone if that closes the way),
so the hand-back no longer leads straight back into what the policy just avoided; with
``shield`` (:class:`~pipeline.planning.shield.Shield`) a policy's command, or the follower's
on a never-visited row, that would drive the body into the scan is replaced by the best
unblocked primitive (``shielded``: steps per robot the shield changed the command).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from pipeline.features.danger import AVOIDANCE_NEEDED, DANGEROUS, SAFE
from pipeline.planning import observation as ob
from pipeline.planning.astar import NoPathError, passing_clearance, path_length, plan
from pipeline.planning.grid import OccupancyGrid, with_points
from pipeline.planning.perception import Perception, true_side_states
from pipeline.planning.pure_pursuit import PurePursuit
from pipeline.sim.robot import wrap_angle

FOLLOW, AVOID = 0, 1
POLICY_KINDS = ("static", "moving", "both")
CLEARANCE_WEIGHT = 10.0  # a squeezed cell costs 11 times its length: detours win where they exist


class Wayfinder:
    def __init__(self, grid: OccupancyGrid, goals: np.ndarray, perception: Perception | None,
                 policies: Mapping[str, np.ndarray] | None, cruise: float = 0.35,
                 safe_steps: int = 3, goal_ahead_m: float = 2.0, avoid_max_steps: int = 30,
                 cooldown_steps: int = 20,
                 safety: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                 pursuit: Mapping | None = None, clearance: Mapping | None = None,
                 known_map=None, shield=None, replan_seen: float = 0.0,
                 inflate: float = 0.205) -> None:
        if policies is not None and perception is None:
            raise ValueError("the learned policies need a perception (danger and kind models)")
        self.grid, self.goals = grid, np.asarray(goals, dtype=np.float64).reshape(-1, 2)
        self.n = len(self.goals)
        self.perception, self.policies, self.safety = perception, policies, safety
        self.known_map = known_map
        self.shield = shield  # a pipeline.planning.shield.Shield on the policies' actions
        # replan_seen > 0: a replan also avoids the unmapped readings within this many metres
        # (the cells within ``inflate`` of them occupied), as a local costmap would
        self.replan_seen, self.inflate = float(replan_seen), float(inflate)
        self.commands = ob.actions(cruise)
        self.safe_steps, self.goal_ahead_m = safe_steps, goal_ahead_m
        self.avoid_max_steps, self.cooldown_steps = avoid_max_steps, cooldown_steps
        self.follow = PurePursuit(self.n, speed=cruise, **dict(pursuit or {}))
        self.clearance = {"clearance_weight": CLEARANCE_WEIGHT, "prefer_m": passing_clearance(),
                          **dict(clearance or {})}

    def start(self, poses: np.ndarray) -> np.ndarray:
        """Plan every robot's path from ``poses``; returns the planned lengths (N,)."""
        self.mode = np.full(self.n, FOLLOW)
        self.safe_for = np.zeros(self.n, dtype=np.int64)
        self.avoid_for = np.zeros(self.n, dtype=np.int64)
        self.cooldown = np.zeros(self.n, dtype=np.int64)
        self.replans = np.zeros(self.n, dtype=np.int64)
        self.avoid_steps = np.zeros(self.n, dtype=np.int64)
        self.shielded = np.zeros(self.n, dtype=np.int64)  # steps the shield changed the action
        self.last = {"action": np.full(self.n, -1), "q": np.zeros((self.n, len(self.commands))),
                     "state": np.zeros(self.n, dtype=np.int64), "kind": np.full(self.n, -1)}
        if self.perception is not None:
            self.perception.reset()
        if hasattr(self.safety, "reset"):
            self.safety.reset(self.n)
        lengths = np.empty(self.n)
        for i in range(self.n):
            path = plan(self.grid, poses[i, :2], self.goals[i], **self.clearance)
            self.follow.set_path(i, path)
            lengths[i] = path_length(path)
        return lengths

    def _seen_points(self, ranges: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """World points (P, 2) of the readings nearer than ``replan_seen`` that the static map
        does not explain (all of them without a known map)."""
        r = np.asarray(ranges, dtype=np.float64)[None, :]
        if self.known_map is not None:
            r = self.known_map.unmapped(r, pose[None, :])
        r = np.where(r[0] == -np.inf, 0.12, r[0])
        keep = np.isfinite(r) & (r > 0) & (r <= self.replan_seen)
        a = pose[2] + self.perception.angles[keep]
        return np.column_stack([pose[0] + r[keep] * np.cos(a), pose[1] + r[keep] * np.sin(a)])

    def _replan(self, i: int, pose: np.ndarray, ranges: np.ndarray | None = None) -> None:
        grid = self.grid
        if self.replan_seen > 0 and ranges is not None and self.perception is not None:
            grid = with_points(self.grid, self._seen_points(ranges, pose), self.inflate)
        for g in ((grid, self.grid) if grid is not self.grid else (grid,)):
            try:
                self.follow.set_path(i, plan(g, pose[:2], self.goals[i], **self.clearance))
                self.replans[i] += 1
                return
            except NoPathError:
                continue  # what is seen closes the way: plan on the map alone
        # keep the old path: the next safe spell tries again

    def _bearing(self, poses: np.ndarray) -> np.ndarray:
        ahead = int(round(self.goal_ahead_m / self.follow.spacing))
        target = np.array([p[min(k + ahead, len(p) - 1)] for p, k in
                           zip(self.follow.paths, self.follow.progress, strict=True)])
        rel = target - poses[:, :2]
        return wrap_angle(np.arctan2(rel[:, 1], rel[:, 0]) - poses[:, 2])

    def _path_commands(self, ranges: np.ndarray, poses: np.ndarray) -> np.ndarray:
        commands = self.follow(poses)
        if self.safety is None:
            return commands
        if self.known_map is not None:
            ranges = self.known_map.unmapped(ranges, poses)
        return self.safety(commands, ranges)

    def _unmapped_static(self, states: np.ndarray, moving: np.ndarray, ranges: np.ndarray,
                         poses: np.ndarray) -> np.ndarray:
        """Side states with static sides capped by the danger of the unmapped readings."""
        unmapped = true_side_states(self.known_map.unmapped(ranges, poses),
                                    self.perception.angles, self.perception.params)
        return np.where(moving, states, np.minimum(states, np.maximum(unmapped, SAFE)))

    def _shielded(self, rows: np.ndarray, q: np.ndarray, action: np.ndarray,
                  commands: np.ndarray, ranges: np.ndarray) -> np.ndarray:
        """The shield's veto (in place on ``commands``): a chosen command (a primitive, or the
        path follower's where the row is unknown) that would drive into the scan is replaced
        by the best unblocked primitive by Q, or, with none, by the one keeping the most
        clearance. Returns the actions (-1: the follower's command kept)."""
        k = len(self.commands)
        candidates = np.concatenate([np.broadcast_to(self.commands, (len(rows), k, 2)),
                                     commands[rows][:, None, :]], axis=1)
        blocked, after = self.shield.blocked(ranges[rows], self.perception.angles, candidates)
        veto = blocked[:, -1]
        if not veto.any():
            return action
        value = np.where(blocked[:, :k] | np.isnan(q), -np.inf, q)
        usable = np.isfinite(value).any(axis=1)
        alt = np.where(usable, np.argmax(value, axis=1), np.argmax(after[:, :k], axis=1))
        action = np.where(veto, alt, action)
        commands[rows[veto]] = self.commands[alt[veto]]
        self.shielded[rows[veto]] += 1
        return action

    def __call__(self, ranges: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """Commands (N, 2) for front-laser scans ``ranges`` (N, B) at odometry ``poses``."""
        if self.policies is None:
            commands = self._path_commands(ranges, poses)
            commands[self.follow.goal_reached(poses)] = 0.0
            return commands
        states, moving = self.perception.update(ranges, poses)
        if self.known_map is not None:
            states = self._unmapped_static(states, moving, ranges, poses)
        fused = states.max(axis=1)
        unsafe = fused >= AVOIDANCE_NEEDED
        self.safe_for = np.where(unsafe, 0, self.safe_for + 1)
        self.cooldown = np.maximum(self.cooldown - 1, 0)
        timed_out = (self.mode == AVOID) & (self.avoid_for >= self.avoid_max_steps)
        for i in np.flatnonzero((self.mode == AVOID) & ((self.safe_for >= self.safe_steps)
                                                        | timed_out)):
            self.mode[i] = FOLLOW
            self.avoid_for[i] = 0
            self._replan(i, poses[i], ranges[i])
        self.cooldown[timed_out] = self.cooldown_steps
        engage = unsafe & ((self.cooldown == 0) | (fused >= DANGEROUS))
        self.mode[engage] = AVOID
        self.avoid_for += self.mode == AVOID
        commands = self._path_commands(ranges, poses)
        avoid = self.mode == AVOID
        self.last["state"] = fused
        self.last["action"][:] = -1
        self.last["kind"][:] = -1
        if avoid.any():
            obs = ob.encode(states, moving, self._bearing(poses))
            side_unsafe = states >= AVOIDANCE_NEEDED
            any_moving = np.any(moving & side_unsafe, axis=1)
            any_static = np.any(~moving & side_unsafe, axis=1)
            kind = np.where(any_moving & any_static, 2, np.where(any_moving, 1, 0))
            for k, name in enumerate(POLICY_KINDS):
                rows = np.flatnonzero(avoid & (kind == k))
                if len(rows) == 0:
                    continue
                q = self.policies[name][obs[rows]]
                known = ~np.isnan(q).all(axis=1)
                action = np.where(known, np.argmax(np.nan_to_num(q, nan=-np.inf), axis=1), -1)
                commands[rows[known]] = self.commands[action[known]]
                if self.shield is not None:
                    action = self._shielded(rows, q, action, commands, ranges)
                self.last["action"][rows] = action
                self.last["q"][rows] = q
                self.last["kind"][rows] = k
            self.avoid_steps += avoid
        done = self.follow.goal_reached(poses)
        commands[done] = 0.0
        return commands
