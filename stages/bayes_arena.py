"""Stage bayes_arena: BM_arena, the large-scale map whose locations are environment types.

1. A recogniser P(Lum | Beh, Env) for E0, E1, E2 and J, learned as in bayes_recognition
   (histogram term: runs in the env_* scenarios, BM_prox following the board on its left, and
   on its right heading the other way), one table per behaviour (``per_behaviour``; false: the
   FWLeft table mirrored, which makes both behaviours' transitions alike — see arena.py).
2. In the arena (a room with a lamp near one corner) the robot follows walls with a behaviour
   drawn at random (a schedule from its own stream, the same for every learned map) and held
   ``hold_s``; every ``dt`` (published: 900 ms) the recognised type
   (a forgetting posterior over recent Lum) gives one (Env_t, Beh, Env_t+dt) sample: the counts
   are the published transition tables.
3. Goal reaching: from random starts near a wall, with a goal type, the behaviour is chosen by
   P(Beh | Lum so far, Env_t+dt = goal) ∝ Σ_Env_t P(Env_t | Lum) P(goal | Env_t Beh)
   (``decide_on = "posterior"``; "argmax": the table row of the most probable Env_t) under a
   switching rule (``switch_rule``, arena.BehaviourChooser): by default committed to a
   behaviour until the recognised type changes (held ``confirm`` decisions), then asked again
   which behaviour, held, reaches the goal sooner (the expected first-passage time from the
   learned transitions, ``first_passage``; ``type_change``: the one-step question), the other
   one taken only when it beats the current one by a margin (``passage_margin``, a fraction of
   the time; ``hysteresis`` for the one-step question); ``compare_rules`` run
   on the same starts (one generator per run). Success when the goal type is recognised for
   ``confirm`` decisions in a row (the run stops there). Success rate, median time, behaviour
   switches a minute driven (the first answer, at t = 0, is not a switch).

BM_prox follows the walls (the recogniser's runs and the arena's) through the exported map's
controller (``pipeline/models/bayesmap/controller.py``: the decision bayes_maps judges its
followers with); ``prox_loop = "published"`` drives the loop before it (the cells goal, drawn).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from pipeline.params import check_full_sizes
from pipeline.stage import Stage

if TYPE_CHECKING:  # the simulator imports numba: only inside run() at run time
    from pipeline.sim.koala import KoalaWorld
    from pipeline.sim.koala_runs import Drive

log = logging.getLogger("pipeline")
TYPES = ("E0", "E1", "E2", "J")
PROX_BEHAVIOUR = ("wall_left", "wall_right")


@dataclass(frozen=True)
class Params:
    seed: int = 0
    arena: str = "arena_bm"
    recogniser_runs: int = 4
    recogniser_steps: int = 80
    learn_minutes: float = 5.0
    hold_s: float = 15.0
    dt: float = 0.9
    lum_every: int = 3
    decay: float = 0.7
    hysteresis: float = 0.2
    goal_runs: int = 12
    goal_steps: int = 600
    confirm: int = 3
    passage_margin: float = 0.35
    prev_prior: float = 2.0
    per_behaviour: bool = True
    decide_on: Literal["posterior", "argmax"] = "posterior"
    switch_rule: Literal["hysteresis", "type_change", "dwell", "first_passage",
                         "previous_type", "turn_back", "held_left",
                         "held_right"] = "first_passage"
    compare_rules: tuple[str, ...] = ()
    #: How BM_prox follows the walls: the exported map's controller, or the loop before it.
    prox_loop: Literal["model", "published"] = "model"
    #: The recogniser's runs: the robot placed beside the board and the map told so (as in
    #: bayes_recognition), or seeking as from an unknown start.
    placed_start: bool = True
    full: dict[str, Any] = field(default_factory=dict)  # the sizes of `pipeline full`

    def __post_init__(self) -> None:
        check_full_sizes(self, "bayes_arena")
        from pipeline.sim.koala_scenario import load_koala_scenario
        for name in ("recogniser_runs", "goal_runs", "goal_steps", "confirm", "lum_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        from pipeline.models.bayesmap.arena import SWITCH_RULES
        for rule in (self.switch_rule, *self.compare_rules):
            if rule not in SWITCH_RULES:
                raise ValueError(f"switch rules are {SWITCH_RULES}, got {rule!r}")
        if not 0.0 <= self.passage_margin < 1.0:
            raise ValueError(f"passage_margin must be in [0, 1), got {self.passage_margin}")
        if self.prev_prior <= 0:
            raise ValueError(f"prev_prior must be > 0, got {self.prev_prior}")
        if not 0.0 <= self.decay < 1.0:
            raise ValueError(f"decay must be in [0, 1), got {self.decay}")
        load_koala_scenario(self.arena)


def _recogniser(bm, params: Params, drive: Drive, sectors, hold: int, seed) -> np.ndarray:
    from pipeline.evaluation.koala_interaction import follow_and_observe
    from pipeline.models.bayesmap.arena import mirrored_tables
    from pipeline.models.bayesmap.interaction import LumGivenEnv
    from pipeline.sim.koala_runs import child_seed

    tables, n = [], 0
    for beh in PROX_BEHAVIOUR[:2 if params.per_behaviour else 1]:
        xs, ys = [], []
        for i, env in enumerate(TYPES):
            for _ in range(params.recogniser_runs):
                # A generator per run, its placement the first draw (the same for every map).
                rng = np.random.default_rng(child_seed(seed, n))
                n += 1
                lums = follow_and_observe(bm, env, rng, params.recogniser_steps, 2, 0.5, drive,
                                          sectors, hold, behaviour=beh,
                                          placed=params.placed_start)
                xs.append(lums)
                ys.append(np.full(len(lums), i))
        tables.append(LumGivenEnv(len(TYPES), "histogram").fit(np.concatenate(xs)[:, None],
                                                               np.concatenate(ys)).table_)
    return np.stack(tables) if params.per_behaviour else mirrored_tables(tables[0])


def _drive(world: KoalaWorld, bm, posterior, choose_beh, steps: int, hold: int, every: int,
           lum_every: int, drive: Drive, rng, sectors,
           until=None) -> list[tuple[int, int, float]]:
    """Drive; every ``every`` steps ask ``choose_beh(P(Env), k)`` for the behaviour; returns the
    (recognised env, behaviour, P(env)) at each decision; stops early once ``until(decisions)``
    is true (a goal run ends when its goal is reached). BM_prox follows the walls through its
    controller (one for the run: the seeking phase, held action and filtered location carry
    over a change of follower)."""
    from pipeline.models.bayesmap.controller import Controller
    from pipeline.models.bayesmap.interaction import lum_of

    beh, p_env, decisions = 0, None, []
    controller = Controller(bm, PROX_BEHAVIOUR[beh], rng)
    for k in range(steps):
        if k % lum_every == 0:
            p_env = posterior.update(int(lum_of(world.light(), sectors)), beh)
        if k % every == 0 and p_env is not None:
            env = int(np.argmax(p_env))
            decisions.append((env, beh, float(p_env[env])))
            if until is not None and until(decisions):
                break
            beh = choose_beh(p_env, len(decisions))
        if k % hold == 0:
            controller.behaviour = PROX_BEHAVIOUR[beh]
            controller.decide(world.proximity())
        world.step(drive.v, (controller.action - 1) * drive.omega, drive.dt)
    return decisions


def run(inputs: dict, params: Params) -> dict:
    import json

    from pipeline.models.bayesmap.arena import (
        ForgettingPosterior,
        policy_table,
        previous_type_counts,
        previous_type_table,
        residence_decisions,
        transition_table,
    )
    from pipeline.models.bayesmap.controller import hold_steps, with_loop
    from pipeline.models.bayesmap.interaction import lum_sectors
    from pipeline.models.bayesmap.prox_map import BMProx
    from pipeline.sim.koala import SENSOR_ANGLES_DEG, KoalaWorld
    from pipeline.sim.koala_runs import Drive
    from pipeline.sim.koala_scenario import load_koala_scenario

    model = BMProx.from_json(json.dumps(inputs["bayesmap_prox_model"]))
    bm = with_loop(model, params.prox_loop)
    drive = Drive()
    hold = hold_steps(bm.dt, drive.dt)
    every = max(1, round(params.dt / drive.dt))
    sectors = lum_sectors(np.asarray(SENSOR_ANGLES_DEG))
    seeds = np.random.SeedSequence(params.seed).spawn(4)
    # The recogniser's runs start beside the board: their published loop had no seeking phase.
    table = _recogniser(with_loop(model, params.prox_loop, seek=False), params, drive, sectors,
                        hold, seeds[0])

    rng = np.random.default_rng(seeds[1])
    world = KoalaWorld(load_koala_scenario(params.arena), rng)
    hold_decisions = max(1, round(params.hold_s / params.dt))
    state = {"beh": 0}
    # The random behaviour's schedule from its own stream: the same for every learned map.
    schedule = np.random.default_rng(seeds[3])

    def random_beh(_p_env: np.ndarray, n: int) -> int:
        if n % hold_decisions == 1:
            state["beh"] = int(schedule.integers(0, 2))
        return state["beh"]

    decisions = _drive(world, bm, ForgettingPosterior(table, params.decay), random_beh,
                       round(60 * params.learn_minutes / drive.dt), hold, every,
                       params.lum_every, drive, rng, sectors)
    counts = np.zeros((len(TYPES), 2, len(TYPES)), dtype=np.int64)
    for (e0, b0, _), (e1, b1, _) in zip(decisions[:-1], decisions[1:], strict=True):
        if b0 == b1:
            counts[e0, b0, e1] += 1
    transitions = transition_table(counts)
    policy = policy_table(transitions)
    # The location (Env_t, Env_prev) from the same log: P(Env_t+dt | Env_t Env_prev Beh).
    counts_prev = previous_type_counts(np.array([x[0] for x in decisions]),
                                       np.array([x[1] for x in decisions]), len(TYPES))
    transitions_prev = previous_type_table(counts_prev, transitions, params.prev_prior)

    rules = (params.switch_rule, *(r for r in params.compare_rules if r != params.switch_rule))
    run_seeds = seeds[2].spawn(params.goal_runs)  # one per run, the same under every rule
    goal_reaching = {rule: _goal_runs(bm, params, table, transitions, rule, drive, hold, every,
                                      sectors, run_seeds, transitions_prev) for rule in rules}
    if {"held_left", "held_right"} <= set(goal_reaching):
        # The runs reached by FWLeft held or by FWRight held from the start: what a rule that
        # chose once, at t = 0, and knew the answer would reach.
        either = [a["reached"] or b["reached"] for a, b in zip(
            goal_reaching["held_left"]["runs"], goal_reaching["held_right"]["runs"],
            strict=True)]
        goal_reaching["held_left"]["either_held"] = sum(either)
        goal_reaching["held_right"]["either_held"] = sum(either)
    out = {
        "types": list(TYPES), "behaviours": ["FWLeft", "FWRight"],
        "recogniser_table": table.tolist(),
        "transition_counts": counts.tolist(), "transitions": transitions.tolist(),
        "policy": policy.tolist(),
        "transition_counts_prev": counts_prev.tolist(),
        "transitions_prev": transitions_prev.tolist(),
        "goal_reaching": goal_reaching[params.switch_rule],
        # The same starts and goals (the same generator seed) under each switching rule.
        "switch_rules": goal_reaching,
        "residence_s": [[params.dt * residence_decisions(transitions, e, b) for b in range(2)]
                        for e in range(len(TYPES))],
        "params": {"dt": params.dt, "hysteresis": params.hysteresis, "goal_runs": params.goal_runs,
                   "goal_steps": params.goal_steps, "learn_minutes": params.learn_minutes,
                   "confirm": params.confirm, "per_behaviour": params.per_behaviour,
                   "decide_on": params.decide_on, "switch_rule": params.switch_rule,
                   "passage_margin": params.passage_margin, "prev_prior": params.prev_prior,
                   "prox_loop": params.prox_loop, "placed_start": params.placed_start,
                   "decision": bm.decision.to_dict(),
                   "wall_goal": bm.wall_goal},
    }
    for rule, g in goal_reaching.items():
        log.info("bayes_arena: %s: %d/%d goals reached, median %s s, %.2f switches a minute",
                 rule, g["successes"], g["n_runs"], g["median_time_s"], g["switches_per_minute"])
    return {"bayes_arena": out}


def _goal_runs(bm, params: Params, table: np.ndarray, transitions: np.ndarray, rule: str,
               drive: Drive, hold: int, every: int, sectors,
               run_seeds: list[np.random.SeedSequence],
               transitions_prev: np.ndarray | None = None) -> dict:
    """Goal reaching from ``goal_runs`` random starts (goal types in turn) with the switching
    rule ``rule``: success rate, median time, behaviour switches a minute driven. Run ``r``
    draws from its own generator (``run_seeds[r]``), so every rule starts from the same
    poses with the same first behaviour."""
    from pipeline.models.bayesmap.arena import BehaviourChooser, ForgettingPosterior
    from pipeline.sim.koala import KoalaWorld
    from pipeline.sim.koala_runs import random_start
    from pipeline.sim.koala_scenario import load_koala_scenario

    runs = []
    for r, run_seed in enumerate(run_seeds):
        goal = r % len(TYPES)
        rng = np.random.default_rng(run_seed)
        world = KoalaWorld(load_koala_scenario(params.arena), rng)
        world.pose = random_start(world, rng, max_clearance=0.6)
        chooser = BehaviourChooser(transitions, goal, int(rng.integers(0, 2)), rule,
                                   params.hysteresis, params.confirm, params.decide_on,
                                   params.passage_margin, transitions_prev)

        def reached_goal(d: list, goal=goal) -> bool:
            return len(d) >= params.confirm and all(x[0] == goal for x in d[-params.confirm:])

        d = _drive(world, bm, ForgettingPosterior(table, params.decay),
                   lambda p_env, _n, c=chooser: c(p_env), params.goal_steps, hold, every,
                   params.lum_every, drive, rng, sectors, until=reached_goal)
        envs = np.array([x[0] for x in d])
        hit = np.convolve(envs == goal, np.ones(params.confirm), "valid") >= params.confirm
        reached = int(np.argmax(hit)) + params.confirm if hit.any() else None
        runs.append({"goal": TYPES[goal], "reached": reached is not None,
                     "time_s": None if reached is None else reached * params.dt,
                     "switches": chooser.switches, "questions": chooser.questions,
                     "switches_goal_next": chooser.goal_next,
                     "switches_after_goal": chooser.after_goal,
                     "decisions": len(d)})
    times = [x["time_s"] for x in runs if x["reached"]]
    return {"rule": rule, "n_runs": len(runs), "successes": len(times),
            "success_rate": len(times) / len(runs),
            "median_time_s": float(np.median(times)) if times else None,
            # Over the time driven: a run stops when its goal is reached.
            "switches_per_minute": float(sum(x["switches"] for x in runs) / (
                sum(x["decisions"] for x in runs) * every * drive.dt / 60.0)),
            # Why: the goal a next type by the learned transitions (the one-step question has
            # an answer); the goal recognised earlier in the run (passed, not confirmed).
            "switches": sum(x["switches"] for x in runs),
            "switches_goal_next": sum(x["switches_goal_next"] for x in runs),
            "switches_after_goal": sum(x["switches_after_goal"] for x in runs),
            "runs": runs}


STAGE = Stage(
    name="bayes_arena",
    run=run,
    inputs=("bayesmap_prox_model",),
    outputs=("bayes_arena",),
    params_type=Params,
    description="BM_arena: transitions between environment types, goal reaching with hysteresis",
)

if __name__ == "__main__":  # --full: the sizes of its params.toml [.full] table
    from pipeline.full_size import main

    main(STAGE.name)
