"""Stage narmax_bootstrap_loop: E5 in the closed loop — the bootstrapped polynomials drive to
the blue pillar, 10 runs as published (20 here), beside the demonstrator from the same starts.

Every step the controller computes what the learner computed from the logs: sectors, the
flags d, o, c and ω_w from the ranges and intensities (the simulator's hit colours through
``laser_intensities``), ω_o from the learned E3 polynomial and ω_t from the learned E4
polynomial (with its own held colour index); then v_r and ω_r. Success: within
``reach_m`` of the pillar's centre inside ``n_steps``, without a collision before.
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
    seed: int = 200  # other starts than the demonstrations'
    dt: float = 0.25
    scenario: str = "pillar_route"
    n_runs: int = 20
    n_steps: int = 480  # 120 s
    target: tuple[float, float] = (4.5, 2.5)
    reach_m: float = 1.0


class BootstrapController:
    """readings (N, 2B) of ``BatchSim(colours=True)`` -> (v_r, ω_r) of the fitted models."""

    def __init__(self, scan: Any, fitted: dict, flags: Any, omega_o, omega_t,
                 colour_bands: dict[str, float], colour_tol: float):
        from pipeline.features.laser_sectors import SectorCoder
        from pipeline.models.narmax import NarmaxRegressor

        self.scan, self.flags = scan, flags
        self.omega_o, self.omega_t = omega_o, omega_t
        self.bands, self.tol = colour_bands, colour_tol
        self.models = {out: NarmaxRegressor.from_dict(m) for out, m in fitted.items()}
        self.angles = scan.angle_min + scan.angle_increment * np.arange(scan.n_beams)
        self.coder = SectorCoder(n_sectors=11, fov_deg=240.0, reduce="mean", clip=1.5)
        self.held: np.ndarray | None = None
        self.last: dict[str, np.ndarray] = {}
        self.last_sectors: np.ndarray | None = None

    def __call__(self, readings: np.ndarray) -> np.ndarray:
        from pipeline.features.narmax_inputs import colour_index
        from pipeline.sim.laser_intensity import laser_intensities
        from stages.fit_narmax_bootstrap import INPUTS

        B, s = self.scan.n_beams, self.scan
        ranges = readings[:, :B]
        inten = laser_intensities(readings[:, B:2 * B].astype(np.int64))
        U = self.coder.transform(ranges, s.angle_min, s.angle_increment, s.range_min,
                                 s.range_max)
        now = colour_index(ranges, inten, self.bands, self.tol)
        self.held = now if self.held is None else np.where(now > 0, now, self.held)
        x = self.flags.flags(ranges, inten, self.angles, U)
        x["omega_o"], x["omega_t"] = self.omega_o(U), self.omega_t(U, self.held)
        X = np.column_stack([x[name] for name in INPUTS]).astype(np.float64)
        self.last, self.last_sectors = x, U  # (what E6's controller builds on)
        v = np.maximum(self.models["v"].predict_array(X), 0.0)  # never reverses
        return np.column_stack([v, self.models["omega"].predict_array(X)])


def _run(inputs: dict, params: Params) -> dict:
    from pathlib import Path

    from pipeline.evaluation.closed_loop import wilson_interval
    from pipeline.io.artifacts import read_json
    from pipeline.sim import BatchSim, hokuyo_240
    from stages.fit_narmax_bootstrap import FlagParams, sub_controllers
    from stages.narmax_demos import demonstrator

    fitted = inputs["narmax_bootstrap_models"]
    colour = inputs["narmax_colour_models"]
    flags = FlagParams.stored(fitted)
    omega_o, omega_t = sub_controllers(inputs)
    demos = read_json(Path(inputs["narmax_demo_logs"]) / "demos.json")["demos"]
    settings = demos[fitted["demo"]]["settings"]

    def learned(scan, radius):
        return BootstrapController(scan, fitted["models"], flags, omega_o, omega_t,
                                   colour["bands"], colour["tolerance"])

    def demo(scan, radius):
        rule = demonstrator("target_route", scan, radius, settings)
        return lambda r: rule(r[:, :scan.n_beams], r[:, scan.n_beams:2 * scan.n_beams])

    results = {}
    for name, make in (("narmax", learned), ("demonstrator", demo)):
        sensor = hokuyo_240(no_return="inf")
        sim = BatchSim(params.scenario, params.n_runs, sensor,
                       rng=np.random.default_rng(params.seed), dt=params.dt, colours=True)
        run_log = sim.run(make(sensor.scan, sim.robot.radius), params.n_steps)
        dist = np.hypot(run_log.poses[:, :, 0] - params.target[0],
                        run_log.poses[:, :, 1] - params.target[1])
        near = dist <= params.reach_m
        reached = near.any(axis=0)
        when = np.where(reached, near.argmax(axis=0), params.n_steps)
        t = np.arange(params.n_steps)[:, None]
        clean = ~(run_log.contact & (t <= when[None, :])).any(axis=0)
        ok = reached & clean
        k = int(ok.sum())
        results[name] = {"n_runs": params.n_runs, "n_success": k,
                         "success_ci": list(wilson_interval(k, params.n_runs)),
                         "reached": reached.tolist(), "collisions": run_log.contact_events.tolist(),
                         "time_to_target_s": [float(w * params.dt) if r else None
                                              for w, r in zip(when, reached, strict=True)],
                         "final_distance_m": dist[-1].round(3).tolist()}
        log.info("narmax_bootstrap_loop: %s: %d/%d reached the pillar without a collision",
                 name, k, params.n_runs)
    return {"narmax_bootstrap_closed_loop": {
        "scenario": params.scenario, "n_steps": params.n_steps, "dt": params.dt,
        "reach_m": params.reach_m, "results": results}}


def run(inputs: dict, params: Params) -> dict:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):  # small matrices, 2 shared cores: BLAS threads only spin
        return _run(inputs, params)


STAGE = Stage(
    name="narmax_bootstrap_loop",
    run=run,
    inputs=("narmax_bootstrap_models", "narmax_models", "narmax_colour_models",
            "narmax_demo_logs"),
    outputs=("narmax_bootstrap_closed_loop",),
    params_type=Params,
    description="E5 bootstrapped route to the blue pillar in the closed loop",
)
