"""Does each Bayesian-map behaviour do what its name says? Measured on a closed-loop run's true
poses (never on what the robot believed).

* ball pushing: the ball kept in front — within ±45° of the heading and at most ``BALL_GAP`` m
  from the body — for a fraction of the run; the distance the ball was pushed;
* wall following (left/right): from the first time a wall is in the goal band, the fraction of
  steps with the nearest wall on the goal side (bearing 30°..150° on that side) at a centre
  distance in ``WALL_BAND`` (around Prox 1, 35 cm);
* avoidance: no step in contact.
A run succeeds when its fraction reaches ``SUCCESS_FRACTION`` (and for avoidance, no contact).
"""

from __future__ import annotations

import math

import numpy as np

from pipeline.sim.koala import RADIUS
from pipeline.sim.koala_runs import RunLog, touching

BALL_GAP = 0.12
WALL_BAND = (0.25, 0.45)
SUCCESS_FRACTION = 0.7


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.arctan2(np.sin(a), np.cos(a))


def ball_in_front(log: RunLog, ball_radius: float) -> np.ndarray:
    rel = log.ball - log.poses[:, :2]
    bearing = _wrap(np.arctan2(rel[:, 1], rel[:, 0]) - log.poses[:, 2])
    gap = np.hypot(rel[:, 0], rel[:, 1]) - RADIUS - ball_radius
    return (np.abs(bearing) <= math.radians(45.0)) & (gap <= BALL_GAP)


def wall_on_side(log: RunLog, side: str) -> np.ndarray:
    sign = 1.0 if side == "left" else -1.0
    b = sign * log.bearing
    return ((b >= math.radians(30.0)) & (b <= math.radians(150.0))
            & (log.distance >= WALL_BAND[0]) & (log.distance <= WALL_BAND[1]))


def measure(behaviour: str, log: RunLog, ball_radius: float = 0.0) -> dict:
    """Numbers of one run: ``fraction`` (the behaviour's own measure), ``success``, contacts."""
    contact = touching(log)
    if behaviour == "ball_pushing":  # touching the ball is the point: count blocked steps
        contact = log.contact
    out: dict = {"n_steps": len(log.actions), "contact_steps": int(contact.sum()),
                 "distance_m": float(np.sum(np.hypot(*np.diff(log.poses[:, :2], axis=0).T)))}
    if behaviour == "ball_pushing":
        ok = ball_in_front(log, ball_radius)
        out["fraction"] = float(ok.mean())
        out["ball_pushed_m"] = float(np.hypot(*(log.ball[-1] - log.ball[0])))
        out["success"] = out["fraction"] >= SUCCESS_FRACTION
    elif behaviour in ("wall_left", "wall_right"):
        ok = wall_on_side(log, behaviour.split("_")[1])
        first = int(np.argmax(ok)) if ok.any() else len(ok)
        out["fraction"] = float(ok[first:].mean()) if first < len(ok) else 0.0
        out["steps_to_wall"] = first
        out["success"] = out["fraction"] >= SUCCESS_FRACTION
    elif behaviour == "avoidance":
        out["fraction"] = float(1.0 - contact.mean())
        out["success"] = out["contact_steps"] == 0
    else:
        raise ValueError(f"unknown behaviour {behaviour!r}")
    return out


def summarise(runs: list[dict]) -> dict:
    """Over runs: success count and rate, mean and min of the fraction, total contact steps."""
    f = np.array([r["fraction"] for r in runs])
    acquired = [r for r in runs if r.get("steps_to_wall", 0) < r.get("n_steps", 1)]
    extra = {} if "steps_to_wall" not in runs[0] else {
        "acquired_wall": len(acquired),
        "fraction_mean_once_acquired": float(np.mean([r["fraction"] for r in acquired]))
        if acquired else 0.0}
    return {**extra, "n_runs": len(runs), "successes": int(sum(r["success"] for r in runs)),
            "success_rate": float(np.mean([r["success"] for r in runs])),
            "fraction_mean": float(f.mean()), "fraction_min": float(f.min()),
            "contact_steps": int(sum(r["contact_steps"] for r in runs)),
            "runs_with_contact": int(sum(r["contact_steps"] > 0 for r in runs))}
