"""Stage bayes_maps: BM_prox, the proximity Bayesian map of a simulated Koala robot.

1. Sensor model P(Px_i | Dir Prox): 16 Gaussians per location from readings at known
   placements in front of a wall (published: 50 per placement), checked on fresh placements.
2. Random behaviour (published: 5 min, Rot uniform held 1 s, logged every 100 ms).
3. The time step dt: the lag maximising I(L_t+dt; A | L_t) over the random log (the published
   paper left dt open; its text says 100 ms, a figure caption 900 ms), or a fixed dt.
4. Prediction term P(L_t+dt | L_t Rot) at that dt: the published 2-D Gaussian per (location,
   action), or a CPT; the CPT learned by counting is checked against pgmpy's own learner, and
   the behaviours' answers from numpy tables against pgmpy variable elimination on the same map
   as a DiscreteBayesianNetwork. A transition in which Dir jumps (``jump_dir``: another obstacle
   became the nearest, at a corner) is kept out of the Gaussian, as its own histogram.
5. Each behaviour (ball pushing, left/right wall following, obstacle avoidance) over N runs,
   the action drawn from P(Rot | p, goal) and held for dt (``hold_for_dt``: the prediction term
   means "A held for dt"; redrawing every 100 ms makes the robot dither between left and right
   when both are good), measured on the true poses. The wall followers start with a seeking
   phase (``wall_seek``): until a wall is first perceived (current Prox ≥ 1) they ask
   P(Rot | p, L_t+dt = L_t) — drive on — instead of their own goal (see prox_map).
   Wall following (issue 9, s8) asks the progress goal (``wall_goal``, see prox_map) and takes
   the most probable action everywhere (``wall_argmax_min_prox = 0``: the seeking phase too,
   and a wall lost out of range, where the filtered location says where it went): drawn, the
   seeking answer 0.76 / 0.12 / 0.12 was a random walk that could miss every wall for 30 s,
   and 0.1-0.25 draws turning off a wall at the edge of range lost it.
   Obstacle avoidance (issue 9) asks the progress goal (``avoidance_goal``, see prox_map) and,
   with an obstacle within range, takes the most probable action (``argmax_behaviours``,
   ``argmax_min_prox``; answers within ``argmax_tie`` of the best keep the held one): drawn,
   a 0.1 answer turning into the wall, or a left then a right, ended runs in contact.

Ball pushing runs in a hall with more floor ahead than a run can push the ball across
(``ball_scenario``, issue 9, s9). In the 4 × 4 m room (``bm_ball``) every 60-s run pushed the
ball to a wall at 34-40 s and was pinned there (blocked 89-100 % of the steps left); the
failures were the runs whose ball rolled beyond ±45° as it pinned: what is measured after
that is no longer pushing. Two options for the pinned ball, off (params.toml gives the numbers):
``ball_with_wall`` locates the ball with a wall near too (``BMProx.ball_log_likelihood``), and
``pressed_behaviours`` makes those runs' sensors pressed onto a surface read it
(``KoalaWorld.pressed_reads_surface``; by default a sensor beyond the contact disc reads nothing).

The closed-loop decision (the location filtered or not, the seeking phase, drawn or the argmax
with the tie rule, held for dt) is ``pipeline/models/bayesmap/controller.py``; its settings
(``decision_settings``) travel with the exported map, so bayes_recognition, bayes_arena and
bayes_light drive as this stage judges (issue 9, s9).

``map_seeds``: every behaviour again with the map learned (and the runs' noise and actions
drawn) under other seeds, from the same starts — how robust the behaviours are to the learned
map (none in ``make all``). Every run's start comes from a stream of its own (the behaviour's
seed, child 0), never from the one the map's action draws use: any map is judged on the same
starts.

Sizes in ``make all`` are reduced (``behaviour_steps``); the full size is one command:
``python -m stages.bayes_maps --full`` (outputs under build/full/; see params.toml).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from pipeline.params import check_full_sizes
from pipeline.stage import Stage

if TYPE_CHECKING:  # the simulator imports numba: only inside run() at run time
    from pipeline.sim.koala_runs import Drive

log = logging.getLogger("pipeline")
BEHAVIOURS = ("ball_pushing", "wall_left", "wall_right", "avoidance")
SEEKING_BEHAVIOURS = ("wall_left", "wall_right")  # prox_map.SEEKING (not imported: lazy)


@dataclass(frozen=True)
class Params:
    seed: int = 0
    placements_per_location: int = 50
    test_placements_per_location: int = 20
    min_std: float = 5.0
    random_minutes: float = 5.0
    random_hold_s: float = 1.0
    room: str = "bm_room"
    ball_scenario: str = "bm_ball_hall"
    v: float = 0.08
    omega: float = 0.8
    control_dt: float = 0.1
    dt_choice: Literal["mutual_information", "fixed"] = "mutual_information"
    dt_fixed_s: float = 0.1
    max_lag: int = 20
    prediction: Literal["gaussian", "cpt"] = "gaussian"
    alpha: float = 0.1
    min_var: float = 0.1
    shrinkage: float = 10.0
    pool_dir: int | None = None
    jump_dir: int | None = None
    mirror_augment: bool = True
    hold_for_dt: bool = True
    behaviour_runs: int = 20
    wall_start_max_m: float = 0.7
    wall_seek: bool = True
    behaviour_steps: int = 200
    wall_steps: int = 300
    pgmpy_checks: int = 25
    tie_out_of_range: bool = True      # one sensor Gaussian for every Dir at Prox 0
    filter_location: bool = True       # P(L_t | p_1..t): a Bayes filter with the prediction term
    filter_behaviours: tuple[str, ...] = BEHAVIOURS  # the behaviours whose location is filtered
    filter_mix: float = 0.02           # uniform share mixed into each predicted prior
    ball_object: bool = True           # the object O in ball pushing's location (see prox_map)
    ball_with_wall: bool = False       # ball pushing: the ball located with a wall near too
    pressed_behaviours: tuple[str, ...] = ()  # runs whose sensors read a surface pressed on
    avoidance_goal: Literal["cells", "progress"] = "progress"  # see prox_map
    wall_goal: Literal["cells", "progress"] = "progress"  # see prox_map
    wall_argmax_min_prox: int | None = 0  # argmax_min_prox of the followers (None: the same)
    argmax_behaviours: tuple[str, ...] = ("avoidance", "wall_left", "wall_right")  # else drawn
    argmax_tie: float = 0.05           # answers within this of the best tie: the held one kept
    argmax_min_prox: int = 1           # the argmax only with an obstacle this near (else drawn)
    map_seeds: tuple[int, ...] = ()  # robustness: the behaviours with maps learned under these
    full: dict[str, Any] = field(default_factory=dict)  # the sizes of `pipeline full`

    def __post_init__(self) -> None:
        check_full_sizes(self, "bayes_maps")
        from pipeline.sim.koala_scenario import load_koala_scenario
        for name in ("placements_per_location", "behaviour_runs", "behaviour_steps", "wall_steps",
                     "max_lag"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.filter_location and not self.hold_for_dt:
            raise ValueError("filter_location needs hold_for_dt (the prediction term is for "
                             "the action held for dt)")
        for name in ("filter_behaviours", "argmax_behaviours", "pressed_behaviours"):
            unknown = set(getattr(self, name)) - set(BEHAVIOURS)
            if unknown:
                raise ValueError(f"{name}: unknown {sorted(unknown)}; known: "
                                 f"{', '.join(BEHAVIOURS)}")
        if self.argmax_min_prox not in (0, 1, 2):
            raise ValueError(f"argmax_min_prox must be 0, 1 or 2, got {self.argmax_min_prox}")
        if self.wall_argmax_min_prox not in (None, 0, 1, 2):
            raise ValueError("wall_argmax_min_prox must be 0, 1, 2 or omitted, got "
                             f"{self.wall_argmax_min_prox}")
        if not 0.0 <= self.argmax_tie < 1.0:
            raise ValueError(f"argmax_tie must lie in [0, 1), got {self.argmax_tie}")
        if not 0.0 < self.filter_mix <= 1.0:
            raise ValueError(f"filter_mix must lie in (0, 1], got {self.filter_mix}")
        if self.placements_per_location < 2:
            raise ValueError("placements_per_location must be >= 2 (a Gaussian needs a spread)")
        load_koala_scenario(self.room)
        load_koala_scenario(self.ball_scenario)


def _sensor_model(params: Params, rngs: list) -> tuple:
    from pipeline.models.bayesmap.terms import GaussianSensorModel
    from pipeline.sim.koala import N_LOCATIONS, N_PROX
    from pipeline.sim.koala_runs import record_placements

    X, y = record_placements(params.placements_per_location, rngs[0])
    Xt, yt = record_placements(params.test_placements_per_location, rngs[1])
    tied = tuple(range(0, N_LOCATIONS, N_PROX)) if params.tie_out_of_range else ()
    model = GaussianSensorModel(N_LOCATIONS, params.min_std, tied).fit(X, y)
    pred = model.predict(Xt)
    near = yt % 3 > 0
    return model, {
        "n_train": len(y), "n_test": len(yt),
        "accuracy": float(np.mean(pred == yt)),
        "prox_accuracy": float(np.mean(pred % 3 == yt % 3)),
        # At Prox 0 (44 cm) nothing is within the sensors' range: Dir cannot be told there.
        "dir_accuracy_prox_1_2": float(np.mean((pred // 3 == yt // 3)[near])),
    }


def _ball_sensor_model(params: Params, rngs: list, sensor, report: dict):
    """P(Px | Dir Prox, O = ball) from placements around the scenario's ball (stream 5; the
    check on stream 6: nothing else draws from them), checked on fresh ones; adds to
    ``report["ball"]`` how well P(O | p) (both models, uniform prior) tells the ball from a
    wall at the same (Dir, Prox) within the sensors' range (Prox 1, 2)."""
    from pipeline.models.bayesmap.terms import GaussianSensorModel
    from pipeline.sim.koala import N_LOCATIONS, N_PROX, record_ball_placements
    from pipeline.sim.koala_runs import record_placements
    from pipeline.sim.koala_scenario import load_koala_scenario

    radius = float(load_koala_scenario(params.ball_scenario).ball[2])
    tied = tuple(range(0, N_LOCATIONS, N_PROX)) if params.tie_out_of_range else ()
    X, y = record_ball_placements(params.placements_per_location, rngs[5], radius)
    model = GaussianSensorModel(N_LOCATIONS, params.min_std, tied).fit(X, y)
    Xt, yt = record_ball_placements(params.test_placements_per_location, rngs[6], radius)
    Xw, yw = record_placements(params.test_placements_per_location, rngs[6])

    def p_ball(x: np.ndarray) -> np.ndarray:
        ll = np.concatenate([sensor.log_likelihood(x), model.log_likelihood(x)], axis=1)
        w = np.exp(ll - ll.max(axis=1, keepdims=True))
        return w[:, N_LOCATIONS:].sum(axis=1) / w.sum(axis=1)

    near_b, near_w = yt % N_PROX > 0, yw % N_PROX > 0
    pred = model.predict(Xt)
    report["ball"] = {"n_train": len(y), "n_test": len(yt),
                      "accuracy": float(np.mean(pred == yt)),
                      "dir_accuracy_prox_1_2": float(np.mean(
                          (pred // N_PROX == yt // N_PROX)[near_b])),
                      "object_accuracy_ball_prox_1_2": float(np.mean(p_ball(Xt[near_b]) > 0.5)),
                      "object_accuracy_wall_prox_1_2": float(np.mean(p_ball(Xw[near_w]) < 0.5))}
    return model


def _choose_dt(params: Params, log_run) -> tuple[int, dict]:
    from pipeline.models.bayesmap.information import (
        conditional_mutual_information,
        transition_counts,
    )
    from pipeline.sim.koala import N_LOCATIONS

    curve = []
    for lag in range(1, params.max_lag + 1):
        counts = transition_counts(log_run.location, log_run.actions, lag, N_LOCATIONS, 3)
        curve.append({"lag": lag, "dt_s": round(lag * params.control_dt, 6),
                      "n_pairs": int(counts.sum()),
                      "cmi_bits": conditional_mutual_information(counts),
                      "cmi_plugin_bits": conditional_mutual_information(counts, False)})
    best = max(curve, key=lambda row: row["cmi_bits"])
    if params.dt_choice == "mutual_information":
        lag = best["lag"]
    else:
        lag = max(1, round(params.dt_fixed_s / params.control_dt))
    return lag, {"curve": curve, "best_lag": best["lag"], "best_dt_s": best["dt_s"],
                 "chosen_lag": lag, "chosen_dt_s": round(lag * params.control_dt, 6),
                 "rule": params.dt_choice}


def _prediction(params: Params, log_run, lag: int) -> tuple:
    from pipeline.models.bayesmap.information import transition_counts
    from pipeline.models.bayesmap.network import learn_transition_with_pgmpy
    from pipeline.models.bayesmap.terms import GaussianTransition, TransitionCPT
    from pipeline.sim.koala import N_LOCATIONS

    counts = transition_counts(log_run.location, log_run.actions, lag, N_LOCATIONS, 3)
    lt, a, lt1 = np.nonzero(counts)
    reps = counts[lt, a, lt1].astype(int)
    lt, a, lt1 = np.repeat(lt, reps), np.repeat(a, reps), np.repeat(lt1, reps)
    if params.mirror_augment:
        from pipeline.models.bayesmap.prox_map import mirrored

        m_lt, m_a, m_lt1 = mirrored(lt, a, lt1)
        lt, a, lt1 = np.concatenate([lt, m_lt]), np.concatenate([a, m_a]), np.concatenate(
            [lt1, m_lt1])
    cpt = TransitionCPT(N_LOCATIONS, 3, params.alpha).fit(np.c_[lt, a], lt1)
    by_pgmpy = learn_transition_with_pgmpy(lt, a, lt1, N_LOCATIONS, 3, params.alpha)
    term = cpt if params.prediction == "cpt" else GaussianTransition(
        min_var=params.min_var, shrinkage=params.shrinkage,
        pool_dir=params.pool_dir, jump_dir=params.jump_dir).fit(np.c_[lt, a], lt1)
    seen = counts.sum(axis=2) > 0
    return term, {"kind": params.prediction, "n_pairs": int(len(lt)),
                  "jump_dir": params.jump_dir, "pool_dir": params.pool_dir,
                  "cells_seen": int(seen.sum()), "cells": int(seen.size),
                  "cpt_max_abs_diff_vs_pgmpy_learner": float(np.abs(by_pgmpy - cpt.table_).max())}


def _pgmpy_check(bm, readings: np.ndarray, rng: np.random.Generator, n: int) -> dict:
    """Largest |table answer − pgmpy answer| over perceptions × behaviours, and over every
    known location; and the cost of each way of answering."""
    from pipeline.models.bayesmap.inversion import action_distribution, known_location_table
    from pipeline.models.bayesmap.network import map_network, pgmpy_action_distribution
    from pipeline.models.bayesmap.prox_map import SEEK_GOAL
    from pipeline.sim.koala import N_LOCATIONS

    rows = rng.choice(len(readings), size=min(n, len(readings)), replace=False)
    worst, worst_known, t_pgmpy, t_table, n_q, n_more = 0.0, 0.0, 0.0, 0.0, 0, 0
    for b in BEHAVIOURS:
        goals = bm.goals(b)
        for r in rows:
            ll = bm.sensor.log_likelihood(readings[r][None])[0]
            post = bm.posterior(readings[r])
            goal = goals[bm.current_prox(post)]
            model = map_network(bm.prediction.table_, np.exp(ll - ll.max()), goal)
            t0 = time.perf_counter()
            ref = pgmpy_action_distribution(model)
            t1 = time.perf_counter()
            ours = bm.action_distribution(b, post)
            t2 = time.perf_counter()
            t_pgmpy, t_table, n_q = t_pgmpy + t1 - t0, t_table + t2 - t1, n_q + 1
            worst = max(worst, float(np.abs(ref - ours).max()))
            # The filtered posterior: a prior from the map's own prediction (P(Lt) in pgmpy).
            prior = bm.predict_location(post, int(r) % 3, 0.02)
            fpost = bm.posterior(readings[r], prior)
            model = map_network(bm.prediction.table_, np.exp(ll - ll.max()),
                                goals[bm.current_prox(fpost)], location_prior=prior)
            worst = max(worst, float(np.abs(pgmpy_action_distribution(model)
                                            - bm.action_distribution(b, fpost)).max()))
            n_more += 1
            if b == "wall_left":  # the seeking question: its goal is over (L_t, L_t+dt)
                seek = map_network(bm.prediction.table_, np.exp(ll - ll.max()), SEEK_GOAL)
                mine = action_distribution(post, bm.seek_table)
                worst = max(worst, float(np.abs(pgmpy_action_distribution(seek) - mine).max()))
        model = map_network(bm.prediction.table_, np.ones(N_LOCATIONS), goals[1])
        table = known_location_table(bm.tables[b][1])
        for loc in range(N_LOCATIONS):
            worst_known = max(worst_known, float(np.abs(
                pgmpy_action_distribution(model, loc) - table[loc]).max()))
    return {"n_queries": n_q + n_more + len(BEHAVIOURS) * N_LOCATIONS,
            "max_abs_diff_perception": worst, "max_abs_diff_known_location": worst_known,
            "pgmpy_query_ms": 1e3 * t_pgmpy / n_q, "table_answer_us": 1e6 * t_table / n_q}


def _start_poses(params: Params, b: str, n: int, rng: np.random.Generator) -> list[tuple]:
    """``n`` starts of behaviour ``b`` from ``rng`` alone (nothing the map does draws from it):
    (pose, ball position or None). Ball pushing: the scenario's pose, heading jittered, the
    ball 30-40 cm ahead within ±15°; the others a random pose in the room (the wall followers
    near a wall: nothing to follow is seen beyond ~40 cm)."""
    from pipeline.sim.koala import KoalaWorld
    from pipeline.sim.koala_runs import random_start
    from pipeline.sim.koala_scenario import load_koala_scenario

    starts = []
    if b == "ball_pushing":
        x, y, th = load_koala_scenario(params.ball_scenario).start
        for _ in range(n):
            pose = np.array([x, y, th + rng.normal(0.0, math.radians(10.0))])
            ahead = th + rng.normal(0.0, math.radians(15.0))
            reach = 0.30 + rng.uniform(0.0, 0.1)
            starts.append((pose, np.array([x + reach * math.cos(ahead),
                                           y + reach * math.sin(ahead)])))
        return starts
    world = KoalaWorld(load_koala_scenario(params.room), np.random.default_rng(0))
    near = params.wall_start_max_m if b.startswith("wall") else math.inf
    return [(random_start(world, rng, max_clearance=near), None) for _ in range(n)]


def decision_settings(params: Params):
    """The stage's closed-loop decision (controller.DecisionSettings) from its params: the
    exported map carries it, so every stage that loads the map drives as this one judges."""
    from pipeline.models.bayesmap.controller import DecisionSettings

    return DecisionSettings(
        filter_behaviours=params.filter_behaviours if params.filter_location else (),
        filter_mix=params.filter_mix, seek=params.wall_seek,
        argmax_min_prox={b: m for b in BEHAVIOURS
                         if (m := _argmax_min_prox(params, b)) is not None},
        argmax_tie=params.argmax_tie)


def behaviour_policy(params: Params, bm, b: str, hold: int,
                     rng: np.random.Generator) -> Callable[[np.ndarray], tuple[int, float]]:
    """The closed-loop policy of behaviour ``b`` (run_policy's: called every control step):
    the controller's decision under ``params``' settings every ``hold`` steps, held between."""
    from pipeline.models.bayesmap.controller import Controller

    controller = Controller(bm, b, rng, decision_settings(params))
    state = {"k": 0}

    def policy(readings: np.ndarray) -> tuple[int, float]:
        if state["k"] % hold == 0:
            controller.decide(readings)
        state["k"] += 1
        return controller.action, controller.probability

    return policy


def _behaviour_runs(params: Params, bm, drive: Drive, seeds, lag: int,
                    start_seeds=None) -> dict:
    """Each behaviour over ``behaviour_runs`` runs. The starts come from their own stream
    (``start_seeds``, one per behaviour; default: ``seeds``' own), each run's sensor noise and
    action draws from a generator of its own: maps learned under other seeds are judged on
    the same starts, and no map's draws move a later run's start."""
    from pipeline.evaluation.koala_behaviours import measure, summarise
    from pipeline.sim.koala import KoalaWorld
    from pipeline.sim.koala_runs import child_seed, run_policy
    from pipeline.sim.koala_scenario import load_koala_scenario
    hold = lag if params.hold_for_dt else 1
    out = {}
    start_seeds = seeds if start_seeds is None else start_seeds
    for b, seq, start_seq in zip(BEHAVIOURS, seeds, start_seeds, strict=True):
        # Child 0 of the behaviour's seed: its starts; children 1..n: the runs.
        starts = _start_poses(params, b, params.behaviour_runs,
                              np.random.default_rng(child_seed(start_seq, 0)))
        runs = []
        for i, (pose, ball) in enumerate(starts):
            rng = np.random.default_rng(child_seed(seq, 1 + i))
            scenario = params.ball_scenario if b == "ball_pushing" else params.room
            world = KoalaWorld(load_koala_scenario(scenario), rng, pose=pose.copy())
            if ball is not None:
                world.ball = ball.copy()
            world.pressed_reads_surface = b in params.pressed_behaviours
            policy = behaviour_policy(params, bm, b, hold, rng)
            steps = params.wall_steps if b.startswith("wall") else params.behaviour_steps
            run_log = run_policy(world, policy, steps, drive)
            runs.append({**measure(b, run_log, world.ball_radius), "start": pose.tolist()})
            if i == 0:  # the report's trajectory figure: the first run of each behaviour
                trajectory = _trajectory(run_log, world, scenario, runs[-1])
        out[b] = {**summarise(runs), "runs": runs, "trajectory": trajectory}
        log.info("bayes_maps: %s: %d/%d runs succeed, mean fraction %.2f, %d runs touched",
                 b, out[b]["successes"], params.behaviour_runs, out[b]["fraction_mean"],
                 out[b]["runs_with_contact"])
    return out


def _argmax_min_prox(params: Params, b: str) -> int | None:
    """The current Prox from which behaviour ``b`` takes the most probable action (None:
    always drawn); the wall followers have their own (``wall_argmax_min_prox``) when set."""
    if b not in params.argmax_behaviours:
        return None
    if b in SEEKING_BEHAVIOURS and params.wall_argmax_min_prox is not None:
        return params.wall_argmax_min_prox
    return params.argmax_min_prox


def _wall_argmax(params: Params) -> int | None:
    """The current Prox from which the wall followers take the argmax (None: always drawn)."""
    return next((m for f in SEEKING_BEHAVIOURS
                 if (m := _argmax_min_prox(params, f)) is not None), None)


def _trajectory(run_log, world, scenario: str, measured: dict, every: int = 2) -> dict:
    """One run's path for the report's figure: the room's walls, the robot's (and the ball's)
    positions every ``every`` control steps (mm resolution), the run's measure."""
    def xy(a: np.ndarray) -> list:
        return np.round(np.asarray(a)[::every, :2], 3).tolist()

    return {"scenario": scenario, "walls": np.round(world.scenario.segments, 3).tolist(),
            "xy": xy(run_log.poses),
            "ball": xy(run_log.ball) if world.ball is not None else None,
            "success": bool(measured["success"]), "fraction": float(measured["fraction"])}


def _learn(params: Params, seed: int) -> tuple:
    """Learn BM_prox under ``seed``: the sensor model, the random behaviour, dt and the
    prediction term; returns the map, its reports, the random log, the seeds and the lag."""
    from pipeline.models.bayesmap.prox_map import BMProx
    from pipeline.sim.koala import KoalaWorld
    from pipeline.sim.koala_runs import Drive, random_behaviour
    from pipeline.sim.koala_scenario import load_koala_scenario

    seeds = np.random.SeedSequence(seed).spawn(8 + len(BEHAVIOURS))
    rngs = [np.random.default_rng(s) for s in seeds[:8]]
    drive = Drive(params.v, params.omega, params.control_dt)
    sensor, sensor_report = _sensor_model(params, rngs)
    ball_sensor = (_ball_sensor_model(params, rngs, sensor, sensor_report)
                   if params.ball_object else None)
    world = KoalaWorld(load_koala_scenario(params.room), rngs[2])
    random_log = random_behaviour(world, 60.0 * params.random_minutes, params.random_hold_s,
                                  drive, rngs[3])
    lag, dt_report = _choose_dt(params, random_log)
    prediction, prediction_report = _prediction(params, random_log, lag)
    bm = BMProx(sensor, prediction, dt=lag * params.control_dt, ball_sensor=ball_sensor,
                avoidance_goal=params.avoidance_goal, wall_goal=params.wall_goal,
                ball_with_wall=params.ball_with_wall, decision=decision_settings(params))
    return bm, drive, sensor_report, dt_report, prediction_report, random_log, seeds, rngs, lag


def _map_seed_runs(params: Params, start_seeds) -> dict:
    """Robustness across the learned map: each behaviour's successes with the map learned
    (and the runs' noise and actions drawn) under each seed of ``map_seeds``, from the same
    starts as the stage's own map (``start_seeds``)."""
    out = {}
    for seed in params.map_seeds:
        bm, drive, *_, seeds, _rngs, lag = _learn(params, seed)
        runs = _behaviour_runs(params, bm, drive, seeds[8:], lag, start_seeds)
        out[str(seed)] = {"dt_s": round(lag * params.control_dt, 6),
                          **{b: {k: v for k, v in r.items() if k not in ("runs", "trajectory")}
                             for b, r in runs.items()}}
    return out


def run(inputs: dict, params: Params) -> dict:
    import json

    (bm, drive, sensor_report, dt_report, prediction_report, random_log, seeds, rngs,
     lag) = _learn(params, params.seed)
    check = _pgmpy_check(bm, random_log.readings, rngs[4], params.pgmpy_checks)
    behaviours = _behaviour_runs(params, bm, drive, seeds[8:], lag)
    trajectories = {b: r.pop("trajectory") for b, r in behaviours.items()}
    result = {
        "bm_prox": {"sensor_model": sensor_report, "dt": dt_report,
                    "random_behaviour": {"steps": len(random_log.actions),
                                         "contact_fraction": float(random_log.contact.mean()),
                                         "prox_counts": np.bincount(random_log.location % 3,
                                                                    minlength=3).tolist()},
                    "prediction": prediction_report, "pgmpy_check": check,
                    "behaviours": behaviours, "trajectories": trajectories,
                    "map_seeds": _map_seed_runs(params, seeds[8:]),
                    "wall_following": {"seek": params.wall_seek, "steps": params.wall_steps,
                                       "goal": params.wall_goal,
                                       "argmax_min_prox": _wall_argmax(params),
                                       "start_max_m": params.wall_start_max_m},
                    "location": {"tie_out_of_range": params.tie_out_of_range,
                                 "filter": params.filter_location,
                                 "filter_behaviours": list(params.filter_behaviours),
                                 "filter_mix": params.filter_mix,
                                 "ball_with_wall": params.ball_with_wall,
                                 "pressed_behaviours": list(params.pressed_behaviours)},
                    "decision": {"avoidance_goal": params.avoidance_goal,
                                 "argmax_behaviours": list(params.argmax_behaviours),
                                 "argmax_tie": params.argmax_tie,
                                 "argmax_min_prox": params.argmax_min_prox,
                                 "wall_goal": params.wall_goal,
                                 "wall_argmax_min_prox": params.wall_argmax_min_prox}},
        "params": {"v": params.v, "omega": params.omega, "control_dt": params.control_dt,
                   "behaviour_steps": params.behaviour_steps, "wall_steps": params.wall_steps,
                   "wall_seek": params.wall_seek,
                   "behaviour_runs": params.behaviour_runs},
    }
    # The exported map drives every other stage's loop as it drives here (its goals and its
    # decision settings: controller.Controller).
    result["bm_prox"]["exported_wall_goal"] = bm.wall_goal
    result["bm_prox"]["exported_decision"] = bm.decision.to_dict()
    return {"bayes_maps": result, "bayesmap_prox_model": json.loads(bm.to_json())}


STAGE = Stage(
    name="bayes_maps",
    run=run,
    inputs=(),
    outputs=("bayes_maps", "bayesmap_prox_model"),
    params_type=Params,
    description="Bayesian maps on a simulated Koala: BM_prox terms, dt by mutual information, "
                "behaviours by inversion",
)

if __name__ == "__main__":  # --full: the sizes of its params.toml [.full] table
    from pipeline.full_size import main

    main(STAGE.name)
