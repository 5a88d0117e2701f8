"""Stage narmax_closed_loop: the fitted NARMAX controllers drive the simulated robot.

Every test runs the learned controller and, from the same start poses, the scripted
demonstrator it learned from. E1: right-wall following in the training room (success: no
collision and at least ``min_laps`` anticlockwise laps). E2: the learned route from 10 points
along it, k-means regions against one polynomial (success: a lap, on the route, no collision).
E3: 20 starts before two boxes side by
side (success: past ``finish_x`` without a collision) and 16 starts each facing a left and a
right corner (success: no collision and ``escape_m`` away from the corner at the end).
Success counts carry Wilson intervals (``evaluation.closed_loop``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.stage import Stage

log = logging.getLogger("pipeline")


@dataclass(frozen=True)
class WallTest:
    scenario: str = "corners"
    n_starts: int = 10
    n_steps: int = 1200
    min_laps: int = 1


@dataclass(frozen=True)
class RouteTest:
    n_starts: int = 10  # evenly spaced along the route, heading along it
    n_steps: int = 800  # 200 s: one lap of the route takes about 75 s at 0.15 m/s
    min_laps: int = 1
    max_deviation: float = 0.6  # m from the route: farther counts as having lost it


@dataclass(frozen=True)
class BoxesTest:
    scenario: str = "two_boxes"
    n_starts: int = 20
    n_steps: int = 320
    finish_x: float = 5.5


@dataclass(frozen=True)
class CornerTest:
    scenario: str = "corner_room"
    n_starts: int = 16
    n_steps: int = 240
    distance: tuple[float, float] = (0.9, 1.3)  # start distance from the corner, m
    offset_deg: tuple[float, float] = (15.0, 40.0)  # heading off the corner direction
    escape_m: float = 1.5


@dataclass(frozen=True)
class Params:
    seed: int = 0
    dt: float = 0.25
    e1: WallTest = field(default_factory=WallTest)
    e2: RouteTest = field(default_factory=RouteTest)
    e3_boxes: BoxesTest = field(default_factory=BoxesTest)
    e3_corners: CornerTest = field(default_factory=CornerTest)


def wall_policy(controller: Any):
    """U (N, 11) -> (v, ω): the region of the nearest centre picks the models."""
    from pipeline.features.narmax_inputs import input_matrix

    names = controller.models_[0]["v"].feature_names_in_

    def policy(U: np.ndarray) -> np.ndarray:
        labels = controller.region(U)
        X = input_matrix(U, names)
        out = np.zeros((len(U), 2))
        for r in np.unique(labels):
            rows = labels == r
            out[rows, 0] = controller.models_[r]["v"].predict_array(X[rows])
            out[rows, 1] = controller.models_[r]["omega"].predict_array(X[rows])
        out[:, 0] = np.maximum(out[:, 0], 0.0)  # the demonstrator never reverses
        return out

    return policy


def route_policy(controller: Any, v: float):
    """U (N, 11) -> (v, ω): ω from the region's model, v clamped."""

    def policy(U: np.ndarray) -> np.ndarray:
        labels = controller.region(U)
        out = np.column_stack([np.full(len(U), v), np.zeros(len(U))])
        for r in np.unique(labels):
            rows = labels == r
            out[rows, 1] = controller.models_[r]["omega"].predict_array(U[rows])
        return out

    return policy


def route_test(test: RouteTest, demo: dict, controllers: dict, dt: float, seed: int) -> dict:
    """Starts from any point of the route: success = at least ``min_laps`` laps round the
    route, never farther than ``max_deviation`` from it, no collision."""
    from pipeline.sim.controllers import RouteFollower

    follower = RouteFollower(waypoints=tuple(tuple(p) for p in demo["route"]),
                             **demo["settings"])
    length = float(follower._segments()[2][-1])
    s0 = np.arange(test.n_starts) * length / test.n_starts
    xy = follower.point_at(s0)
    ahead = follower.point_at(s0 + 0.05)
    starts = np.column_stack([xy, np.arctan2(ahead[:, 1] - xy[:, 1], ahead[:, 0] - xy[:, 0])])
    out = {}
    for name, make in controllers.items():
        _, run_log = _drive(demo["scenario"], make, starts, test.n_starts, test.n_steps, dt,
                            seed)
        T, N = run_log.poses.shape[:2]
        flat = run_log.poses[:, :, :2].reshape(-1, 2)
        nearest = follower.point_at(follower.progress(flat))
        deviation = np.hypot(*(flat - nearest).T).reshape(T, N).max(axis=0)
        # Laps as progress along the route, unwrapped step by step.
        s = follower.progress(flat).reshape(T, N)
        ds = np.diff(s, axis=0)
        ds = (ds + length / 2) % length - length / 2
        laps = ds.sum(axis=0) / length
        ok = (laps >= test.min_laps) & (deviation <= test.max_deviation) & ~_collided(run_log)
        out[name] = _summary(ok, {"laps": laps, "max_deviation_m": deviation,
                                  "collisions": run_log.contact_events})
    return out


def avoid_policy(model: Any, v: float, v_model: Any = None, v_max: float = 0.2):
    """ω from the fitted model; v clamped at ``v`` (the study) or from ``v_model``."""

    def policy(U: np.ndarray) -> np.ndarray:
        speed = (np.full(len(U), v) if v_model is None
                 else np.clip(v_model.predict_array(U), 0.0, v_max))
        return np.column_stack([speed, model.predict_array(U)])

    return policy


def corner_starts(test: CornerTest, rng: np.random.Generator, side: str) -> np.ndarray:
    """Start poses facing a corner with it on the robot's ``side`` (left: top-left corner)."""
    size = 4.0
    corner = np.array([0.0, size]) if side == "left" else np.array([size, 0.0])
    into_room = math.radians(-45.0) if side == "left" else math.radians(135.0)
    d = rng.uniform(*test.distance, test.n_starts)
    spread = rng.uniform(-math.radians(20), math.radians(20), test.n_starts)
    xy = corner + np.column_stack([np.cos(into_room + spread), np.sin(into_room + spread)]) * d[
        :, None]
    towards = np.arctan2(corner[1] - xy[:, 1], corner[0] - xy[:, 0])
    offset = np.radians(rng.uniform(*test.offset_deg, test.n_starts))
    heading = towards - offset if side == "left" else towards + offset
    return np.column_stack([xy, heading])


def _drive(scenario: str, controller: Any, starts: np.ndarray | None, n: int, n_steps: int,
           dt: float, seed: int):
    from pipeline.sim import BatchSim, hokuyo_240

    sensor = hokuyo_240(no_return="inf")
    sim = BatchSim(scenario, n, sensor, rng=np.random.default_rng(seed), dt=dt,
                   start_poses=starts)
    return sim, sim.run(controller(sensor.scan, sim.robot.radius), n_steps)


def _sector_controller(policy):
    from pipeline.sim.controllers import SectorPolicyController

    def make(scan, radius):
        return SectorPolicyController(policy, scan.angle_min, scan.angle_increment,
                                      scan.range_min, scan.range_max)

    return make


def _demonstrator(kind: str, settings: dict):
    from stages.narmax_demos import demonstrator

    return lambda scan, radius: demonstrator(kind, scan, radius, settings)


def _collided(run_log) -> np.ndarray:
    return run_log.contact_events > 0


def _contact_before(contact: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Per robot: any contact in the steps before ``steps[i]`` (the task was done then; what
    the robot does afterwards is not part of the test)."""
    t = np.arange(contact.shape[0])[:, None]
    return (contact & (t <= steps[None, :])).any(axis=0)


def _summary(success: np.ndarray, extra: dict | None = None) -> dict[str, Any]:
    from pipeline.evaluation.closed_loop import wilson_interval

    n, k = len(success), int(np.sum(success))
    return {"n_runs": n, "n_success": k, "success_ci": list(wilson_interval(k, n)),
            "success": [bool(s) for s in success], **(extra or {})}


def wall_test(test: WallTest, controllers: dict, dt: float, seed: int) -> dict:
    from pipeline.sim import BatchSim, hokuyo_240, load_scenario
    from pipeline.sim.world import winding_laps

    # The scenario's along-wall starts keep the wall on the left: turned round, on the right.
    probe = BatchSim(test.scenario, test.n_starts, hokuyo_240(), rng=np.random.default_rng(seed),
                     dt=dt)
    starts = probe.poses.copy()
    starts[:, 2] = np.arctan2(-np.sin(starts[:, 2]), -np.cos(starts[:, 2]))
    centre = load_scenario(test.scenario).lap_centre
    out = {}
    for name, make in controllers.items():
        _, run_log = _drive(test.scenario, make, starts, test.n_starts, test.n_steps, dt, seed)
        path = np.concatenate([run_log.poses[..., :2], run_log.final_poses[None, :, :2]])
        laps = np.array([winding_laps(path[:, i], centre) for i in range(test.n_starts)])
        ok = ~_collided(run_log) & (laps >= test.min_laps)
        out[name] = _summary(ok, {"laps": laps, "collisions": run_log.contact_events})
    return out


def boxes_test(test: BoxesTest, controllers: dict, dt: float, seed: int) -> dict:
    out = {}
    for name, make in controllers.items():
        _, run_log = _drive(test.scenario, make, None, test.n_starts, test.n_steps, dt, seed)
        past = run_log.poses[:, :, 0] > test.finish_x
        reached = past.any(axis=0)
        clean = ~_contact_before(run_log.contact, np.where(reached, past.argmax(axis=0),
                                                            test.n_steps))
        out[name] = _summary(reached & clean, {"reached": reached,
                                               "collisions": run_log.contact_events})
    return out


def corner_test(test: CornerTest, controllers: dict, dt: float, seed: int) -> dict:
    out: dict = {}
    for k, side in enumerate(("left", "right")):
        starts = corner_starts(test, np.random.default_rng(seed + k), side)
        corner = np.array([0.0, 4.0]) if side == "left" else np.array([4.0, 0.0])
        for name, make in controllers.items():
            _, run_log = _drive(test.scenario, make, starts, test.n_starts, test.n_steps, dt,
                                seed)
            distance = np.hypot(run_log.poses[:, :, 0] - corner[0],
                                run_log.poses[:, :, 1] - corner[1])
            out_of_corner = distance >= test.escape_m
            escaped = out_of_corner.any(axis=0)
            clean = ~_contact_before(run_log.contact, np.where(
                escaped, out_of_corner.argmax(axis=0), test.n_steps))
            out.setdefault(side, {})[name] = _summary(
                escaped & clean, {"escaped": escaped, "collisions": run_log.contact_events})
    return out


def _run(inputs: dict, params: Params) -> dict:
    from pipeline.io.artifacts import read_json
    from pipeline.models.narmax import NarmaxRegressor
    from pipeline.models.narmax.published import E3_AVOID, PublishedPolynomial
    from pipeline.models.regions import RegionController

    models = inputs["narmax_models"]
    demos = read_json(Path(inputs["narmax_demo_logs"]) / "demos.json")["demos"]
    settings = {"e1": demos[models["e1_demo"]]["settings"],
                "e3": demos[models["e3"]["demo"]]["settings"]}
    avoid = NarmaxRegressor.from_dict(models["e3"]["model"])
    wall_controllers = {
        f"narmax_{variant}": _sector_controller(wall_policy(
            RegionController.from_dict(fitted["controller"], NarmaxRegressor)))
        for variant, fitted in models["e1"].items()}
    wall_controllers["demonstrator"] = _demonstrator("laser_right_wall", settings["e1"])
    e1 = wall_test(params.e1, wall_controllers, params.dt, params.seed)
    e2_demo = demos[models["e2"]["demo"]]
    route_controllers = {
        f"narmax_{label}": _sector_controller(route_policy(
            RegionController.from_dict(models["e2"][label]["controller"], NarmaxRegressor),
            models["e2"]["v"])) for label in ("regions", "single")}
    e2 = route_test(params.e2, e2_demo, route_controllers, params.dt, params.seed)
    v_model = NarmaxRegressor.from_dict(models["e3"]["v_model"])
    e3_controllers = {
        "narmax": _sector_controller(avoid_policy(avoid, models["e3"]["v"])),
        "narmax_learned_v": _sector_controller(avoid_policy(avoid, models["e3"]["v"], v_model,
                                                            models["e3"]["v_max"])),
        "demonstrator": _demonstrator("freer_side", settings.get("e3", {})),
        # The study's own polynomial on the same starts: how hard these tests are.
        "published": _sector_controller(avoid_policy(
            PublishedPolynomial.from_terms(E3_AVOID, [f"u{k}" for k in range(1, 12)]),
            models["e3"]["v"]))}
    e3_boxes = boxes_test(params.e3_boxes, e3_controllers, params.dt, params.seed)
    e3_corners = corner_test(params.e3_corners, e3_controllers, params.dt, params.seed)
    for label, result in (("E1 wall", e1), ("E2 route", e2), ("E3 two boxes", e3_boxes),
                          ("E3 left corner", e3_corners["left"]),
                          ("E3 right corner", e3_corners["right"])):
        log.info("narmax_closed_loop: %s: %s", label, ", ".join(
            f"{name} {r['n_success']}/{r['n_runs']}" for name, r in result.items()))
    return {"narmax_closed_loop": {"e1": e1, "e2": e2, "e3_boxes": e3_boxes,
                                   "e3_corners": e3_corners}}


def run(inputs: dict, params: Params) -> dict:
    from threadpoolctl import threadpool_limits

    # Small matrices, 2 shared cores: BLAS threads only spin.
    with threadpool_limits(1):
        return _run(inputs, params)


STAGE = Stage(
    name="narmax_closed_loop",
    run=run,
    inputs=("narmax_models", "narmax_demo_logs"),
    outputs=("narmax_closed_loop",),
    params_type=Params,
    description="fitted NARMAX controllers (and their demonstrators) in the simulator",
)
