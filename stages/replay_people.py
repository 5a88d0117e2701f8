"""Stage replay_people: wall followers among people, with and without the safety layer.

The rule that labelled the UCI log and the 4-sonar models fitted on it (the same specs as
replay_closed_loop's) drive simulated SCITOS robots in ``second_room`` and ``corridor_people``
with both kinds of people (``reactive``: social forces, they steer round robots;
``non_reactive``: scripted walkers who do not look, the worst case), each controller alone and
behind the danger-aware safety layer (:mod:`pipeline.sim.safety`: an LDS-360 laser, the
danger labeller's geometry per side, stop, yield and turn away), on the state now
(``+safety``) and also on its kinematic forecast ``forecast_s`` ahead (``+safety+forecast``).
Success is reaching the end of the scenario's route within the run without a collision.
Collisions with people are split into those the robot caused and those it could not have
avoided (hit while stopped).

A controller's table may restrict its variants (``scenarios``, ``people``, ``safety``: lists),
so that the DAgger-trained models (``kind = "dagger"``) run only where they fit the time budget.

``people_runs``: per scenario and variant an NPZ of every run's path (``paths`` (T, N, 2)), the
people of each run's world (``people`` (T, N, K, 2), ``people_radii``, ``people_colours``) and
the times ``t``: the record stage draws its recordings from them.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.evaluation.people_runs import run_stem
from pipeline.evaluation.replay import NO_PEOPLE, ReplayJob, replay
from pipeline.parallel import get_executor
from pipeline.params import ParamsError, check_full_sizes
from pipeline.sim import load_scenario
from pipeline.sim.controllers import ACTION_COMMANDS
from pipeline.sim.movers import PEOPLE_KINDS
from pipeline.sim.safety import SafetyPolicy
from pipeline.stage import Stage
from stages.replay_closed_loop import controller_options, load_stored_model

log = logging.getLogger("pipeline")


def _controllers() -> dict[str, dict[str, Any]]:
    return {"scripted_rule": {"kind": "scripted"}}


#: Safety variants: the name's suffix, and whether the layer runs / forecasts.
SAFETY_VARIANTS = {"none": "", "layer": "+safety", "forecast": "+safety+forecast"}
RESTRICTIONS = ("scenarios", "people", "safety")
#: A run "turned round" when it went this far back along the route from its farthest point.
TURNED_ROUND_M = 1.0


@dataclass(frozen=True)
class Params:
    seed: int = 0
    n_runs: int = 20
    dt: float = 1 / 9
    # scenario -> run length in steps (the time limit for reaching the route's end)
    scenarios: dict[str, int] = field(default_factory=lambda: {"second_room": 2700})
    people: list[str] = field(default_factory=lambda: list(PEOPLE_KINDS))
    safety: list[str] = field(default_factory=lambda: list(SAFETY_VARIANTS))
    forecast_s: float = 0.5  # the "forecast" variant's horizon (s)
    controllers: dict[str, dict[str, Any]] = field(default_factory=_controllers)
    actions: dict[str, list[float]] = field(
        default_factory=lambda: {a: list(c) for a, c in ACTION_COMMANDS.items()})
    policy: dict[str, float] = field(default_factory=dict)  # SafetyPolicy fields
    # scenario -> SafetyPolicy fields that override ``policy`` there
    scenario_policy: dict[str, dict[str, float]] = field(default_factory=dict)
    wall_band: list[float] = field(default_factory=lambda: [0.4, 1.0])
    n_workers: int = 2
    full: dict[str, Any] = field(default_factory=dict)  # the sizes of `pipeline full`

    def __post_init__(self) -> None:
        check_full_sizes(self, "replay_people",
                         fixed=("controllers", "actions", "policy", "scenario_policy"))
        for scenario in self.scenarios:
            if load_scenario(scenario).route is None:
                raise ParamsError(f"replay_people.scenarios.{scenario}: the scenario has no "
                                  f"route to reach")
        kinds = [*PEOPLE_KINDS, NO_PEOPLE]
        unknown = [p for p in self.people if p not in kinds]
        if unknown:
            raise ParamsError(f"replay_people.people: {unknown} not in {kinds}")
        bad = [v for v in self.safety if v not in SAFETY_VARIANTS]
        if bad:
            raise ParamsError(f"replay_people.safety: {bad} not in {list(SAFETY_VARIANTS)}")
        for name, spec in self.controllers.items():
            for key in RESTRICTIONS:
                if not set(spec.get(key, [])) <= set(getattr(self, key)):
                    raise ParamsError(f"replay_people.controllers.{name}.{key}: "
                                      f"{spec[key]} not all in replay_people.{key}")
        unknown = [s for s in self.scenario_policy if s not in self.scenarios]
        if unknown:
            raise ParamsError(f"replay_people.scenario_policy: {unknown} not in "
                              f"replay_people.scenarios")
        for scenario in [None, *self.scenario_policy]:
            try:
                SafetyPolicy(**self.policy_for("forecast", scenario))
            except (TypeError, ValueError) as err:
                where = "policy" if scenario is None else f"scenario_policy.{scenario}"
                raise ParamsError(f"replay_people.{where}: {err}") from err

    def policy_for(self, safety: str, scenario: str | None = None) -> dict[str, float] | None:
        """The SafetyPolicy fields of a safety variant in ``scenario`` (None: no layer)."""
        if safety == "none":
            return None
        return {**self.policy, **self.scenario_policy.get(scenario, {}),
                "forecast_s": self.forecast_s if safety == "forecast" else 0.0}


def variant_name(controller: str, people: str, safety: str) -> str:
    return f"{controller}{SAFETY_VARIANTS[safety]}/{people}"


def _allowed(spec: dict, key: str, value: str) -> bool:
    return value in spec.get(key, [value])


def make_jobs(inputs: dict, params: Params) -> list[ReplayJob]:
    return [
        ReplayJob(controller=variant_name(name, people, safe), scenario=scenario,
                  seed=params.seed + k, n_runs=params.n_runs, n_steps=n_steps, dt=params.dt,
                  mapping={a: tuple(c) for a, c in params.actions.items()},
                  build=controller_options(spec, inputs), band=tuple(params.wall_band),
                  min_laps=0, goal="route", people=people,
                  safety=params.policy_for(safe, scenario), record_runs=0,
                  keep_paths=params.n_runs)
        for k, (scenario, n_steps) in enumerate(params.scenarios.items())
        for name, spec in params.controllers.items() if _allowed(spec, "scenarios", scenario)
        for people in params.people if _allowed(spec, "people", people)
        for safe in params.safety if _allowed(spec, "safety", safe)
        if people != NO_PEOPLE or safe == "none"  # the empty room: the controller alone
    ]


def along_route(path: np.ndarray, route: np.ndarray) -> np.ndarray:
    """Arc length (T,) along the polyline ``route`` (P, 2) of the nearest route point to each
    position of ``path`` (T, 2)."""
    a, e = route[:-1], route[1:] - route[:-1]
    length = np.hypot(e[:, 0], e[:, 1])
    rel = path[:, None, :] - a[None]
    u = np.clip(np.sum(rel * e, axis=-1) / np.maximum(length ** 2, 1e-12), 0.0, 1.0)
    gap = np.hypot(*(rel - u[..., None] * e).transpose(2, 0, 1))
    best = np.argmin(gap, axis=1)
    start = np.concatenate([[0.0], np.cumsum(length)[:-1]])
    return start[best] + u[np.arange(len(path)), best] * length[best]


def turned_round(path: np.ndarray, route: np.ndarray, back_m: float = TURNED_ROUND_M) -> bool:
    """Did the robot go back along the route by ``back_m`` from the farthest it had got,
    before it got within ``back_m`` of the route's end (what it does after does not count)?"""
    route = np.asarray(route, dtype=np.float64)
    s = along_route(np.asarray(path, dtype=np.float64), route)
    length = np.hypot(*np.diff(route, axis=0).T).sum()
    done = np.flatnonzero(s >= length - back_m)
    s = s[:done[0]] if len(done) else s
    return bool(len(s)) and bool((np.maximum.accumulate(s) - s).max() >= back_m)


def entry(runs: list[dict], summary: dict) -> dict:
    """Per variant: success rate (with its Wilson interval), the share of runs without a
    collision with people, and the people collisions split by who moved (0 without people)."""
    n = len(runs)
    return {
        "n_runs": n, "success_rate": summary["success_rate"],
        "success_ci": summary["success_ci"],
        "no_person_collision_rate": sum(r.get("person_collisions", 0) == 0 for r in runs) / n,
        "no_collision_rate": sum(r["collisions"] == 0 for r in runs) / n,
        "route_complete_rate": sum(bool(r["route_complete"]) for r in runs) / n,
        "turned_round_rate": sum(bool(r.get("turned_round")) for r in runs) / n,
        "person_collisions": sum(r.get("person_collisions", 0) for r in runs),
        "hit_while_stopped": sum(r.get("hit_while_stopped", 0) for r in runs),
        "caused": sum(r.get("caused", 0) for r in runs),
        "hit_while_moving_away": sum(r.get("hit_while_moving_away", 0) for r in runs),
        "wall_collisions": sum(r["collisions"] - r.get("person_collisions", 0) for r in runs),
        "median_progress_m": summary["metrics"]["progress_m"]["median"],
        "median_overridden_s": (summary["metrics"].get("safety_overridden_s") or {}).get(
            "median"),
        "median_forecast_only_s": (summary["metrics"].get("safety_forecast_only_s") or {}).get(
            "median"),
    }


def run(inputs: dict, params: Params) -> dict:
    jobs = make_jobs(inputs, params)
    with get_executor(None, params.n_workers) as executor:
        results = executor.map(functools.partial(replay, load_model=load_stored_model), jobs)
    out: dict = {}
    scratch = Path(tempfile.mkdtemp(prefix="replay_people."))
    run_paths: dict[str, Path] = {}
    for result in results:
        route = load_scenario(result["scenario"]).route
        for r, path in zip(result["runs"], result["paths"], strict=True):
            r["turned_round"] = turned_round(path, route)
        e = entry(result["runs"], result["summary"])
        out.setdefault(result["scenario"], {})[result["controller"]] = {**e,
                                                                        "runs": result["runs"]}
        paths = scratch / f"{run_stem(result['scenario'], result['controller'])}.npz"
        np.savez_compressed(paths, t=result["t"], variant=result["controller"],
                            scenario=result["scenario"],
                            paths=np.stack(result["paths"], axis=1).astype(np.float32),
                            people=np.zeros((len(result["t"]), 0, 0, 2), np.float32)
                            if result["movers"] is None else result["movers"],
                            people_radii=result["mover_radii"],
                            people_colours=result["mover_colours"])
        run_paths[paths.name] = paths
        log.info("replay_people: %s in %s: %.0f %% reached the route's end without collision, "
                 "%.0f %% without touching a person (%d hits while stopped, %d caused)",
                 result["controller"], result["scenario"], 100 * e["success_rate"],
                 100 * e["no_person_collision_rate"], e["hit_while_stopped"], e["caused"])
    return {"people_closed_loop": {
        "results": out, "n_runs": params.n_runs, "dt": params.dt,
        "scenarios": dict(params.scenarios), "controllers": list(params.controllers),
        "people": list(params.people), "safety": list(params.safety),
        "forecast_s": params.forecast_s,
        "policy": dataclasses.asdict(SafetyPolicy(**params.policy_for("forecast"))),
        "scenario_policy": {s: dict(p) for s, p in params.scenario_policy.items()},
    }, "people_runs": run_paths}


STAGE = Stage(
    name="replay_people",
    run=run,
    inputs=("bayesnet_models", "knn_models", "dagger_models"),
    outputs=("people_closed_loop", "people_runs"),
    params_type=Params,
    description="wall followers among reactive / non-reactive people, with and without the "
                "danger-aware safety layer",
)
