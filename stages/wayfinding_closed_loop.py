"""Stage wayfinding_closed_loop: the wayfinding loop judged in closed loop.

Scenarios (each with a destination in this stage's params): ``corridor_people`` (people
walking the corridor both ways), ``second_room`` (an L-shaped room with walking people) and
``clutter_room`` (static clutter, ``pipeline/planning/scenarios/``). Every controller starts
from the same poses with the same people (one simulator seed per scenario):

* ``path_following``: A* on the rasterised grid, pure pursuit, nothing else;
* ``learned_policies``: the same, with the danger and kind models watching and the learned
  policies driving while the fused state is "avoidance needed" or worse, then a replan;
* ``scripted_safety``: the hook for issue 11's scripted safety layer (path following with the
  layer filtering its commands: ``Wayfinder(safety=...)``); not available yet, so asking for
  it is a params error naming this file.

People here do not react (``pipeline/sim/movers.py``); reactive ones arrive with issue 11.
Verdicts: ``pipeline/planning/closed_loop.py``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.params import ParamsError
from pipeline.stage import Stage

log = logging.getLogger("pipeline")
CONTROLLERS = ("path_following", "learned_policies", "scripted_safety")
ROOT = Path(__file__).resolve().parents[1]


def _default_scenarios() -> dict[str, dict[str, Any]]:
    return {"corridor_people": {"goal": [11.3, 1.0]}, "second_room": {"goal": [2.8, 5.4]},
            "clutter_room": {"goal": [8.4, 2.5],
                             "file": "pipeline/planning/scenarios/clutter_room.toml"}}


@dataclass(frozen=True)
class Params:
    seed: int = 0
    runs: int = 6
    max_s: float = 60.0
    dt: float = 0.1
    cruise: float = 0.35
    resolution: float = 0.1
    inflate_margin: float = 0.1
    safe_steps: int = 3
    avoid_max_s: float = 3.0
    cooldown_s: float = 2.0
    controllers: list[str] = field(default_factory=lambda: ["path_following",
                                                            "learned_policies"])
    scenarios: dict[str, dict[str, Any]] = field(default_factory=_default_scenarios)

    def __post_init__(self) -> None:
        for name in self.controllers:
            if name not in CONTROLLERS:
                raise ParamsError(f"wayfinding_closed_loop.controllers: unknown {name!r}; "
                                  f"known: {', '.join(CONTROLLERS)}")
        if "scripted_safety" in self.controllers:
            raise ParamsError("wayfinding_closed_loop.controllers: 'scripted_safety' waits for "
                              "issue 11's safety layer; wire it into "
                              "stages/wayfinding_closed_loop.py (Wayfinder(safety=...))")
        for name, spec in self.scenarios.items():
            unknown = set(spec) - {"goal", "file"}
            goal = spec.get("goal")
            if unknown or not (isinstance(goal, list | tuple) and len(goal) == 2):
                raise ParamsError(f"wayfinding_closed_loop.scenarios.{name}: needs goal = [x, y] "
                                  f"and optionally file = PATH; got {dict(spec)}")
        if self.runs < 1 or not self.max_s > 0:
            raise ParamsError("wayfinding_closed_loop: runs >= 1 and max_s > 0 needed")


def run(inputs: dict, params: Params) -> dict:
    from pipeline.planning.closed_loop import run_loop, summary
    from pipeline.planning.encounters import WAYFINDER, front_laser
    from pipeline.planning.grid import rasterise
    from pipeline.planning.perception import Perception
    from pipeline.planning.wayfinder import Wayfinder
    from pipeline.sim.batch import BatchSim
    from pipeline.sim.scenario import load_scenario

    classifiers = inputs["wayfinding_classifiers"]
    policies = {}
    for kind, table in inputs["wayfinding_policies"]["policies"].items():
        q = np.asarray(table["q"], dtype=np.float64)
        q[np.asarray(table["visits"]).sum(axis=1) == 0] = np.nan  # never visited: keep the path
        policies[kind] = q
    laser = front_laser()
    angles = np.asarray(laser.beam_angles)
    seeds = np.random.SeedSequence(params.seed).generate_state(len(params.scenarios))
    results: dict[str, dict] = {}
    for (name, spec), seed in zip(params.scenarios.items(), seeds, strict=True):
        scenario = load_scenario(ROOT / spec["file"] if "file" in spec else name)
        grid = rasterise(scenario, params.resolution, WAYFINDER.radius + params.inflate_margin)
        goals = np.tile(np.asarray(spec["goal"], dtype=np.float64), (params.runs, 1))
        results[name] = {}
        for controller in params.controllers:
            sim = BatchSim(scenario, params.runs, laser, rng=np.random.default_rng(int(seed)),
                           dt=params.dt, robot=WAYFINDER)
            learned = controller == "learned_policies"
            wayfinder = Wayfinder(
                grid, goals, Perception(classifiers["models"], tuple(classifiers["lags"]), angles)
                if learned else None, policies if learned else None, params.cruise,
                params.safe_steps, avoid_max_steps=int(round(params.avoid_max_s / params.dt)),
                cooldown_steps=int(round(params.cooldown_s / params.dt)))
            result = run_loop(sim, wayfinder, int(round(params.max_s / params.dt)),
                              laser.n_beams)
            results[name][controller] = {
                "summary": summary(result.runs), "runs": result.runs,
                "starts": np.round(result.starts, 6).tolist(),
                "planned_path": np.round(result.planned, 4).tolist(),
                "timeline": result.timeline}
            log.info("wayfinding_closed_loop: %s / %s: %s", name, controller,
                     results[name][controller]["summary"])
    return {"wayfinding_closed_loop": {
        "results": results, "controllers": list(params.controllers),
        "scenarios": {n: dict(s) for n, s in params.scenarios.items()},
        "sizes": {"runs": params.runs, "max_s": params.max_s},
        "not_yet": {"scripted_safety": "issue 11 (scripted safety layer)",
                    "reactive_people": "issue 11 (social-force movers)"}}}


STAGE = Stage(
    name="wayfinding_closed_loop",
    run=run,
    inputs=("wayfinding_classifiers", "wayfinding_policies"),
    outputs=("wayfinding_closed_loop",),
    params_type=Params,
    description="wayfinding: path following alone vs with the learned policies, closed loop",
)

#: The full size: `python -m stages.wayfinding_closed_loop --full` (outputs under build/full/).
FULL = {"runs": 50, "max_s": 120.0}

if __name__ == "__main__":
    from pipeline.full_size import main

    main(STAGE, FULL)
