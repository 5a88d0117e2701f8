"""Stage narmax_doors_loop: E6 in the closed loop — 10 runs as published: the route to the
pillar, the wait until it is taken away, then both doors to the far end.

The controller computes what the learner computed from the logs: the E5 inputs and v_r, ω_r
(``narmax_bootstrap_loop.BootstrapController``), the sectors and the state flag s (reached,
then the pillar out of view), then v_c and ω_c. Success: within ``reach_m`` of the pillar
before it goes, past ``finish_x`` by the end, no collision. The demonstrator runs from the
same starts.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from pipeline.stage import Stage

log = logging.getLogger("pipeline")


@dataclass(frozen=True)
class Params:
    seed: int = 300  # other starts than the demonstrations'
    dt: float = 0.25
    scenario: str = "pillar_doors"
    n_runs: int = 10  # as published
    n_steps: int = 640  # 160 s; the pillar goes at 110 s
    pillar: tuple[float, float] = (4.5, 2.5)
    removed_s: float = 110.0
    reach_m: float = 1.0
    finish_x: float = 8.0


class DoorController:
    """readings -> (v_c, ω_c): the E5 controller's inputs and outputs, the state s, sectors."""

    def __init__(self, boot: Any, fitted: dict):
        from pipeline.models.narmax import NarmaxRegressor

        self.boot = boot
        self.models = {out: NarmaxRegressor.from_dict(m) for out, m in fitted.items()}
        self.reached: np.ndarray | None = None
        self.s: np.ndarray | None = None

    def __call__(self, readings: np.ndarray) -> np.ndarray:
        e5 = self.boot(readings)
        x = self.boot.last
        if self.s is None:
            self.reached = np.zeros(len(readings), bool)
            self.s = np.zeros(len(readings), bool)
        self.reached |= x["d"].astype(bool)
        self.s |= self.reached & ~x["target_seen"].astype(bool)
        X = np.column_stack([e5, self.boot.last_sectors, self.s.astype(np.float64)])
        v = np.maximum(self.models["v"].predict_array(X), 0.0)
        return np.column_stack([v, self.models["omega"].predict_array(X)])


def _run(inputs: dict, params: Params) -> dict:
    from pathlib import Path

    from pipeline.evaluation.closed_loop import wilson_interval
    from pipeline.io.artifacts import read_json
    from pipeline.sim import BatchSim, hokuyo_240
    from stages.fit_narmax_bootstrap import FlagParams, sub_controllers
    from stages.narmax_bootstrap_loop import BootstrapController
    from stages.narmax_demos import demonstrator

    boot, colour = inputs["narmax_bootstrap_models"], inputs["narmax_colour_models"]
    fitted = inputs["narmax_doors_models"]
    flags = FlagParams.stored(boot)
    omega_o, omega_t = sub_controllers(inputs)
    demos = read_json(Path(inputs["narmax_demo_logs"]) / "demos.json")["demos"]
    settings = demos[fitted["demo"]]["settings"]

    def learned(models):
        def make(scan, radius):
            e5 = BootstrapController(scan, boot["models"], flags, omega_o, omega_t,
                                     colour["bands"], colour["tolerance"])
            return DoorController(e5, models)

        return make

    def demo(scan, radius):
        rule = demonstrator("door_route", scan, radius, settings)
        return lambda r: rule(r[:, :scan.n_beams], r[:, scan.n_beams:2 * scan.n_beams])

    results = {}
    controllers = {"narmax": learned(fitted["models"])}
    if "published_size" in fitted:
        controllers["narmax_published_size"] = learned(fitted["published_size"]["models"])
    controllers["demonstrator"] = demo
    for name, make in controllers.items():
        sensor = hokuyo_240(no_return="inf")
        sim = BatchSim(params.scenario, params.n_runs, sensor,
                       rng=np.random.default_rng(params.seed), dt=params.dt, colours=True)
        run_log = sim.run(make(sensor.scan, sim.robot.radius), params.n_steps)
        before = run_log.t < params.removed_s
        dist = np.hypot(run_log.poses[:, :, 0] - params.pillar[0],
                        run_log.poses[:, :, 1] - params.pillar[1])
        reached = (dist[before] <= params.reach_m).any(axis=0)
        finished = run_log.final_poses[:, 0] > params.finish_x
        clean = run_log.contact_events == 0
        ok = reached & finished & clean
        k = int(ok.sum())
        results[name] = {"n_runs": params.n_runs, "n_success": k,
                         "success_ci": list(wilson_interval(k, params.n_runs)),
                         "reached_pillar": reached.tolist(), "finished": finished.tolist(),
                         "collisions": run_log.contact_events.tolist(),
                         "final_x": run_log.final_poses[:, 0].round(2).tolist()}
        log.info("narmax_doors_loop: %s: %d/%d completed (reached %d, past the doors %d, "
                 "clean %d)", name, k, params.n_runs, int(reached.sum()), int(finished.sum()),
                 int(clean.sum()))
    return {"narmax_doors_closed_loop": {
        "scenario": params.scenario, "n_steps": params.n_steps, "dt": params.dt,
        "removed_s": params.removed_s, "finish_x": params.finish_x, "results": results}}


def run(inputs: dict, params: Params) -> dict:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):  # small matrices, 2 shared cores: BLAS threads only spin
        return _run(inputs, params)


STAGE = Stage(
    name="narmax_doors_loop",
    run=run,
    inputs=("narmax_doors_models", "narmax_bootstrap_models", "narmax_models",
            "narmax_colour_models", "narmax_demo_logs"),
    outputs=("narmax_doors_closed_loop",),
    params_type=Params,
    description="E6: route, wait for the pillar to go, two doors, in the closed loop",
)
