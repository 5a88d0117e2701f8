"""Stage narmax_colour_loop: E4 colour turning in the closed loop, 16 runs per colour.

The fitted polynomial, the published 21-term polynomial (as printed; and mirrored, since the
study does not say which end of the scan is u1) and the demonstrator drive from the same
start poses in the red-only and the green-only room, v clamped. Each sees what the learner
saw: the sectors of its laser and the colour index c read from the laser intensities (the
simulator's hit colours -> intensities -> intensity bands), held while nothing coloured is in
view. Measured: the share of steps with ω > 0 in the green room and ω < 0 in the red room
(published 97.651 % and 98.837 %), Cramér's V between colour and turn sign (published 0.96),
and the runs without a collision (Wilson intervals).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from pipeline.stage import Stage

log = logging.getLogger("pipeline")
ROOMS = {"green": "green_boxes", "red": "red_boxes"}


@dataclass(frozen=True)
class Params:
    seed: int = 100  # other starts than the demonstrations' (seed 0 + demo index)
    dt: float = 0.25
    n_runs: int = 16  # per colour, as published
    n_steps: int = 240  # 60 s


class ColourSectorController:
    """readings (N, 2B): ranges then the hits' colour ids (``BatchSim(colours=True)``) ->
    sectors U (N, 11) and c (N,) from the intensities -> ``policy(U, c)`` commands (N, 2)."""

    def __init__(self, policy: Any, scan: Any, bands: dict[str, float], tolerance: float):
        from pipeline.sim.controllers import SectorPolicyController

        self.policy, self.bands, self.tolerance = policy, bands, tolerance
        self.n_beams = scan.n_beams
        self.coder = SectorPolicyController(None, scan.angle_min, scan.angle_increment,
                                            scan.range_min, scan.range_max)
        self.c: np.ndarray | None = None
        self.seen: list[np.ndarray] = []

    def __call__(self, readings: np.ndarray) -> np.ndarray:
        from pipeline.features.narmax_inputs import colour_index
        from pipeline.sim.laser_intensity import laser_intensities

        ranges, ids = readings[:, :self.n_beams], readings[:, self.n_beams:2 * self.n_beams]
        now = colour_index(ranges, laser_intensities(ids.astype(np.int64)), self.bands,
                           self.tolerance)
        self.c = now if self.c is None else np.where(now > 0, now, self.c)
        self.seen.append(self.c.copy())
        return np.asarray(self.policy(self.coder.sectors(ranges), self.c), dtype=np.float64)


def polynomial_policy(omega_of, v: float):
    """(U, c) -> (v, ω): ω from ``omega_of(X)`` on [u1..u11, c]; c = 0 (nothing coloured
    seen yet) drives straight on."""

    def policy(U: np.ndarray, c: np.ndarray) -> np.ndarray:
        X = np.column_stack([U, c])
        omega = np.where(c > 0, omega_of(X), 0.0)
        return np.column_stack([np.full(len(U), v), omega])

    return policy


def published_omega(mirrored: bool):
    from pipeline.models.narmax.published import COLOUR_NAMES, COLOUR_TURNING, evaluate

    order = list(range(10, -1, -1)) + [11] if mirrored else list(range(12))
    return lambda X: evaluate(COLOUR_TURNING, COLOUR_NAMES, X[:, order])


def cramers_v(colour: np.ndarray, positive: np.ndarray) -> float:
    """Cramér's V of the 2 × 2 table colour × sign (= |φ|)."""
    table = np.array([[np.sum((colour == a) & (positive == b)) for b in (False, True)]
                      for a in (0, 1)], dtype=np.float64)
    n = table.sum()
    expected = table.sum(axis=1, keepdims=True) * table.sum(axis=0, keepdims=True) / n
    with np.errstate(invalid="ignore", divide="ignore"):
        chi2 = np.nansum(np.where(expected > 0, (table - expected) ** 2 / expected, 0.0))
    return float(np.sqrt(chi2 / n))


def run_colour(name: str, make: Any, params: Params) -> dict[str, Any]:
    from pipeline.evaluation.closed_loop import wilson_interval
    from pipeline.sim import BatchSim, hokuyo_240

    out: dict[str, Any] = {}
    signs, colours = [], []
    for k, (colour, scenario) in enumerate(ROOMS.items()):
        sensor = hokuyo_240(no_return="inf")
        sim = BatchSim(scenario, params.n_runs, sensor, rng=np.random.default_rng(
            [params.seed, k]), dt=params.dt, colours=True)
        run_log = sim.run(make(sensor.scan, sim.robot.radius), params.n_steps)
        omega = run_log.commands[:, :, 1]
        share = float(np.mean(omega > 0) if colour == "green" else np.mean(omega < 0))
        clean = run_log.contact_events == 0
        n_ok = int(clean.sum())
        out[colour] = {"turn_share": share, "n_runs": params.n_runs, "n_success": n_ok,
                       "success_ci": list(wilson_interval(n_ok, params.n_runs)),
                       "collisions": run_log.contact_events.tolist(),
                       "path_m": np.hypot(*np.diff(run_log.poses[:, :, :2], axis=0).T
                                          ).sum(axis=1).round(2).tolist()}
        signs.append((omega > 0).ravel())
        colours.append(np.full(omega.size, int(colour == "green")))
    out["cramers_v"] = cramers_v(np.concatenate(colours), np.concatenate(signs))
    log.info("narmax_colour_loop: %s: ω > 0 at green %.1f %%, ω < 0 at red %.1f %%, V %.2f, "
             "clean runs %d/%d and %d/%d", name, 100 * out["green"]["turn_share"],
             100 * out["red"]["turn_share"], out["cramers_v"], out["green"]["n_success"],
             params.n_runs, out["red"]["n_success"], params.n_runs)
    return out


def _run(inputs: dict, params: Params) -> dict:
    from pathlib import Path

    from pipeline.io.artifacts import read_json
    from pipeline.models.narmax import NarmaxRegressor
    from stages.narmax_demos import demonstrator

    fitted = inputs["narmax_colour_models"]
    demos = read_json(Path(inputs["narmax_demo_logs"]) / "demos.json")["demos"]
    settings = demos[fitted["demos"][0]]["settings"]
    bands, tol, v = fitted["bands"], fitted["tolerance"], fitted["v"]
    model = NarmaxRegressor.from_dict(fitted["model"])

    def sectors(omega_of):
        return lambda scan, radius: ColourSectorController(polynomial_policy(omega_of, v), scan,
                                                           bands, tol)

    def demo(scan, radius):
        turner = demonstrator("colour_turn", scan, radius, settings)
        return lambda readings: turner(readings[:, :scan.n_beams],
                                       readings[:, scan.n_beams:2 * scan.n_beams].astype(int))

    controllers = {"narmax": sectors(model.predict_array),
                   "published": sectors(published_omega(False)),
                   "published_mirrored": sectors(published_omega(True)),
                   "demonstrator": demo}
    return {"narmax_colour_closed_loop": {
        "n_runs": params.n_runs, "n_steps": params.n_steps, "dt": params.dt, "v": v,
        "rooms": ROOMS, "results": {name: run_colour(name, make, params)
                                    for name, make in controllers.items()}}}


def run(inputs: dict, params: Params) -> dict:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):  # small matrices, 2 shared cores: BLAS threads only spin
        return _run(inputs, params)


STAGE = Stage(
    name="narmax_colour_loop",
    run=run,
    inputs=("narmax_colour_models", "narmax_demo_logs"),
    outputs=("narmax_colour_closed_loop",),
    params_type=Params,
    description="E4 colour turning in the closed loop: fitted and published polynomials",
)
