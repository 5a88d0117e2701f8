"""Stage bayes_light: BM_light on the simulated Koala, combined with BM_prox.

1. BM_prox's obstacle avoidance drives (the learned model of stage bayes_maps) while Lum is
   logged every ``light_dt`` (published: 1 s); the prediction term P(Lum_t+dt | Lum_t Rot) is
   learned from it.
2. Phototaxis (goal Lum 4) and photophobia (goal: light behind) answer from their tables while
   nothing is near (BM_prox's most probable Prox is 0); otherwise obstacle avoidance drives.
   Each over N runs from random starts: phototaxis succeeds when the robot's centre comes
   within ``reach_m`` of the lamp; photophobia by the fraction of the time with the lamp
   behind (bearing beyond ±135°; chance 0.25) and by how far it got from the lamp.
   BM_prox's avoidance decides through the exported map's controller
   (``pipeline/models/bayesmap/controller.py``: the argmax near an obstacle, as bayes_maps
   judges it); ``prox_loop = "published"``: drawn everywhere, the loop before it.

Starts: drawn from a stream of their own (``start_poses``), before any run, and the same for
both behaviours: every model is judged on identical starts (as replay_closed_loop judges its
controllers). Each run's sensor noise and action draws come from its own generator, so no
model's draws can move another run's start. (Drawn from the stream the actions also used, a
start depended on how many draws the previous runs made: the light is read only while a light
behaviour drives, so any change to BM_prox moved every later start.)

Photophobia's headline is the light-behind fraction over the steps where photophobia drives
(``light_behind_fraction_active``): the behaviour is defined only while nothing is near, and
a robot that fled to the far wall spends the rest of the run in obstacle avoidance, which
turns it with no regard to the light. The whole-run fraction, beside it, is what the combined
system does and depends on how soon the room's walls are reached.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from pipeline.params import check_full_sizes
from pipeline.stage import Stage

if TYPE_CHECKING:  # the simulator imports numba: only inside run() at run time
    from pipeline.sim.koala import KoalaWorld
    from pipeline.sim.koala_runs import Drive

log = logging.getLogger("pipeline")


@dataclass(frozen=True)
class Params:
    seed: int = 0
    hall: str = "bm_light_hall"
    learn_minutes: float = 5.0
    light_dt: float = 1.0
    runs: int = 10
    steps: int = 300
    reach_m: float = 0.4
    min_start_distance_m: float = 1.5
    #: A start the lamp can be reached from in time (phototaxis): the judged behaviour, not the
    #: clock. Beyond reach_m + v · steps · dt no run can succeed.
    max_start_distance_m: float = math.inf
    #: How BM_prox's avoidance decides: the exported map's controller, or the loop before it.
    prox_loop: Literal["model", "published"] = "model"
    full: dict[str, Any] = field(default_factory=dict)  # the sizes of `pipeline full`

    def __post_init__(self) -> None:
        check_full_sizes(self, "bayes_light")
        from pipeline.sim.koala_scenario import load_koala_scenario
        if self.runs < 1 or self.steps < 1:
            raise ValueError(f"runs and steps must be >= 1, got {self.runs}, {self.steps}")
        if not self.min_start_distance_m < self.max_start_distance_m:
            raise ValueError("min_start_distance_m must be below max_start_distance_m, got "
                             f"{self.min_start_distance_m}, {self.max_start_distance_m}")
        load_koala_scenario(self.hall)


def _lamp_bearing(world: KoalaWorld) -> tuple[float, float]:
    x, y, th = world.pose
    lx, ly = world.scenario.lights[0]
    b = math.atan2(ly - y, lx - x) - th
    return math.hypot(lx - x, ly - y), math.atan2(math.sin(b), math.cos(b))


def start_poses(world: KoalaWorld, n: int, distance_m: tuple[float, float],
                rng: np.random.Generator, tries: int = 1000) -> list[np.ndarray]:
    """``n`` random starts (clearance as ``random_start``) with the lamp ``distance_m`` (min,
    max) away, from ``rng`` alone: nothing the model does moves them."""
    from pipeline.sim.koala_runs import random_start

    starts = []
    for _ in range(n):
        for _try in range(tries):
            world.pose = random_start(world, rng)
            if distance_m[0] <= _lamp_bearing(world)[0] <= distance_m[1]:
                break
        else:
            raise RuntimeError(f"{world.scenario.name}: no start {distance_m} m from the lamp "
                               f"in {tries} tries")
        starts.append(world.pose.copy())
    return starts


def _drive(world: KoalaWorld, bm_prox, bm_light, behaviour: str | None, steps: int,
           hold: int, drive: Drive, rng: np.random.Generator, sectors: np.ndarray,
           log_every: int = 0) -> dict:
    """Run ``steps`` control steps; ``behaviour`` None = avoidance only (learning), else the
    light behaviour whenever BM_prox's most probable Prox is 0. BM_prox's avoidance decides
    through its controller (the action BM_light took held as its own)."""
    from pipeline.models.bayesmap.controller import Controller
    from pipeline.models.bayesmap.interaction import lum_of

    avoid = Controller(bm_prox, "avoidance", rng)
    rows = {"lum": [], "action": [], "distance": [], "bearing": [], "light_on": [],
                       "contact": []}
    for k in range(steps):
        if k % hold == 0:
            avoid.locate(world.proximity())
            light_on = behaviour is not None and avoid.prox == 0
            if light_on:
                p = bm_light.action_distribution(behaviour, lum_of(world.light(), sectors))
                avoid.take(int(rng.choice(3, p=p)), p)
            else:
                avoid.act()
        action = avoid.action
        if log_every and k % log_every == 0:
            rows["lum"].append(int(lum_of(world.light(), sectors)))
            rows["action"].append(action)
        d, b = _lamp_bearing(world)
        rows["distance"].append(d)
        rows["bearing"].append(b)
        rows["light_on"].append(behaviour is not None and light_on)
        world.step(drive.v, (action - 1) * drive.omega, drive.dt)
        rows["contact"].append(world.contact)
    return {k: np.asarray(v) for k, v in rows.items()}


def run(inputs: dict, params: Params) -> dict:
    import json

    from pipeline.models.bayesmap.controller import hold_steps, with_loop
    from pipeline.models.bayesmap.information import transition_counts
    from pipeline.models.bayesmap.interaction import N_LUM, lum_sectors
    from pipeline.models.bayesmap.light_map import LIGHT_GOALS, BMLight, fit_light_term
    from pipeline.models.bayesmap.prox_map import BMProx
    from pipeline.sim.koala import SENSOR_ANGLES_DEG, KoalaWorld
    from pipeline.sim.koala_runs import Drive
    from pipeline.sim.koala_scenario import load_koala_scenario

    bm_prox = with_loop(BMProx.from_json(json.dumps(inputs["bayesmap_prox_model"])),
                        params.prox_loop)
    drive = Drive()
    hold = hold_steps(bm_prox.dt, drive.dt)
    light_every = max(1, round(params.light_dt / drive.dt))
    sectors = lum_sectors(np.asarray(SENSOR_ANGLES_DEG))
    # Child i of a SeedSequence does not depend on how many are spawned: the learning stream
    # (0) is the one it always was; the last child is the starts' own stream.
    seeds = np.random.SeedSequence(params.seed).spawn(2 + len(LIGHT_GOALS))
    rng = np.random.default_rng(seeds[0])
    world = KoalaWorld(load_koala_scenario(params.hall), rng)
    learn = _drive(world, bm_prox, None, None, round(60 * params.learn_minutes / drive.dt), hold,
                   drive, rng, sectors, log_every=light_every)
    # Consecutive logged Lum values are light_dt apart; the action at the first one is kept
    # only if it stayed the same until the second (the term's meaning: Rot held for dt).
    counts = transition_counts(learn["lum"], learn["action"], 1, N_LUM, 3)
    lt, a, lt1 = np.nonzero(counts)
    reps = counts[lt, a, lt1].astype(int)
    term = fit_light_term(np.repeat(lt, reps), np.repeat(a, reps), np.repeat(lt1, reps))
    bm_light = BMLight(term, params.light_dt)
    out: dict = {"learning": {"samples": int(reps.sum()),
                              "lum_counts": np.bincount(learn["lum"], minlength=N_LUM).tolist(),
                              "contact_fraction": float(learn["contact"].mean())},
                 "tables": {b: t.tolist() for b, t in bm_light.tables.items()},
                 "behaviours": {}}
    hall = load_koala_scenario(params.hall)
    starts = start_poses(KoalaWorld(hall, np.random.default_rng(0)), params.runs,
                         (params.min_start_distance_m, params.max_start_distance_m),
                         np.random.default_rng(seeds[-1]))
    behind = math.radians(135)
    for behaviour, seq in zip(LIGHT_GOALS, seeds[1:-1], strict=True):
        runs = []
        for start, run_seq in zip(starts, seq.spawn(params.runs), strict=True):
            rng = np.random.default_rng(run_seq)
            world = KoalaWorld(hall, rng, pose=start.copy())
            r = _drive(world, bm_prox, bm_light, behaviour, params.steps, hold, drive, rng,
                       sectors)
            reached = np.flatnonzero(r["distance"] <= params.reach_m)
            is_behind = np.abs(r["bearing"]) >= behind
            on = r["light_on"]
            runs.append({
                "start": start.tolist(),
                "start_distance_m": float(r["distance"][0]),
                "end_distance_m": float(r["distance"][-1]),
                "reached": bool(len(reached)),
                "steps_to_reach": int(reached[0]) if len(reached) else None,
                "light_behind_fraction": float(np.mean(is_behind)),
                "light_behaviour_fraction": float(on.mean()),
                "light_behaviour_steps": int(on.sum()),
                "light_behind_steps_active": int(np.sum(is_behind & on)),
                "light_behind_fraction_active": float(np.mean(is_behind[on])) if on.any()
                else None,
                "contact_steps": int(r["contact"].sum())})
        active = sum(x["light_behaviour_steps"] for x in runs)
        summary = {"n_runs": len(runs),
                   "reached": int(sum(x["reached"] for x in runs)),
                   "light_behind_fraction_mean": float(np.mean(
                       [x["light_behind_fraction"] for x in runs])),
                   # Pooled over the steps the light behaviour drove (each step weighs alike).
                   "light_behind_fraction_active": (sum(
                       x["light_behind_steps_active"] for x in runs) / active) if active
                   else None,
                   "light_behaviour_fraction_mean": float(np.mean(
                       [x["light_behaviour_fraction"] for x in runs])),
                   "distance_gain_m_mean": float(np.mean(
                       [x["end_distance_m"] - x["start_distance_m"] for x in runs])),
                   "runs_with_contact": int(sum(x["contact_steps"] > 0 for x in runs))}
        out["behaviours"][behaviour] = {**summary, "runs": runs}
        log.info("bayes_light: %s: %s", behaviour, summary)
    out["params"] = {"runs": params.runs, "steps": params.steps, "reach_m": params.reach_m,
                     "light_dt": params.light_dt, "prox_loop": params.prox_loop,
                     "decision": bm_prox.decision.to_dict(),
                     "start_distance_m": [params.min_start_distance_m,
                                          None if math.isinf(params.max_start_distance_m)
                                          else params.max_start_distance_m]}
    return {"bayes_light": out}


STAGE = Stage(
    name="bayes_light",
    run=run,
    inputs=("bayesmap_prox_model",),
    outputs=("bayes_light",),
    params_type=Params,
    description="BM_light: Lum prediction term, phototaxis and photophobia gated by BM_prox",
)

if __name__ == "__main__":  # --full: the sizes of its params.toml [.full] table
    from pipeline.full_size import main

    main(STAGE.name)
