"""Stage wayfinding_closed_loop: the wayfinding loop judged in closed loop.

Scenarios (each with a destination in this stage's params): ``corridor_people`` (people
walking the corridor both ways), ``second_room`` (an L-shaped room with walking people) and
``clutter_room`` (static clutter, ``pipeline/planning/scenarios/``). A scenario with people
runs once per kind of people in ``people`` (the scenario's own ``people`` key overridden:
``reactive`` people steer round robots by social forces, ``non_reactive`` ones walk their
paths blind, ``pipeline/sim/movers.py``); one without people runs once, as kind ``none``.
Every controller and every kind of people starts from the same poses (one simulator seed per
scenario):

* ``path_following``: A* on the rasterised grid, pure pursuit, nothing else;
* ``scripted_safety``: the same with issue 11's scripted safety layer filtering the
  follower's commands (``Wayfinder(safety=...)``, :mod:`pipeline.planning.scripted_safety`;
  the layer's rule and its parameters ``[wayfinding_closed_loop.safety]``:
  ``pipeline/sim/safety.py``);
* ``learned_policies``: path following with the danger and kind models watching and the
  learned policies driving while the fused state is "avoidance needed" or worse, then a
  replan;
* ``learned_fused``: the same with each side's danger state from the stored laser + camera
  fusion (artifact ``wayfinding_camera``: the robot's 54-degree point-of-view image rendered
  every step, ``pipeline.planning.perception.SimCamera``); the kind model stays the laser's.

Verdicts: ``pipeline/planning/closed_loop.py``. The first, best and worst run of each batch
are kept as traces (``wayfinding_traces``, ``pipeline/planning/loop_trace.py``) for stage
record.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.params import ParamsError, check_full_sizes
from pipeline.sim.movers import PEOPLE_KINDS
from pipeline.stage import Stage

log = logging.getLogger("pipeline")
CONTROLLERS = ("path_following", "scripted_safety", "learned_policies", "learned_fused")
NO_PEOPLE = "none"  # the people kind of a scenario without people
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
    clearance_weight: float = 10.0  # A*'s clearance cost, the same for every controller
    clearance_m: float = 0.7071     # pipeline.planning.astar.passing_clearance() of the states
    map_aware: bool = True          # only what the static map does not explain hands over
    map_tolerance: float = 0.1      # m: a reading this near its map prediction is the map's
    shield: bool = True             # veto policy actions that drive into the scan (shield.py)
    shield_s: float = 0.5           # s: the look-ahead of a command's arc
    shield_m: float = 0.05          # m: blocked if the body would come nearer than this
    replan_seen_m: float = 1.5      # > 0: a replan avoids the unmapped readings this near
    controllers: list[str] = field(default_factory=lambda: list(CONTROLLERS[:3]))
    people: list[str] = field(default_factory=lambda: ["reactive", "non_reactive"])
    safety: dict[str, float] = field(default_factory=dict)  # SafetyPolicy fields
    scenarios: dict[str, dict[str, Any]] = field(default_factory=_default_scenarios)
    full: dict[str, Any] = field(default_factory=dict)  # the sizes of `pipeline full`

    def __post_init__(self) -> None:
        check_full_sizes(self, "wayfinding_closed_loop")
        for name in self.controllers:
            if name not in CONTROLLERS:
                raise ParamsError(f"wayfinding_closed_loop.controllers: unknown {name!r}; "
                                  f"known: {', '.join(CONTROLLERS)}")
        unknown_people = [p for p in self.people if p not in PEOPLE_KINDS]
        if unknown_people or not self.people:
            raise ParamsError(f"wayfinding_closed_loop.people: {unknown_people or 'empty'}; "
                              f"known: {', '.join(PEOPLE_KINDS)}")
        from pipeline.sim.safety import SafetyPolicy

        try:
            SafetyPolicy(**self.safety)
        except (TypeError, ValueError) as err:
            raise ParamsError(f"wayfinding_closed_loop.safety: {err}") from err
        for name, spec in self.scenarios.items():
            unknown = set(spec) - {"goal", "file"}
            goal = spec.get("goal")
            if unknown or not (isinstance(goal, list | tuple) and len(goal) == 2):
                raise ParamsError(f"wayfinding_closed_loop.scenarios.{name}: needs goal = [x, y] "
                                  f"and optionally file = PATH; got {dict(spec)}")
        if not (self.clearance_weight >= 0 and self.clearance_m > 0):
            raise ParamsError("wayfinding_closed_loop: clearance_weight >= 0 and clearance_m > 0 "
                              f"needed, got {self.clearance_weight}, {self.clearance_m}")
        if self.runs < 1 or not self.max_s > 0:
            raise ParamsError("wayfinding_closed_loop: runs >= 1 and max_s > 0 needed")


def people_worlds(scenario, people: list[str]) -> list[tuple[str, Any]]:
    """(people kind, scenario) pairs to run: the scenario with its ``people`` key set to each
    kind, or only itself (kind ``none``) when it has no people."""
    if not scenario.movers:
        return [(NO_PEOPLE, scenario)]
    return [(kind, dataclasses.replace(scenario, people=kind)) for kind in people]


def _wayfinder(controller: str, grid, goals: np.ndarray, params: Params, classifiers: dict,
               policies: dict, laser, angles: np.ndarray, scene=None, camera: dict | None = None,
               sim=None):
    from pipeline.models.camera_danger import CameraDanger
    from pipeline.planning.encounters import WAYFINDER
    from pipeline.planning.known_map import KnownMap
    from pipeline.planning.perception import Perception, SimCamera
    from pipeline.planning.scripted_safety import ScriptedSafety
    from pipeline.planning.shield import Shield
    from pipeline.planning.wayfinder import Wayfinder

    learned = controller in ("learned_policies", "learned_fused")
    fused = {}
    if controller == "learned_fused":
        models = camera["models"]
        width, height = models["image"]
        fused = {"camera": CameraDanger(models),
                 "camera_source": SimCamera(sim, scene, width, height, models["blocks"],
                                            models["rows"])}
    safety = (ScriptedSafety(laser, params.dt, _policy(params))
              if controller == "scripted_safety" else None)
    return Wayfinder(
        grid, goals, Perception(classifiers["models"], tuple(classifiers["lags"]), angles,
                                **fused)
        if learned else None, policies if learned else None, params.cruise,
        params.safe_steps, avoid_max_steps=int(round(params.avoid_max_s / params.dt)),
        cooldown_steps=int(round(params.cooldown_s / params.dt)), safety=safety,
        clearance={"clearance_weight": params.clearance_weight, "prefer_m": params.clearance_m},
        known_map=KnownMap(scene, *laser.rays(), laser.max_range, params.map_tolerance)
        if params.map_aware and scene is not None else None,
        shield=Shield(WAYFINDER.radius, laser.range_min, params.shield_s, params.shield_m)
        if learned and params.shield else None,
        replan_seen=params.replan_seen_m if learned else 0.0,
        inflate=WAYFINDER.radius + params.inflate_margin)


def run(inputs: dict, params: Params) -> dict:
    from pipeline.planning.closed_loop import run_loop, summary
    from pipeline.planning.encounters import WAYFINDER, front_laser
    from pipeline.planning.grid import rasterise
    from pipeline.planning.loop_trace import LoopRecorder, trace_npz
    from pipeline.planning.observation import ACTION_NAMES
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
    traces: dict[str, bytes] = {}  # first, best, worst run per batch: stage record's
    for (name, spec), seed in zip(params.scenarios.items(), seeds, strict=True):
        scenario = load_scenario(ROOT / spec["file"] if "file" in spec else name)
        grid = rasterise(scenario, params.resolution, WAYFINDER.radius + params.inflate_margin)
        goals = np.tile(np.asarray(spec["goal"], dtype=np.float64), (params.runs, 1))
        results[name] = {}
        for people, world in people_worlds(scenario, params.people):
            results[name][people] = {}
            for controller in params.controllers:
                # the same seed for every controller and people kind: the same starts
                sim = BatchSim(world, params.runs, laser, rng=np.random.default_rng(int(seed)),
                               dt=params.dt, robot=WAYFINDER)
                wayfinder = _wayfinder(controller, grid, goals, params, classifiers, policies,
                                       laser, angles, scenario.scene,
                                       inputs.get("wayfinding_camera"), sim)
                recorder = LoopRecorder()
                result = run_loop(sim, wayfinder, int(round(params.max_s / params.dt)),
                                  laser.n_beams, recorder)
                traces[f"{name}_{people}_{controller}.npz"] = trace_npz(
                    recorder, result.runs, spec.get("file", name), params.dt, angles,
                    laser.range_min, laser.range_max, WAYFINDER.radius, sim.movers.colours,
                    np.array(ACTION_NAMES))
                if wayfinder.shield is not None:
                    for i, r in enumerate(result.runs):
                        r["shielded_steps"] = int(wayfinder.shielded[i])
                if wayfinder.safety is not None:
                    layer = wayfinder.safety.layer
                    for i, r in enumerate(result.runs):
                        r["safety_share"] = float(layer.overridden[i] / max(layer.steps[i], 1))
                results[name][people][controller] = {
                    "summary": summary(result.runs), "runs": result.runs,
                    "starts": np.round(result.starts, 6).tolist(),
                    "planned_path": np.round(result.planned, 4).tolist(),
                    "timeline": result.timeline}
                log.info("wayfinding_closed_loop: %s / %s people / %s: %s", name, people,
                         controller, results[name][people][controller]["summary"])
    return {"wayfinding_closed_loop": {
        "results": results, "controllers": list(params.controllers),
        "people": list(params.people),
        "scenarios": {n: dict(s) for n, s in params.scenarios.items()},
        "sizes": {"runs": params.runs, "max_s": params.max_s},
        "planner": {"inflate_m": WAYFINDER.radius + params.inflate_margin,
                    "clearance_m": params.clearance_m,
                    "clearance_weight": params.clearance_weight,
                    "map_aware": params.map_aware, "map_tolerance_m": params.map_tolerance,
                    "shield": params.shield, "shield_s": params.shield_s,
                    "shield_m": params.shield_m, "replan_seen_m": params.replan_seen_m},
        "safety_policy": {k: v for k, v in dataclasses.asdict(_policy(params)).items()
                          if k != "danger"}}, "wayfinding_traces": traces}


def _policy(params: Params):
    from pipeline.sim.safety import SafetyPolicy

    return SafetyPolicy(**params.safety)


STAGE = Stage(
    name="wayfinding_closed_loop",
    run=run,
    inputs=("wayfinding_classifiers", "wayfinding_policies", "wayfinding_camera"),
    outputs=("wayfinding_closed_loop", "wayfinding_traces"),
    params_type=Params,
    description="wayfinding: path following alone, with the scripted safety layer, with the "
                "learned policies; reactive and non-reactive people, closed loop",
)

if __name__ == "__main__":  # --full: the sizes of its params.toml [.full] table
    from pipeline.full_size import main

    main(STAGE.name)
