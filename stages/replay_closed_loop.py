"""Stage replay_closed_loop: the trained controllers drive simulated robots.

The Bayesian network and the k-th-set k-NN fitted on the real UCI logs (as stored by their fit
stages) choose one of the four UCI actions from a simulated 24-sonar ring at 9 Hz; actions map
to (v, ω) through params. 50 runs per controller and scenario from random start poses (the same
poses for every controller), through one executor: local processes, or a Dask cluster when
``scheduler`` (or the environment variable PIPELINE_DASK_SCHEDULER) names one.
"""

from __future__ import annotations

import functools
import json
import logging
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pipeline.evaluation.replay import ReplayJob, replay
from pipeline.models.stored import StoredBayesNet, StoredKnn
from pipeline.parallel import get_executor
from pipeline.params import ParamsError
from pipeline.sim import load_scenario
from pipeline.sim.controllers import ACTION_COMMANDS
from pipeline.sim.recording import write_run_mcap
from pipeline.stage import Stage
from pipeline.viz import figures
from pipeline.viz import rrd as rrd_files

log = logging.getLogger("pipeline")
KINDS = ("scripted", "bayesnet", "knn")


def _default_controllers() -> dict[str, dict[str, Any]]:
    return {"scripted_rule": {"kind": "scripted"}}


@dataclass(frozen=True)
class Params:
    seed: int = 0
    n_runs: int = 50
    n_steps: int = 3600  # 400 s at 9 Hz
    dt: float = 1 / 9
    scenarios: list[str] = field(default_factory=lambda: ["uci_room", "second_room"])
    controllers: dict[str, dict[str, Any]] = field(default_factory=_default_controllers)
    actions: dict[str, list[float]] = field(
        default_factory=lambda: {a: list(c) for a, c in ACTION_COMMANDS.items()})
    wall_band: list[float] = field(default_factory=lambda: [0.4, 1.0])
    min_laps: int = 3
    scheduler: str = ""  # "" = local processes (or PIPELINE_DASK_SCHEDULER); tcp://HOST:PORT
    n_workers: int = 2

    def __post_init__(self) -> None:
        for name, spec in self.controllers.items():
            if spec.get("kind") not in KINDS:
                raise ParamsError(f"controllers.{name}.kind must be one of {', '.join(KINDS)}")
        for scenario in self.scenarios:
            load_scenario(scenario)  # fails early, naming the file and key


def load_stored_model(options: dict) -> Any:
    """Module-level (picklable) loader of a stored model, run inside the workers."""
    if options["kind"] == "bayesnet":
        return StoredBayesNet(options["entry"])
    meta = json.loads((Path(options["path"]) / "models.json").read_text())
    config = meta["configs"][options["config"]]
    return StoredKnn(config, Path(options["path"]) / config["file"])


def controller_options(spec: dict, inputs: dict) -> tuple[str, dict]:
    if spec["kind"] == "scripted":
        return "scripted", {}
    config = str(spec.get("config", "4"))
    # The 24-sonar network reads the coarse-coded arcs; the k-NN reads what it was fitted on.
    features = "4" if spec["kind"] == "bayesnet" and config == "24" else config
    options = {"kind": spec["kind"], "config": config, "features": features}
    if spec["kind"] == "bayesnet":  # the stored network itself travels with the job
        options["entry"] = inputs["bayesnet_models"][config][spec.get("variant", "hill_climb")]
    else:
        options["path"] = str(inputs["knn_models"])
    return "model", options


def run(inputs: dict, params: Params) -> dict:
    jobs = [
        ReplayJob(controller=name, scenario=scenario, seed=params.seed + k,
                  n_runs=params.n_runs, n_steps=params.n_steps, dt=params.dt,
                  mapping={a: tuple(c) for a, c in params.actions.items()},
                  build=controller_options(spec, inputs), band=tuple(params.wall_band),
                  min_laps=params.min_laps)
        for k, scenario in enumerate(params.scenarios)
        for name, spec in params.controllers.items()
    ]
    with get_executor(params.scheduler or None, params.n_workers) as executor:
        results = executor.map(functools.partial(replay, load_model=load_stored_model), jobs)
    summary: dict = {}
    figure_files: dict = {}
    scratch = Path(tempfile.mkdtemp(prefix="replay."))
    recordings: dict = {}
    for result in results:
        name, scenario = result["controller"], result["scenario"]
        s = result["summary"]
        summary.setdefault(name, {})[scenario] = {"summary": s, "runs": result["runs"]}
        log.info("replay_closed_loop: %s in %s: %d/%d runs succeeded (%.0f %%, CI %.0f-%.0f %%)",
                 name, scenario, s["n_success"], s["n_runs"], 100 * s["success_rate"],
                 100 * s["success_ci"][0], 100 * s["success_ci"][1])
        world = load_scenario(scenario).scene
        figure_files[f"{name}_{scenario}.png"] = figures.trajectories(
            world.segments, world.circles, result["paths"], [r["success"] for r in result["runs"]],
            f"{name} in {scenario}: {s['n_success']}/{s['n_runs']} successful")
        rrd = scratch / f"{name}_{scenario}.rrd"
        rrd_files.write_runs_rrd(rrd, f"{name}_{scenario}", world.segments, result["t"],
                                 result["paths"], [r["success"] for r in result["runs"]],
                                 radius=0.29)
        recordings[rrd.name] = rrd
        for i, run_log in enumerate(result["recorded"]):
            path = scratch / f"{name}_{scenario}_run{i}.mcap"
            write_run_mcap(path, run_log["t"], run_log["poses"], run_log["commands"],
                           run_log["ranges"], run_log["scan"], frame_id="sonar_ring")
            recordings[path.name] = path
    return {"closed_loop": {"results": summary, "order": {
                "controllers": list(params.controllers), "scenarios": list(params.scenarios)},
                "n_steps": params.n_steps, "dt": params.dt, "min_laps": params.min_laps,
                "actions": {a: list(c) for a, c in params.actions.items()}},
            "closed_loop_figures": figure_files,
            "closed_loop_recordings": recordings}


STAGE = Stage(
    name="replay_closed_loop",
    run=run,
    inputs=("bayesnet_models", "knn_models"),
    outputs=("closed_loop", "closed_loop_figures", "closed_loop_recordings"),
    params_type=Params,
    description="trained controllers drive simulated robots (50 runs per scenario)",
)
