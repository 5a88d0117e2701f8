"""Stage simulate_demos: scripted demonstrators drive in scenarios where no real log exists,
and each run is written as a ROS 2 MCAP log — so simulated demonstrations enter the same ingest
path as real logs ("the programmer driving": right-wall following with a laser, obstacle
avoidance towards the freer side, colour-dependent turning, the UCI rule)."""

from __future__ import annotations

import logging
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.evaluation.closed_loop import run_metrics
from pipeline.io.artifacts import to_json
from pipeline.params import ParamsError
from pipeline.sim import BatchSim, SonarRing, hokuyo_240, lds_360, load_scenario
from pipeline.sim.controllers import (
    ColourTurner,
    FreerSideAvoider,
    LaserRightWallFollower,
    UciWallFollower,
)
from pipeline.sim.recording import write_run_mcap
from pipeline.sim.robot import FOOTBOT, SCITOS_G5
from pipeline.stage import Stage

log = logging.getLogger("pipeline")
SENSORS = {"sonar": SonarRing, "hokuyo_240": lambda: hokuyo_240(no_return="inf"),
           "lds_360": lambda: lds_360(no_return="inf", too_close="-inf")}
CONTROLLERS = ("uci_rule", "laser_right_wall", "freer_side", "colour_turner")
ROBOTS = {"scitos_g5": SCITOS_G5, "footbot": FOOTBOT}


def _default_demos() -> dict[str, dict[str, Any]]:
    return {"avoid_arena": {"scenario": "arena_clutter", "controller": "freer_side",
                            "sensor": "lds_360"}}


@dataclass(frozen=True)
class Params:
    seed: int = 0
    n_steps: int = 1800  # 200 s at 9 Hz
    dt: float = 1 / 9
    demos: dict[str, dict[str, Any]] = field(default_factory=_default_demos)

    def __post_init__(self) -> None:
        for name, demo in self.demos.items():
            unknown = set(demo) - {"scenario", "controller", "sensor", "robot"}
            if unknown or demo.get("controller") not in CONTROLLERS \
                    or demo.get("sensor") not in SENSORS:
                raise ParamsError(f"demos.{name}: needs scenario, controller (one of "
                                  f"{', '.join(CONTROLLERS)}) and sensor (one of "
                                  f"{', '.join(SENSORS)}), optional robot (one of "
                                  f"{', '.join(ROBOTS)}); unknown keys {sorted(unknown)}")
            if demo.get("robot", "scitos_g5") not in ROBOTS:
                raise ParamsError(f"demos.{name}.robot: one of {', '.join(ROBOTS)}")
            load_scenario(demo["scenario"])


def _controller(kind: str, scan, radius: float) -> Any:
    angles = scan.angle_min + scan.angle_increment * np.arange(scan.n_beams)
    if kind == "uci_rule":
        return UciWallFollower()
    if kind == "laser_right_wall":
        return LaserRightWallFollower(angle_min=scan.angle_min,
                                      angle_increment=scan.angle_increment)
    if kind == "freer_side":
        # Distances are from the scanner at the centre: keep the body's radius clear too.
        return FreerSideAvoider(angles=tuple(angles), range_max=scan.range_max,
                                stop_distance=radius + 0.15, slow_distance=radius + 0.6)
    turner = ColourTurner(angles=tuple(angles))
    return lambda readings: turner(readings[:, :scan.n_beams], readings[:, scan.n_beams:])


def run(inputs: dict, params: Params) -> dict:
    scratch = Path(tempfile.mkdtemp(prefix="demos."))
    files: dict = {}
    report: dict = {}
    for k, (name, demo) in enumerate(params.demos.items()):
        sensor = SENSORS[demo["sensor"]]()
        colours = demo["controller"] == "colour_turner"
        sim = BatchSim(demo["scenario"], 1, sensor, rng=np.random.default_rng(params.seed + k),
                       dt=params.dt, colours=colours, robot=ROBOTS[demo.get("robot", "scitos_g5")])
        controller = _controller(demo["controller"], sensor.scan, sim.robot.radius)
        run_log = sim.run(controller, params.n_steps,
                          record_readings=True)
        ranges = run_log.readings[:, 0, :sensor.n_beams]
        path = scratch / f"{name}.mcap"
        write_run_mcap(path, run_log.t, run_log.poses[:, 0], run_log.commands[:, 0], ranges,
                       sensor.scan, frame_id=demo["sensor"])
        files[path.name] = path
        metrics = run_metrics(run_log.t, run_log.poses[:, 0], run_log.commands[:, 0],
                              run_log.contact[:, 0], lap_centre=run_log.lap_centre,
                              wheel_base=sim.robot.wheel_base, v_max=0.3,
                              min_laps=0)  # reported: distance, collisions, winding
        report[name] = {**demo, "n_steps": params.n_steps, **{
            key: metrics[key] for key in ("collisions", "contact_time_s", "distance_m",
                                          "winding_laps")}}
        log.info("simulate_demos: %s (%s in %s): %.1f m, %d collisions -> %s", name,
                 demo["controller"], demo["scenario"], metrics["distance_m"],
                 metrics["collisions"], path.name)
    files["demos.json"] = to_json(report).encode()
    return {"demo_logs": files}


STAGE = Stage(
    name="simulate_demos",
    run=run,
    inputs=(),
    outputs=("demo_logs",),
    params_type=Params,
    description="scripted demonstrators in simulated scenarios, written as MCAP logs",
)
