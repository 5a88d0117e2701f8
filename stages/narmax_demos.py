"""Stage narmax_demos: scripted demonstrations for the NARMAX experiments, logged at 4 Hz (as
the published SCITOS G5 setup was) and written as ROS 2 MCAP — they reach the fit only through
the same ingest path as a real log.

E1: right-wall following (one long run) in a room with concave and convex corners.
E3: obstacle avoidance towards the freer side, 16 runs from S to F (each cut at the finish
line ``finish_x``). E2: a route (closed polyline) driven by a demonstrator that knows where it
is (pure pursuit on the true pose) — the learner sees only the laser. E4: colour-dependent
turning (red right, green left) in a red-only and a green-only room; E5: a route to a blue
pillar past a red and a green box; E6: that route, a wait until the pillar is taken away, then
two doors. The E4-E6 logs carry the laser's intensities (by surface
colour), from which the learner reads the colours.
"""

from __future__ import annotations

import logging
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.io.artifacts import to_json
from pipeline.params import ParamsError
from pipeline.stage import Stage

log = logging.getLogger("pipeline")
CONTROLLERS = ("laser_right_wall", "freer_side", "route", "colour_turn", "target_route",
               "door_route")
#: Demonstrators that see colours; their logs carry the laser intensities.
COLOUR_SEEING = ("colour_turn", "target_route", "door_route")


@dataclass(frozen=True)
class Demo:
    scenario: str
    controller: str
    runs: int = 1
    n_steps: int = 800
    start_poses: tuple[tuple[float, ...], ...] = ()  # (x, y, θ°) per run; () = the scenario's
    finish_x: float = 0.0  # > 0: a run ends when the robot's x passes it
    settings: dict[str, float] = field(default_factory=dict)  # the demonstrator's parameters
    route: tuple[tuple[float, ...], ...] = ()  # "route": the closed route's waypoints (x, y)
    # The robot executes the demonstrator's ω plus slowly varying noise (AR(1), this
    # stationary std in rad/s) while the log keeps the demonstrator's own command — the
    # corrections it makes show the learner how to get back on track (as DART does).
    drift_omega: float = 0.0

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ParamsError(f"controller {self.controller!r} is not one of {CONTROLLERS}")
        if self.start_poses and len(self.start_poses) != self.runs:
            raise ParamsError(f"{len(self.start_poses)} start_poses for {self.runs} runs")
        if (self.controller == "route") != bool(self.route):
            raise ParamsError("route waypoints go with controller = 'route' (and only there)")
        if self.runs < 1 or self.n_steps < 2:
            raise ParamsError(f"need runs >= 1 and n_steps >= 2, got {self.runs}, "
                              f"{self.n_steps}")


@dataclass(frozen=True)
class Params:
    seed: int = 0
    dt: float = 0.25  # 4 Hz, the published logging rate
    demos: dict[str, Demo] = field(default_factory=dict)


def demonstrator(kind: str, scan: Any, radius: float, settings: dict[str, float]) -> Any:
    """The scripted demonstrator for ``kind``: ranges (N, n_beams) -> commands (N, 2)."""
    from pipeline.sim.controllers import FreerSideAvoider, LaserRightWallFollower

    if kind == "door_route":
        from pipeline.sim.door_route import DoorRouteDemonstrator

        return DoorRouteDemonstrator(scan, radius, **settings)
    if kind == "target_route":
        from pipeline.sim.target_route import TargetRouteDemonstrator

        return TargetRouteDemonstrator(scan, radius, **settings)
    if kind == "colour_turn":
        from pipeline.sim.colour_avoider import ColourAvoider

        angles = scan.angle_min + scan.angle_increment * np.arange(scan.n_beams)
        return ColourAvoider(angles=tuple(angles), radius=radius, **settings)
    if kind == "laser_right_wall":
        return LaserRightWallFollower(angle_min=scan.angle_min,
                                      angle_increment=scan.angle_increment, **settings)
    angles = scan.angle_min + scan.angle_increment * np.arange(scan.n_beams)
    base = {"stop_distance": radius + 0.15, "slow_distance": radius + 0.6}
    return FreerSideAvoider(angles=tuple(angles), range_max=scan.range_max,
                            **{**base, **settings})


def route_follower(demo: Demo) -> Any:
    from pipeline.sim.controllers import RouteFollower

    return RouteFollower(waypoints=tuple(tuple(p) for p in demo.route), **demo.settings)


def _drive(sim: Any, command: Any, n_steps: int, drift: float,
           rng: np.random.Generator) -> Any:
    """Step the demonstration here (same order as ``BatchSim.run``: sense, command, step):
    ``command(readings, poses, colours)`` may read the true pose (the route demonstrator
    does) or the colour ids of the beams' hits (the colour turner), and the executed ω carries
    AR(1) drift while the log keeps the command."""
    from types import SimpleNamespace

    T, N = n_steps, sim.n_robots
    poses, commands = np.empty((T, N, 3)), np.empty((T, N, 2))
    readings, contact = np.empty((T, N, sim.sensor.n_beams)), np.zeros((T, N), dtype=bool)
    colours = np.empty((T, N, sim.sensor.n_beams), dtype=np.int64)
    rho = 0.95  # drift correlation per step (a ~5 s memory at 4 Hz)
    noise = np.zeros(N)
    for k in range(T):
        readings[k] = sim.sense()[:, :sim.sensor.n_beams]
        colours[k] = sim.colours
        commands[k] = command(readings[k], sim.poses, colours[k])
        poses[k], contact[k] = sim.poses, sim.contact
        noise = rho * noise + drift * np.sqrt(1 - rho * rho) * rng.standard_normal(N)
        sim.step(commands[k] + np.column_stack([np.zeros(N), noise]))
    return SimpleNamespace(t=np.arange(T) * sim.dt, poses=poses, commands=commands,
                           readings=readings, contact=contact, colours=colours)


def simulate(name: str, demo: Demo, seed: int, dt: float, folder: Path) -> dict[str, Any]:
    """Run the demonstrator ``demo.runs`` times (one batch) and write one MCAP per run."""
    from pipeline.sim import BatchSim, hokuyo_240
    from pipeline.sim.laser_intensity import laser_intensities
    from pipeline.sim.recording import write_run_mcap

    sensor = hokuyo_240(no_return="inf")
    starts = None
    if demo.start_poses:
        starts = np.array([[x, y, math.radians(th)] for x, y, th in demo.start_poses])
    sim = BatchSim(demo.scenario, demo.runs, sensor, rng=np.random.default_rng(seed), dt=dt,
                   start_poses=starts)
    if demo.controller == "route":
        follower = route_follower(demo)
        run_log = _drive(sim, lambda readings, poses, _c: follower.commands(poses),
                         demo.n_steps, demo.drift_omega, np.random.default_rng([seed, 1]))
    elif demo.controller in COLOUR_SEEING:
        controller = demonstrator(demo.controller, sensor.scan, sim.robot.radius,
                                  demo.settings)
        run_log = _drive(sim, lambda readings, _p, colours: controller(readings, colours),
                         demo.n_steps, demo.drift_omega, np.random.default_rng([seed, 1]))
    elif demo.drift_omega > 0:
        controller = demonstrator(demo.controller, sensor.scan, sim.robot.radius,
                                  demo.settings)
        run_log = _drive(sim, lambda readings, _p, _c: controller(readings), demo.n_steps,
                         demo.drift_omega, np.random.default_rng([seed, 1]))
    else:
        controller = demonstrator(demo.controller, sensor.scan, sim.robot.radius,
                                  demo.settings)
        run_log = sim.run(controller, demo.n_steps, record_readings=True)
    runs = {}
    for i in range(demo.runs):
        end = demo.n_steps
        if demo.finish_x > 0:
            past = np.flatnonzero(run_log.poses[:, i, 0] > demo.finish_x)
            end = int(past[0]) + 1 if len(past) else demo.n_steps
        path = folder / f"{name}_run{i:02d}.mcap"
        colours = getattr(run_log, "colours", None)
        write_run_mcap(path, run_log.t[:end], run_log.poses[:end, i], run_log.commands[:end, i],
                       run_log.readings[:end, i, :sensor.n_beams], sensor.scan,
                       frame_id="hokuyo_240", intensities=None if colours is None
                       or demo.controller not in COLOUR_SEEING else laser_intensities(
                           colours[:end, i]))
        runs[path.stem] = {"n_steps": end, "finished": bool(end < demo.n_steps),
                           "collisions": int(np.sum(np.diff(run_log.contact[:end, i].astype(
                               int)) == 1) + int(run_log.contact[0, i]))}
    return runs


def run(inputs: dict, params: Params) -> dict:
    folder = Path(tempfile.mkdtemp(prefix="narmax_demos."))
    files: dict = {}
    report: dict = {"dt": params.dt, "demos": {}}
    for k, (name, demo) in enumerate(params.demos.items()):
        runs = simulate(name, demo, params.seed + k, params.dt, folder)
        report["demos"][name] = {"scenario": demo.scenario, "controller": demo.controller,
                                 "settings": demo.settings, "route": demo.route, "runs": runs}
        for stem in runs:
            files[f"{stem}.mcap"] = folder / f"{stem}.mcap"
        log.info("narmax_demos: %s: %d runs in %s, %d steps, %d collisions", name, demo.runs,
                 demo.scenario, sum(r["n_steps"] for r in runs.values()),
                 sum(r["collisions"] for r in runs.values()))
    files["demos.json"] = to_json(report).encode()
    return {"narmax_demo_logs": files}


STAGE = Stage(
    name="narmax_demos",
    run=run,
    inputs=(),
    outputs=("narmax_demo_logs",),
    params_type=Params,
    description="4 Hz scripted demonstrations for the NARMAX experiments, as MCAP logs",
)
