"""A danger-aware safety layer: the danger state of a laser scan overrides any controller.

The simulated SCITOS carries a laser beside its sonar ring (:func:`pipeline.sim.hokuyo_240`,
mounted ``mount_x`` ahead of the centre, as on the real robot). Every step the scan is cut
into the four parts of the danger labeller (:mod:`pipeline.features.danger`: left/right ×
inner 0..45° / outer 45..90°), each part's nearest valid reading gives its state by the
labeller's own thresholds (:func:`~pipeline.features.danger.classify_nearest`), and the worse
part is the side's state. In the loop this is the labeller's geometry, not a fitted
classifier: the fitted danger classifiers re-learn exactly these thresholds from the same
nearest distances (a decision tree is exact on them, see ``pipeline/features/danger.py``), and
the geometry costs a few microseconds per robot where a scikit-learn call per step would cost
a millisecond.

The override (:func:`safety_override`), by the scan's state (the worse side):

* not in view, in view & safe: the controller's command unchanged;
* avoidance needed: (v, ω) both scaled by ``slow_factor`` (the same path, slower). The
  default is 1.0, no slowing: a wall follower lives in "avoidance needed" (its followed wall
  is within 1 m of the inner part at the band's mid line, and every corner ahead is), so a
  slowing layer halved the UCI rule's speed for most of a run without ever stopping it; at
  half speed the rule spent twice as long beside the people of ``second_room`` and lost the
  upper arm's wall in 3 of 20 runs where alone it lost it in 1 (issue 11, replay_people);
* dangerous: stop (v = 0) and yield, standing still for up to ``yield_s`` (a person who
  reacts walks round, and the wall follower then carries on undisturbed); if the danger is
  still there, turn away from the worse side at ``turn_rate`` (ties: towards the side whose
  nearest reading is farther): a round robot turning on the spot sweeps no new ground, so the
  turn itself cannot collide;
* terminal: as dangerous, and back off at ``reverse_speed`` meanwhile.

**The forecast** (``forecast_s`` > 0, the early warning in the loop): each part's nearest
reading is extrapolated ``forecast_s`` ahead, kinematically, at the speed at which *what it
sees* closes in — the part's range rate over the last ``forecast_lag_s`` (the quantity of
:mod:`pipeline.features.danger_trend`'s ``kinematic_state`` on the real logs; the earlier
scan turned by the robot's own rotation since, :func:`rotated_scan`) less the robot's own
share of it, its applied speed times the cosine of the part's mid angle:
``closing = -rate - v_applied cos(angle)``, clipped to [0, ``max_closing``] (a new object
entering a part is a jump of its nearest reading, not a speed). It is the state 0.5 s ahead
if the robot stood still — the question a layer that can stop asks. (With the robot's own
commanded speed kept in it, every corner of a wall follower's route forecast "dangerous":
the UCI rule was overridden a median 38 s per run in ``second_room`` and, handed back beside
the pillar, turned into it; its own approach to walls is the state now's job.) The layer
then acts on the worse of the state now and the state forecast, per side: stop and yield at
"dangerous" ahead before it is dangerous now (backing off stays for a terminal state now).

**Yielding to people** (``yield_range`` > 0; off by default). A wall follower's own reflex
is the danger among people: the UCI rule turns sharp right at anything within 0.9 m ahead, a
person included, and so leaves its wall and circles in the open (issue 11: the failed
``second_room`` runs of every wall follower, 15-25 % of them, and never a collision). The
layer therefore tells what moves from what stands: each hit point of the front sector
(``yield_half_angle_deg``) within ``yield_range`` is compared with the surface the scan of
``motion_lag_s`` before saw, moved into the current frame by odometry (the commands given,
integrated; :func:`pipeline.features.scan_motion.residuals`); ``min_moving_beams`` hits
farther than ``moving_m`` off it are something that moved. While motion was seen ahead
within ``yield_memory_s`` and the controller would swerve (``|omega| >= yield_turn``), the
robot stands still instead — people who react walk round a robot that stands — for at most
``max_wait_s`` per wait; a terminal state still backs off, and once the dangerous state's
own ``yield_s`` has run out its turn away wins. Walls and furniture never move, so a robot
alone never waits (tests/sim/test_safety.py). ``yield_hold_s`` > 0: a danger that clears for
less than this does not restart ``yield_s`` (a person pressed against a standing robot
flickers between "dangerous" and "avoidance needed", and the robot then stood still for the
rest of the run).

**Creeping past people** (``yield_speed`` > 0; off by default). In a corridor the stream of
people never clears: a robot that stands while it yields waits out its time limit (issue 11,
``corridor_people``: the rule + layer stood ~80 s of its 133 s with a person within 1.5 m, and
reached the end in 0 of 20 runs). With ``yield_speed`` the yielding robot drives straight on
at that speed instead (the swerve stays suppressed: the heading is kept, people who react walk
round), except at a dangerous state (the danger rule stops it) and while something that moved
is within ``creep_person_m`` of the laser ahead or beside (the front sector and
``MOTION_PAD``; the outer parts are dangerous only at 0.1 m, and a robot creeping past a person
beside it ran into them). ``max_wait_s`` then counts only the steps the robot stood still.

Control is handed back once the state has been below dangerous for ``hold_s`` (the layer
keeps turning a little longer, so it does not flicker between the two controllers).
:class:`SafetyLayer` wraps any controller ``readings -> commands`` whose readings are followed
by the laser's columns (``BatchSim(..., laser=...)``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from pipeline.features.danger import (
    AVOIDANCE_NEEDED,
    DANGEROUS,
    TERMINAL,
    DangerParams,
    classify_nearest,
)
from pipeline.features.laser_sectors import ANGLE_TOL, beam_angles, rep117_distances
from pipeline.sim.sensors import Laser


@dataclass(frozen=True)
class SafetyPolicy:
    """How the layer overrides: see the module docstring."""

    slow_factor: float = 1.0
    turn_rate: float = 0.8  # rad/s
    reverse_speed: float = 0.05  # m/s, at terminal
    yield_s: float = 2.0  # stand still this long before turning away
    hold_s: float = 0.5
    forecast_s: float = 0.0  # > 0: also act on the state this far ahead (the forecast)
    forecast_lag_s: float = 0.33  # range rate over this long
    max_closing: float = 2.0  # m/s, closing speeds clipped to this
    # > 0: yield to what moves ahead (see the module docstring, "Yielding to people"): stand
    # still while a moving thing is within this range (m, from the laser) of the front sector
    yield_range: float = 0.0
    yield_half_angle_deg: float = 60.0  # the front sector: bearings within +- this
    moving_m: float = 0.08  # a hit point this far from the earlier scan's surface moved
    motion_lag_s: float = 0.33  # ... over this long (odometry-compensated)
    min_moving_beams: int = 3  # beams in the front sector that must see motion
    yield_memory_s: float = 1.0  # keep waiting this long after motion was last seen ahead
    max_wait_s: float = 10.0  # hand back after waiting this long (a person who stays put)
    # > 0: wait only while the controller would swerve (|omega| >= this, rad/s) meanwhile
    yield_turn: float = 0.0
    # > 0: a danger that clears for less than this (s) does not restart the dangerous state's
    # yield_s (a person pressed against a standing robot flickers dangerous / avoidance needed,
    # and without this the robot never turns away: it stands still for the rest of the run)
    yield_hold_s: float = 0.0
    # > 0: while yielding to a mover ahead, drive straight on at this speed (m/s) instead of
    # standing still ("creep": the swerve suppressed, the heading kept), never at a dangerous
    # state (the danger rule stops it) and only while nothing that moves is within
    # creep_person_m (from the laser) ahead or beside (the front sector and MOTION_PAD: the
    # outer parts are dangerous only at 0.1 m, and a robot creeping past a person beside it
    # ran into them)
    yield_speed: float = 0.0
    creep_person_m: float = 0.0
    danger: DangerParams = field(default_factory=DangerParams)

    def __post_init__(self) -> None:
        if not (0.0 <= self.slow_factor <= 1.0 and self.turn_rate >= 0.0
                and self.reverse_speed >= 0.0 and self.hold_s >= 0.0 and self.yield_s >= 0.0
                and self.forecast_s >= 0.0 and self.forecast_lag_s > 0.0
                and self.max_closing > 0.0 and self.yield_range >= 0.0
                and 0.0 < self.yield_half_angle_deg <= 180.0 and self.moving_m > 0.0
                and self.motion_lag_s > 0.0 and self.min_moving_beams >= 1
                and self.yield_memory_s >= 0.0 and self.max_wait_s >= 0.0
                and self.yield_turn >= 0.0 and self.yield_hold_s >= 0.0
                and self.yield_speed >= 0.0 and self.creep_person_m >= 0.0):
            raise ValueError(f"SafetyPolicy needs 0 <= slow_factor <= 1, turn_rate, "
                             f"reverse_speed, yield_s, hold_s, forecast_s >= 0 and "
                             f"forecast_lag_s, max_closing > 0, yield_range >= 0, "
                             f"0 < yield_half_angle_deg <= 180, moving_m, motion_lag_s > 0, "
                             f"min_moving_beams >= 1 and yield_memory_s, max_wait_s, "
                             f"yield_turn, yield_hold_s, yield_speed, creep_person_m >= 0, "
                             f"got {self}")


class ScanDanger:
    """The labeller's per-part geometry for one scanner, precomputed: ``sides(ranges)`` ->
    (left state, right state, left nearest, right nearest), each (N,)."""

    def __init__(self, angle_min: float, angle_increment: float, n_beams: int,
                 range_min: float, range_max: float, params: DangerParams | None = None) -> None:
        params = DangerParams() if params is None else params
        self.range_min, self.range_max, self.params = range_min, range_max, params
        angles = beam_angles(n_beams, angle_min, angle_increment)
        self.masks = {part: (angles >= lo - ANGLE_TOL) & (angles <= hi + ANGLE_TOL)
                      for part, (lo, hi) in params.part_bounds().items()}

    def nearest(self, ranges: np.ndarray) -> dict[str, np.ndarray]:
        """Per part, the nearest valid reading (N,) (+inf: nothing seen)."""
        d = rep117_distances(ranges, self.range_min, self.range_max, invalid="ignore")
        d = np.where(np.isnan(d), np.inf, d)
        return {part: d[:, mask].min(axis=1) if mask.any() else np.full(len(d), np.inf)
                for part, mask in self.masks.items()}

    def sides(self, ranges: np.ndarray) -> tuple[np.ndarray, ...]:
        return self.part_sides(self.nearest(ranges))

    def part_sides(self, near: dict[str, np.ndarray]) -> tuple[np.ndarray, ...]:
        """(left state, right state, left nearest, right nearest) of per-part nearest
        distances (N,) each, as :meth:`nearest` gives them."""
        states = {part: classify_nearest(d, part.split("_")[1], self.params)
                  for part, d in near.items()}
        left = np.maximum(states["left_inner"], states["left_outer"])
        right = np.maximum(states["right_inner"], states["right_outer"])
        return (left, right, np.minimum(near["left_inner"], near["left_outer"]),
                np.minimum(near["right_inner"], near["right_outer"]))


def forecast_nearest(now: dict[str, np.ndarray], before: dict[str, np.ndarray],
                     elapsed: float, v_applied: np.ndarray, horizon: float,
                     max_closing: float) -> dict[str, np.ndarray]:
    """Per part, the nearest reading extrapolated ``horizon`` s ahead at the speed at which
    what it sees closes in (see the module docstring): ``now`` and ``before`` (``elapsed`` s
    earlier) per-part nearest distances (N,) (+inf: nothing seen; such a part is not
    forecast); ``v_applied`` (N,) the robot's mean speed over that time."""
    out = {}
    for part, d in now.items():
        seen = np.isfinite(d) & np.isfinite(before[part])
        rate = np.where(seen, d - np.where(seen, before[part], 0.0), 0.0) / elapsed
        closing = -rate - v_applied * PART_COSINE[part.split("_")[1]]
        closing = np.clip(np.where(seen, closing, 0.0), 0.0, max_closing)
        out[part] = np.where(seen, np.maximum(d - closing * horizon, 0.0), d)
    return out


#: Beams either side of the yield's front sector that motion is also compared on (rad).
MOTION_PAD = math.radians(45.0)

#: Cosine of a part's mid angle (inner 0..45°, outer 45..90°): the share of the robot's own
#: forward speed in the range rate of what the part sees.
PART_COSINE = {"inner": math.cos(math.radians(22.5)), "outer": math.cos(math.radians(67.5))}


def safety_override(commands: np.ndarray, left_state: np.ndarray, right_state: np.ndarray,
                    left_nearest: np.ndarray, right_nearest: np.ndarray,
                    policy: SafetyPolicy | None = None,
                    yielding: np.ndarray | None = None) -> np.ndarray:
    """(N, 2) commands after the override for the danger states and nearest readings of the
    two sides (all (N,)); see the module docstring for the rule per state. ``yielding`` (N,)
    bool: the robot is still within its ``yield_s`` of standing still (no turning yet);
    None = not yielding (turn away at once)."""
    policy = SafetyPolicy() if policy is None else policy
    out = np.array(commands, dtype=np.float64, copy=True)
    state = np.maximum(left_state, right_state)
    slow = state == AVOIDANCE_NEEDED
    out[slow] *= policy.slow_factor
    stop = state >= DANGEROUS
    left_worse = (left_state > right_state) | ((left_state == right_state)
                                               & (left_nearest < right_nearest))
    away = np.where(left_worse, -1.0, 1.0)  # turn right (ω < 0) away from a worse left side
    out[stop, 0] = np.where(state[stop] == TERMINAL, -policy.reverse_speed, 0.0)
    turn = away * policy.turn_rate
    if yielding is not None:
        turn = np.where(yielding, 0.0, turn)
    out[stop, 1] = turn[stop]
    return out


class SafetyLayer:
    """``controller`` (readings (N, n_inner) -> commands (N, 2)) behind the safety layer.

    Readings: the first ``n_inner`` columns go to the controller, the next ``laser.n_beams``
    are the laser's. ``dt`` is the control period (for ``hold_s``). Counts per robot: ``steps``
    seen, ``slowed`` and ``overridden`` (stopped/turning) steps, ``engagements`` (free ->
    overridden transitions); they start at the first call, for that call's N robots
    (:meth:`reset` clears them for a new batch)."""

    def __init__(self, controller: Callable[[np.ndarray], np.ndarray], laser: Laser,
                 n_inner: int, dt: float, policy: SafetyPolicy | None = None) -> None:
        policy = SafetyPolicy() if policy is None else policy
        self.controller, self.laser, self.n_inner, self.policy = controller, laser, n_inner, policy
        self.danger = ScanDanger(laser.angle_min, laser.angle_increment, laser.n_beams,
                                 laser.range_min, laser.range_max, policy.danger)
        self.hold_steps = int(math.ceil(policy.hold_s / dt)) if policy.hold_s > 0 else 0
        self.yield_steps = int(math.ceil(policy.yield_s / dt)) if policy.yield_s > 0 else 0
        self.lag_steps = max(1, int(round(policy.forecast_lag_s / dt)))
        self.motion_steps = max(1, int(round(policy.motion_lag_s / dt)))
        self.memory_steps = int(math.ceil(policy.yield_memory_s / dt))
        self.wait_steps = int(math.ceil(policy.max_wait_s / dt))
        self.yield_hold_steps = int(math.ceil(policy.yield_hold_s / dt))
        self.dt = dt
        # Motion is measured on the beams of the front sector and MOTION_PAD either side (the
        # most a robot turns within motion_lag_s), in order of bearing: a 360-degree scan's
        # beams either side of straight ahead are then neighbours (the residuals do not wrap).
        bearing = beam_angles(laser.n_beams, laser.angle_min, laser.angle_increment)
        bearing = np.arctan2(np.sin(bearing), np.cos(bearing))
        half = math.radians(policy.yield_half_angle_deg)
        keep = np.flatnonzero(np.abs(bearing) <= half + MOTION_PAD)
        self._cols = keep[np.argsort(bearing[keep], kind="stable")]
        self._angles = bearing[self._cols]
        self._ahead = np.abs(self._angles) <= half
        self._ahead_cols = self._cols[self._ahead]
        self._since: np.ndarray | None = None

    def reset(self, n: int | None = None) -> None:
        """Clear the per-robot state and counts (for ``n`` robots; None: at the next call)."""
        if n is None:
            self._since = None
            return
        self._since = np.full(n, np.iinfo(np.int64).max // 2)  # "long ago"
        self._turn = np.zeros(n)
        self._engaged = np.zeros(n, dtype=bool)
        self._danger_run = np.zeros(n, dtype=np.int64)
        self.steps, self.slowed = np.zeros(n, np.int64), np.zeros(n, np.int64)
        self.overridden, self.engagements = np.zeros(n, np.int64), np.zeros(n, np.int64)
        self.forecast_only = np.zeros(n, np.int64)  # overridden for a danger only forecast
        self._scan_history: list[np.ndarray] = []  # the last lag_steps scans ...
        self._command_history: list[np.ndarray] = []  # ... and the commands given since
        self.waiting = np.zeros(n, np.int64)  # steps stood still yielding to a mover ahead
        self.yields = np.zeros(n, np.int64)  # yield engagements
        self._pose = np.zeros((n, 3))  # odometry (the commands integrated), for motion
        self._motion_history: list[tuple[np.ndarray, np.ndarray]] = []  # (scan, laser pose)
        self._seen_moving = np.full(n, np.iinfo(np.int64).max // 2)  # steps since
        self._waited = np.zeros(n, np.int64)  # steps of the current wait
        self._recent = np.zeros(n, dtype=bool)  # motion seen ahead within yield_memory_s
        self._moved_near = np.full(n, np.inf)  # nearest moved hit (creep_person_m)

    def __call__(self, readings: np.ndarray) -> np.ndarray:
        """Commands (N, 2) for readings (N, n_inner + laser beams)."""
        readings = np.asarray(readings, dtype=np.float64)
        if self._since is None or len(self._since) != len(readings):
            self.reset(len(readings))
        base = self.controller(readings[:, :self.n_inner])
        scan = readings[:, self.n_inner:self.n_inner + self.laser.n_beams]
        near = self.danger.nearest(scan)
        left, right, near_left, near_right = self.danger.part_sides(near)
        now_dangerous = np.maximum(left, right) >= DANGEROUS
        if self.policy.forecast_s > 0:
            left, right, near_left, near_right = self._with_forecast(
                scan, near, left, right, near_left, near_right)
        danger_now = np.maximum(left, right) >= DANGEROUS
        if self.yield_hold_steps:  # the run survives a short clearing (counted, not reset)
            self._danger_run = np.where(
                danger_now, self._danger_run + 1,
                np.where(self._since < self.yield_hold_steps, self._danger_run, 0))
        else:
            self._danger_run = np.where(danger_now, self._danger_run + 1, 0)
        out = safety_override(base, left, right, near_left, near_right, self.policy,
                              yielding=self._danger_run <= self.yield_steps)
        # the mover wait is decided on this step's scan (before the turn a danger holds)
        wait = (self._yield(scan, base) if self.policy.yield_range > 0
                else np.zeros(len(out), dtype=bool))
        self._since = np.where(danger_now, 0, self._since + 1)
        self._turn = np.where(danger_now, out[:, 1], self._turn)
        holding = ~danger_now & (self._since <= self.hold_steps)
        out[holding] = np.column_stack([np.zeros(holding.sum()), self._turn[holding]])
        if self.policy.yield_range > 0:
            # stand still (or go straight on at yield_speed where it is not dangerous), unless
            # terminal now (backing off stays the danger rule's) and not once the danger
            # rule's own yield_s ran out (it turns away on the spot)
            still = wait & (np.maximum(left, right) < TERMINAL) & ~(
                danger_now & (self._danger_run > self.yield_steps))
            out[still] = 0.0
            creep = still & ~danger_now & (self._moved_near > self.policy.creep_person_m)
            out[creep, 0] = self.policy.yield_speed
            self._waited = np.where(self._recent, self._waited + (wait & (out[:, 0] <= 0)), 0)
            self.waiting += wait
            self.yields += wait & (self._waited == 1)
            self._odometry(out)
        engaged = danger_now | holding | wait
        self.steps += 1
        self.slowed += ~engaged & (np.maximum(left, right) == AVOIDANCE_NEEDED)
        self.overridden += engaged
        self.forecast_only += danger_now & ~now_dangerous
        self.engagements += engaged & ~self._engaged
        self._engaged = engaged
        if self.policy.forecast_s > 0:
            self._command_history = [*self._command_history, out][-self.lag_steps:]
        return out

    def moving_ahead(self, scan: np.ndarray, scan_then: np.ndarray, pose_now: np.ndarray,
                     pose_then: np.ndarray) -> np.ndarray:
        """(N,) bool: at least ``min_moving_beams`` hits of ``scan`` within ``yield_range`` of
        the front sector lie farther than ``moving_m`` from the surface ``scan_then`` saw (both
        (N, B), taken at laser poses (N, 3) in the odometry frame): something there moved."""
        from pipeline.features.scan_motion import residuals

        scan, scan_then = scan[:, self._cols], scan_then[:, self._cols]
        near = np.isfinite(scan) & (scan > 0) & (scan <= self.policy.yield_range)
        zone = self._ahead[None, :] & near
        # with yield_speed, the pad beams are compared too (a person beside the robot)
        compared = near if self.policy.yield_speed > 0 else zone
        # only these beams are compared (the kernel skips a beam without a hit)
        res = residuals(np.where(compared, scan, np.nan), scan_then, pose_now, pose_then,
                        self._angles)
        # NaN: no earlier surface near the beam at all (nothing to compare): not "moved"
        moved_any = compared & (np.nan_to_num(res, nan=0.0) > self.policy.moving_m)
        moved = zone & moved_any
        self._last_moving_beams = moved.sum(axis=1)
        # the nearest hit that moved, ahead or beside (front sector + MOTION_PAD)
        self._last_moved_near = np.where(moved_any, scan, np.inf).min(axis=1)
        return self._last_moving_beams >= self.policy.min_moving_beams

    def _laser_pose(self) -> np.ndarray:
        x, y, th = self._pose.T
        m = self.laser.mount_x
        return np.column_stack([x + m * np.cos(th), y + m * np.sin(th), th])

    def _yield(self, scan: np.ndarray, base: np.ndarray) -> np.ndarray:
        """(N,) bool: wait this step. A robot waits while motion was seen ahead within the
        last ``yield_memory_s`` and the current wait is under ``max_wait_s``; after a full
        wait it goes on (not waiting again until the front sector has been still for
        ``yield_memory_s``)."""
        pose = self._laser_pose()
        history = self._motion_history
        self._motion_history = [*history, (scan, pose)][-self.motion_steps:]
        if len(history) < self.motion_steps:
            return np.zeros(len(scan), dtype=bool)
        scan_then, pose_then = history[0]
        # Motion is only measured where it could matter (a cost of the scan's size per robot):
        # something within range ahead and, with yield_turn, a controller about to swerve.
        ranges = scan[:, self._ahead_cols]
        near = np.isfinite(ranges) & (ranges > 0) & (ranges <= self.policy.yield_range)
        ask = near.any(axis=1)
        if self.policy.yield_turn > 0:
            ask &= np.abs(base[:, 1]) >= self.policy.yield_turn
        moving = np.zeros(len(scan), dtype=bool)
        self.moving_beams = np.zeros(len(scan), dtype=np.int64)
        self._moved_near = np.full(len(scan), np.inf)
        if ask.any():
            moving[ask] = self.moving_ahead(scan[ask], scan_then[ask], pose[ask], pose_then[ask])
            self.moving_beams[ask] = self._last_moving_beams
            self._moved_near[ask] = self._last_moved_near
        self._seen_moving = np.where(moving, 0, self._seen_moving + 1)
        recent = self._seen_moving <= self.memory_steps
        wait = recent & (self._waited < self.wait_steps)
        if self.policy.yield_turn > 0:
            wait &= np.abs(base[:, 1]) >= self.policy.yield_turn
        # a wait that ran out stays over while motion keeps being seen ahead; the steps are
        # counted by __call__ (only those the robot stood still: driving on is no wait)
        self._recent = recent
        return wait

    def _odometry(self, commands: np.ndarray) -> None:
        """Dead reckoning of the commands just given over one control period."""
        v, w = commands[:, 0], commands[:, 1]
        th = self._pose[:, 2]
        mid = th + 0.5 * w * self.dt
        self._pose = np.column_stack([self._pose[:, 0] + v * self.dt * np.cos(mid),
                                      self._pose[:, 1] + v * self.dt * np.sin(mid),
                                      th + w * self.dt])

    def _with_forecast(self, scan: np.ndarray, near: dict[str, np.ndarray],
                       *now: np.ndarray) -> tuple[np.ndarray, ...]:
        """The worse of the side states now and forecast ``forecast_s`` ahead (the nearest
        readings of the worse part go with the state they belong to); before a full lag of
        history exists, the state now alone."""
        history = self._scan_history
        self._scan_history = [*history, scan][-self.lag_steps:]
        if len(history) < self.lag_steps:
            return now
        commands = np.asarray(self._command_history)  # (lag, N, 2): what moved it since
        before = self.danger.nearest(rotated_scan(history[0], commands[:, :, 1].sum(axis=0)
                                                  * self.dt, self.laser))
        ahead = forecast_nearest(near, before, self.lag_steps * self.dt,
                                 commands[:, :, 0].mean(axis=0), self.policy.forecast_s,
                                 self.policy.max_closing)
        fl, fr, fnl, fnr = self.danger.part_sides(ahead)
        left, right, near_left, near_right = now
        # A forecast stops the robot; only a terminal state now backs it off.
        fl, fr = np.minimum(fl, DANGEROUS), np.minimum(fr, DANGEROUS)
        return (np.maximum(left, fl), np.maximum(right, fr),
                np.minimum(near_left, fnl), np.minimum(near_right, fnr))


def rotated_scan(ranges: np.ndarray, turned: np.ndarray, laser: Laser) -> np.ndarray:
    """An earlier scan (N, B) as seen from the robot's heading after it has ``turned`` (N,)
    rad since: beam j now looks where beam j + turned / increment looked then (+inf where
    that was outside a scanner's span; a 360° scanner wraps round). Without this, a robot
    turning on the spot sweeps a wall through a part, whose nearest reading then "closes in"
    at the turn's speed, not the wall's."""
    n = ranges.shape[1]
    shift = np.rint(np.asarray(turned) / laser.angle_increment).astype(np.int64)
    index = np.arange(n)[None, :] + shift[:, None]
    if abs(n * laser.angle_increment - 2 * math.pi) < 1.5 * laser.angle_increment:
        return np.take_along_axis(ranges, index % n, axis=1)
    inside = (index >= 0) & (index < n)
    taken = np.take_along_axis(ranges, np.clip(index, 0, n - 1), axis=1)
    return np.where(inside, taken, np.inf)
