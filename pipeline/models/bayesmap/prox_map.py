"""BM_prox, the proximity map: location L = (Dir, Prox) of the nearest obstacle (12 × 3 = 36
values, index (Dir + 5) · 3 + Prox), action Rot ∈ {−1, 0, +1} (index Rot + 1), perception the 16
proximity readings. Its behaviours are goals over L_t+dt:

* ``ball_pushing``: Dir 0, Prox 2 (the ball close ahead) — asked as a goal over
  (L_t, L_t+dt), ``ball_pushing_goal``: from an obstacle at Dir ≠ 0 (Prox ≥ 1), the goal is also
  "it comes nearer to ahead and stays near" (|Dir_t+dt| < |Dir_t|, Prox_t+dt ≥ 1). The published
  goal alone is out of one dt's reach from the ball abeam (Dir ±3 at Prox 2 needs ~90° of
  turning, dt 0.7 s gives ~30°): the answer came from the learned Gaussians' far tails, decided
  by their variances rather than their means, and under the seed-0 map said "drive straight"
  (1.00) with the ball abeam: at 60 s the robot drove past a ball that had rolled off its
  centre line and lost it (full size 19/20, map seed 2 17/20);
* ``wall_left``: Dir −2 / −3 / −4 at Prox 1 when the current Prox is 0 / 1 / 2 (steer towards a
  far wall, keep a wall at the right distance abeam, steer away from a near one);
  ``wall_right``: the mirror image, Dir +2 / +3 / +4; with ``wall_goal = "progress"``
  (``wall_following_progress_goal``) a goal over (L_t, L_t+dt): that cell, or progress towards
  it within one dt (issue 9, s8: the cell alone is out of one dt's reach from most places, and
  the answer came from the Gaussians' tails);
* ``avoidance``: nothing near (Prox 0, any Dir); at Prox 1 anything off the axis
  (|Dir| ≥ 2, ``AVOID_MIN_DIR``); at Prox 2 only abeam or behind (|Dir| ≥ 3): at a fixed forward
  speed an obstacle beside or behind cannot be hit. (A goal of Prox 0 alone says nothing once
  the robot is close: turning in place does not change Prox within dt. With Prox 1 safe only at
  |Dir| ≥ 3, an obstacle dead ahead at Prox 1 cannot reach the goal in one dt of turning (30° or
  so), every action looked alike (0.36 / 0.29 / 0.36) and at 60 s the robot drove on into
  contact in 5 of 20 runs; turned at Prox 2 it is too late: the turning radius v/ω = 10 cm.)
  That goal over L_t+dt alone (``avoidance_goal = "cells"``) still leaves two cases flat or
  wrong (issue 9, traced at 60 s): the obstacle dead ahead at Prox 1 (|Dir| ≥ 2 is two bins
  away, out of one dt's reach: 0.33 / 0.34 / 0.33, the robot drove on to Prox 2 where a
  head-on wall is hit whatever it does — a 10 cm turning radius needs the centre ≥ 26 cm from
  the wall), and a wall abeam at Prox 2 (counted safe, 0.49 / 0.49 / 0.02: driving on at 6° to
  the wall closed the last centimetre). ``avoidance_progress_goal`` (``"progress"``), a goal
  over (L_t, L_t+dt) as ball pushing's: safe cells (Prox 0; Prox 1 at |Dir| ≥ 2; Prox 2 only
  behind, |Dir| ≥ 4, where driving on opens the distance) or progress within one dt — the
  obstacle farther (Prox down, not nearer to ahead) or turned away from (same Prox, |Dir|
  up).

The object (issue 9): with a ball sensor model (``ball_sensor``, P(Px_i | Dir Prox, O = ball),
learned from placements in front of the ball as the wall's is from placements in front of a
wall) the location is (Dir, Prox, O), O ∈ {wall, ball}: a ball lights fewer sensors than a wall
(at Prox 2 ahead: 2 sensors above 100 against 6). Ball pushing's goal is about the ball, so its
question is asked with O = ball, P(Rot | p, O = ball, goal), from P(L_t | p, O = ball)
(``location_posterior``): the published map locates "the nearest obstacle", and a ball that
rolled along a wall to beside the robot left the wall dead ahead at Prox 2 — the goal
satisfied, the robot pushing the wall. The other behaviours are about any obstacle and keep
P(L_t | p, O = wall) (the wall's model, as published). ``object_posterior``: P(O = ball | p).

The current Prox of the wall-following rule is the most probable one under P(L_t | p).
P(L_t | p) is the reading's alone, or (``posterior(readings, prior)``) filtered: the prior
``predict_location`` carries the last posterior through the prediction term and the action
held for dt.

Wall seeking (``seek=True`` for the wall followers, until a wall is first perceived): out of
sensor range (Prox 0) every Dir reads alike, so the wall-following goal Dir −2 at Prox 1 is
answered from a nearly flat Dir posterior, and the learned term (one step of dt: only a wall just
beyond range can be reached, best by turning towards it) makes the robot circle on the spot.
The seeking question is P(Rot | p, L_t+dt = L_t): "keep what surrounds me as it is" — answered
by driving straight on (turning changes Dir), so the robot crosses open space until a wall comes
into range, as the published system combined a go-ahead behaviour with wall following. Its goal
depends on L_t as well as L_t+dt (``SEEK_GOAL`` is the (L_t, L_t+dt) identity).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Self

import numpy as np

from pipeline.models.bayesmap.controller import PUBLISHED, DecisionSettings
from pipeline.models.bayesmap.inversion import action_distribution, goal_table, pair_goal_table
from pipeline.models.bayesmap.terms import GaussianSensorModel, GaussianTransition, TransitionCPT

N_DIR, N_PROX, N_ACTIONS = 12, 3, 3
N_LOCATIONS = N_DIR * N_PROX
BEHAVIOURS = ("ball_pushing", "wall_left", "wall_right", "avoidance")
#: The behaviours with a wall-seeking phase.
SEEKING = ("wall_left", "wall_right")
#: The seeking goal over (L_t, L_t+dt): the location unchanged.
SEEK_GOAL = np.eye(N_LOCATIONS)
_FORMAT = "BMProx/1"
#: avoidance: the smallest |Dir| counted safe at Prox 1 and Prox 2 (Prox 0 is always safe).
AVOID_MIN_DIR = {1: 2, 2: 3}
#: avoidance with the progress goal: the smallest |Dir| safe to stay at (behind: ≥ 120°).
AVOID_PROGRESS_MIN_DIR = {1: 2, 2: 4}
AVOIDANCE_GOALS = ("cells", "progress")
#: wall following: the published target cells, or those or progress towards them.
WALL_GOALS = ("cells", "progress")
#: The target Dir of left wall following at current Prox 0 / 1 / 2 (right: the mirror image).
WALL_TARGET_DIR = (-2, -3, -4)


def loc(direction: int, prox: int) -> int:
    return (direction + 5) * N_PROX + prox


def ball_pushing_goal() -> np.ndarray:
    """(L, L) goal over (L_t, L_t+dt) of ball pushing: L_t+dt = (Dir 0, Prox 2) from anywhere;
    from an obstacle seen off the axis (Dir_t ≠ 0, Prox_t ≥ 1) also any L_t+dt nearer to ahead
    and still near (|Dir_t+dt| < |Dir_t|, Prox_t+dt ≥ 1): progress within one dt."""
    d, p = np.arange(N_LOCATIONS) // N_PROX - 5, np.arange(N_LOCATIONS) % N_PROX
    nearer = ((d[:, None] != 0) & (p[:, None] >= 1) & (p[None, :] >= 1)
              & (np.abs(d[None, :]) < np.abs(d[:, None])))
    goal = nearer.astype(np.float64)
    goal[:, loc(0, 2)] = 1.0
    return goal


def avoidance_progress_goal() -> np.ndarray:
    """(L, L) goal over (L_t, L_t+dt) of avoidance (``avoidance_goal = "progress"``):
    L_t+dt safe (Prox 0; Prox 1 at |Dir| ≥ 2; Prox 2 at |Dir| ≥ 4), or, from an obstacle
    within range (Prox_t ≥ 1), progress away from it within one dt: Prox_t+dt < Prox_t with
    |Dir_t+dt| ≥ |Dir_t|, or the same Prox with |Dir_t+dt| > |Dir_t| (turned away)."""
    d, p = np.arange(N_LOCATIONS) // N_PROX - 5, np.arange(N_LOCATIONS) % N_PROX
    ad = np.abs(d)
    safe = ((p == 0) | ((p == 1) & (ad >= AVOID_PROGRESS_MIN_DIR[1]))
            | ((p == 2) & (ad >= AVOID_PROGRESS_MIN_DIR[2])))
    farther = (p[None, :] < p[:, None]) & (ad[None, :] >= ad[:, None])
    turned = (p[None, :] == p[:, None]) & (ad[None, :] > ad[:, None])
    progress = (p[:, None] >= 1) & (farther | turned)
    return (safe[None, :] | progress).astype(np.float64)


def wall_following_progress_goal(side: str, prox_now: int) -> np.ndarray:
    """(L, L) goal over (L_t, L_t+dt) of wall following on ``side`` at current Prox
    ``prox_now`` (``wall_goal = "progress"``): L_t+dt the published target (Dir ∓2/3/4 at
    Prox 1), or progress towards it within one dt — the Dir offset to the target (30° bins,
    the short way round) and |Prox − 1| both no larger, one of them smaller. From most places
    the robot is the target is out of one dt's reach (one to two bins of turning): asked alone,
    the answer came from the learned Gaussians' far tails (issue 9, traced: at Dir −4, Prox 0
    the left follower turned right, away from the wall it had just lost, 0.75)."""
    td = WALL_TARGET_DIR[prox_now] * (1 if side == "left" else -1)
    target = loc(td, 1)
    d, p = np.arange(N_LOCATIONS) // N_PROX - 5, np.arange(N_LOCATIONS) % N_PROX
    delta = np.minimum(np.abs(d - td), N_DIR - np.abs(d - td))
    e = np.abs(p - 1)
    no_worse = (delta[None, :] <= delta[:, None]) & (e[None, :] <= e[:, None])
    better = (delta[None, :] < delta[:, None]) | (e[None, :] < e[:, None])
    goal = (no_worse & better).astype(np.float64)
    goal[:, target] = 1.0
    return goal


def behaviour_goals(name: str, avoidance_goal: str = "cells",
                    wall_goal: str = "cells") -> list[np.ndarray]:
    """Goals, one per current Prox (0, 1, 2) — equal unless the rule uses it: a vector over
    L_t+dt, or an (L, L) matrix over (L_t, L_t+dt) (ball pushing; avoidance with
    ``avoidance_goal = "progress"``)."""
    def one(*cells: tuple[int, int]) -> np.ndarray:
        g = np.zeros(N_LOCATIONS)
        for d, p in cells:
            g[loc(d, p)] = 1.0
        return g

    if name == "ball_pushing":
        return [ball_pushing_goal()] * 3
    if name in ("wall_left", "wall_right"):
        if wall_goal not in WALL_GOALS:
            raise ValueError(f"unknown wall_goal {wall_goal!r}; known: {', '.join(WALL_GOALS)}")
        side = name.split("_")[1]
        if wall_goal == "progress":
            return [wall_following_progress_goal(side, k) for k in range(N_PROX)]
        mirror = 1 if side == "left" else -1
        return [one((mirror * t, 1)) for t in WALL_TARGET_DIR]
    if name == "avoidance":
        if avoidance_goal not in AVOIDANCE_GOALS:
            raise ValueError(f"unknown avoidance_goal {avoidance_goal!r}; known: "
                             f"{', '.join(AVOIDANCE_GOALS)}")
        if avoidance_goal == "progress":
            return [avoidance_progress_goal()] * 3
        cells = [(d, 0) for d in range(-5, 7)]
        cells += [(d, 1) for d in range(-5, 7) if abs(d) >= AVOID_MIN_DIR[1]]
        cells += [(d, 2) for d in range(-5, 7) if abs(d) >= AVOID_MIN_DIR[2]]
        return [one(*cells)] * 3
    raise ValueError(f"unknown behaviour {name!r}; known: {', '.join(BEHAVIOURS)}")


def mirrored(lt: np.ndarray, a: np.ndarray, lt1: np.ndarray) -> tuple:
    """Transitions of the robot's mirror image: Dir → −Dir (6 stays 6: behind is behind),
    Rot → −Rot. The Koala and its sensors are left-right symmetric, so each observed transition
    is also evidence for its mirror image; learning from both makes left and right wall
    following mirror images of one another, as they should be."""
    def flip(index: np.ndarray) -> np.ndarray:
        d, p = index // N_PROX - 5, index % N_PROX
        return ((-d + 5) % N_DIR) * N_PROX + p

    return flip(np.asarray(lt)), N_ACTIONS - 1 - np.asarray(a), flip(np.asarray(lt1))


@dataclass
class BMProx:
    """The two learned terms and, per behaviour, the precomputed Q tables (3 × (L, A))."""

    sensor: GaussianSensorModel
    prediction: TransitionCPT | GaussianTransition
    dt: float
    ball_sensor: GaussianSensorModel | None = None   # P(Px | Dir Prox, O = ball)
    avoidance_goal: str = "cells"                     # or "progress" (see the module doc)
    wall_goal: str = "cells"                          # or "progress" (wall_following_progress_goal)
    ball_with_wall: bool = False                      # ball_log_likelihood: a wall may be near too
    #: How the behaviours decide in closed loop (controller.Controller); the default: drawn,
    #: unfiltered (the loop before issue 9's controller, and a JSON model without it).
    decision: DecisionSettings = field(default_factory=DecisionSettings)

    def __post_init__(self) -> None:
        def q(goal: np.ndarray) -> np.ndarray:
            table = self.prediction.table_
            return goal_table(table, goal) if goal.ndim == 1 else pair_goal_table(table, goal)

        self.tables = {b: np.stack([q(g) for g in self.goals(b)]) for b in BEHAVIOURS}
        self.seek_table = pair_goal_table(self.prediction.table_, SEEK_GOAL)

    def goals(self, behaviour: str) -> list[np.ndarray]:
        """The behaviour's goals under this map's choices (``behaviour_goals``)."""
        return behaviour_goals(behaviour, self.avoidance_goal, self.wall_goal)

    def posterior(self, readings: np.ndarray, prior: np.ndarray | None = None) -> np.ndarray:
        """(L,) P(L_t | p) for one reading vector; with ``prior`` (L,) P(L_t) — e.g. from
        ``predict_location`` — P(L_t | p) ∝ P(p | L_t) P(L_t) (a Bayes filter's update)."""
        if prior is None:
            return self.sensor.predict_proba(readings[None])[0]
        ll = self.sensor.log_likelihood(readings[None])[0]
        w = np.exp(ll - ll.max()) * prior
        return w / w.sum()

    def location_posterior(self, behaviour: str, readings: np.ndarray,
                           prior: np.ndarray | None = None) -> np.ndarray:
        """(L,) the location a behaviour's question is asked on: for ball pushing with a ball
        sensor model, P(L_t | p, O = ball) (the ball's Dir and Prox); otherwise
        :meth:`posterior` (the wall's)."""
        if behaviour != "ball_pushing" or self.ball_sensor is None:
            return self.posterior(readings, prior)
        ll = self.ball_log_likelihood(readings)
        w = np.exp(ll - ll.max()) * (1.0 if prior is None else np.asarray(prior))
        return w / w.sum()

    def ball_log_likelihood(self, readings: np.ndarray) -> np.ndarray:
        """(L,) log P(p | L_ball): the ball's sensor model alone, or with ``ball_with_wall``
        the ball and a wall both present, each sensor reading the nearer (the larger mean:
        the simulator's and the hardware's reading is that of the nearest surface), the wall's
        location marginalised under a uniform prior (its Prox 0 cells: no wall within range),
        log Σ_Lw P(Lw) Π_i N(p_i; μ_i, σ_i) with (μ_i, σ_i) those of whichever of the ball at
        L_ball and the wall at Lw has the larger mean at sensor i. Issue 9 (s8): pinned at a
        wall with the ball rolled beside it, the ball's model alone located the wall's
        readings as the ball ahead on the far side, and the robot turned away from the ball."""
        if self.ball_sensor is None:
            raise ValueError("ball_log_likelihood needs a ball sensor model")
        if not self.ball_with_wall:
            return self.ball_sensor.log_likelihood(readings[None])[0]
        mb, sb = self.ball_sensor.means_, self.ball_sensor.stds_
        mw, sw = self.sensor.means_, self.sensor.stds_
        wall = mw[None, :, :] > mb[:, None, :]                      # (L_ball, L_wall, sensor)
        mu = np.where(wall, mw[None], mb[:, None])
        sd = np.where(wall, sw[None], sb[:, None])
        z = (np.asarray(readings, dtype=np.float64) - mu) / sd
        ll = -0.5 * np.sum(z * z + 2.0 * np.log(sd), axis=2)        # constants dropped
        top = ll.max(axis=1, keepdims=True)
        return top[:, 0] + np.log(np.exp(ll - top).mean(axis=1))

    def object_posterior(self, readings: np.ndarray) -> float:
        """P(O = ball | p) over (Dir, Prox, O) with a uniform prior (needs ``ball_sensor``)."""
        if self.ball_sensor is None:
            raise ValueError("object_posterior needs a ball sensor model")
        ll = np.concatenate([self.sensor.log_likelihood(readings[None])[0],
                             self.ball_sensor.log_likelihood(readings[None])[0]])
        w = np.exp(ll - ll.max())
        return float(w[N_LOCATIONS:].sum() / w.sum())

    def predict_location(self, posterior: np.ndarray, action: int, mix: float) -> np.ndarray:
        """(L,) P(L_t+dt) = Σ_l P(l) P(L_t+dt | l, A = action), mixed with ``mix`` of a
        uniform (the map's own prediction term as a Bayes filter's motion step, valid for the
        action held for dt). Out of sensor range (Prox 0) every Dir reads alike: only this
        prior keeps where the wall went, so a follower that loses a wall turns back towards it
        rather than answering from noise."""
        pred = np.asarray(posterior) @ self.prediction.table_[:, action, :]
        return (1.0 - mix) * pred + mix / pred.shape[0]

    def current_prox(self, posterior: np.ndarray) -> int:
        return int(np.argmax(posterior.reshape(N_DIR, N_PROX).sum(axis=0)))

    def action_distribution(self, behaviour: str, posterior: np.ndarray,
                            seek: bool = False) -> np.ndarray:
        """(3,) P(Rot | p, goal of the behaviour); with ``seek`` a wall follower that perceives
        nothing near (current Prox 0) asks the seeking question instead."""
        prox = self.current_prox(posterior)
        if seek and behaviour in SEEKING and prox == 0:
            return action_distribution(posterior, self.seek_table)
        return action_distribution(posterior, self.tables[behaviour][prox])

    def to_json(self) -> str:
        pred = self.prediction
        if isinstance(pred, GaussianTransition):
            term = {"kind": "gaussian", "min_var": pred.min_var, "min_samples": pred.min_samples,
                    "shrinkage": pred.shrinkage,
                    "means": pred.means_.tolist(), "covs": pred.covs_.tolist()}
        else:
            term = {"kind": "cpt", "alpha": pred.alpha}
        term |= {"counts": pred.counts_.tolist(), "table": pred.table_.tolist()}
        out = {"format": _FORMAT, "dt": self.dt, "sensor": _sensor_json(self.sensor),
               "prediction": term, "avoidance_goal": self.avoidance_goal,
               "wall_goal": self.wall_goal}
        if self.ball_sensor is not None:
            out["ball_sensor"] = _sensor_json(self.ball_sensor)
        if self.ball_with_wall:  # written only when on: a model without it reads as before
            out["ball_with_wall"] = True
        out["decision"] = self.decision.to_dict()
        return json.dumps(out)

    @classmethod
    def from_json(cls, text: str) -> Self:
        d: dict[str, Any] = json.loads(text)
        if d.get("format") != _FORMAT:
            raise ValueError(f"not a {_FORMAT} model: format {d.get('format')!r}")
        sensor = _sensor_from_json(d["sensor"])
        ball = _sensor_from_json(d["ball_sensor"]) if "ball_sensor" in d else None
        t = d["prediction"]
        pred: TransitionCPT | GaussianTransition
        if t["kind"] == "gaussian":
            pred = GaussianTransition(N_DIR, N_PROX, N_ACTIONS, t["min_var"], t["min_samples"],
                                      t["shrinkage"])
            pred.means_, pred.covs_ = np.asarray(t["means"]), np.asarray(t["covs"])
        elif t["kind"] == "cpt":
            pred = TransitionCPT(N_LOCATIONS, N_ACTIONS, t["alpha"])
        else:
            raise ValueError(f"unknown prediction term kind {t['kind']!r} (gaussian or cpt)")
        pred.counts_, pred.table_ = np.asarray(t["counts"]), np.asarray(t["table"])
        decision = DecisionSettings.from_dict(d["decision"]) if "decision" in d else PUBLISHED
        return cls(sensor, pred, float(d["dt"]), ball, d.get("avoidance_goal", "cells"),
                   d.get("wall_goal", "cells"), bool(d.get("ball_with_wall", False)), decision)


def _sensor_json(sensor: GaussianSensorModel) -> dict:
    return {"min_std": sensor.min_std, "means": sensor.means_.tolist(),
            "stds": sensor.stds_.tolist()}


def _sensor_from_json(d: dict) -> GaussianSensorModel:
    sensor = GaussianSensorModel(N_LOCATIONS, d["min_std"])
    sensor.means_ = np.asarray(d["means"])
    sensor.stds_ = np.asarray(d["stds"])
    sensor.classes_ = np.arange(N_LOCATIONS)
    sensor.n_features_in_ = sensor.means_.shape[1]
    return sensor
