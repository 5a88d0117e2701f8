"""Closed-loop metrics of simulated runs, from plain arrays: did the behaviour work?

A controller that predicts the demonstrator's labels well can still crash or circle on the spot;
only driving it tells. ``run_metrics`` scores one run (collisions, laps, distance, how well it
kept to the wall, the evolutionary-robotics obstacle-avoidance fitness); ``summarise_runs``
turns many runs (seeds, start poses) into a success rate with a Wilson interval and medians and
quartiles, since a handful of runs gives skewed, heavy-tailed metrics.

Time convention: sample k holds over [t_k, t_{k+1}) (zero-order hold), so durations sum the
T - 1 intervals by the state at their start; per-step means are over all T samples.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from statistics import NormalDist
from typing import Any

import numpy as np

#: Metrics left out of the quartile summary (success is summarised as a rate).
_NOT_SUMMARISED = {"success"}


def _array(name: str, value: Any, shape: tuple[int | None, ...], dtype: Any = np.float64
           ) -> np.ndarray:
    array = np.asarray(value, dtype=dtype)
    if array.ndim != len(shape) or any(s is not None and s != a
                                       for s, a in zip(shape, array.shape, strict=True)):
        want = "x".join("n" if s is None else str(s) for s in shape)
        raise ValueError(f"{name} must have shape ({want}), got {array.shape}")
    return array


def contact_events(contact: np.ndarray) -> int:
    """Number of free -> contact transitions; a run starting in contact counts one (the robot
    is taken as free before t_0)."""
    c = np.asarray(contact, dtype=bool)
    return int(np.count_nonzero(c[1:] & ~c[:-1]) + (1 if len(c) and c[0] else 0))


def winding_laps(xy: np.ndarray, centre: Sequence[float], clockwise: bool = True) -> float:
    """Turns round ``centre`` by the unwrapped bearing, CLOCKWISE POSITIVE by default (the UCI
    robot and ``UciWallFollower`` go clockwise, wall on the left; ``clockwise=False`` for
    right-wall following, anticlockwise round a room). Needs consecutive samples less than
    half a turn apart as seen from the centre."""
    rel = np.asarray(xy, dtype=np.float64) - np.asarray(centre, dtype=np.float64)
    if len(rel) < 2:
        return 0.0
    bearing = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    turns = (bearing[-1] - bearing[0]) / (2 * math.pi)  # anticlockwise positive
    return float(-turns if clockwise else turns)


def wheel_speeds_normalised(commands: np.ndarray, wheel_base: float, v_max: float
                            ) -> tuple[np.ndarray, np.ndarray]:
    """(b_l, b_r) in [0, 1]: wheel speeds v -+ omega * wheel_base / 2 mapped linearly from
    [-v_max, v_max] to [0, 1] (0.5 = wheel stopped) and clipped."""
    v, omega = commands[:, 0], commands[:, 1]
    half = 0.5 * wheel_base * omega

    def norm(w: np.ndarray) -> np.ndarray:
        return np.clip((w + v_max) / (2.0 * v_max), 0.0, 1.0)

    return norm(v - half), norm(v + half)


def avoidance_fitness(commands: np.ndarray, proximity: np.ndarray, wheel_base: float,
                      v_max: float) -> float:
    """Floreano & Mondada's obstacle-avoidance fitness, the mean over steps of
    (1 - p_max)(1 - sqrt|b_l - b_r|)(b_l + b_r) / 2: fast, straight, far from obstacles.
    p_max is the step's highest normalised proximity (for a range sensor 1 - d / range_max).
    With the [-v_max, v_max] -> [0, 1] wheel mapping, standing still in free space scores 0.5,
    full speed straight ahead 1, full reverse 0; spinning on the spot scores 0."""
    b_l, b_r = wheel_speeds_normalised(commands, wheel_base, v_max)
    p_max = np.clip(np.max(proximity, axis=1), 0.0, 1.0) if proximity.shape[1] else 0.0
    per_step = (1.0 - p_max) * (1.0 - np.sqrt(np.abs(b_l - b_r))) * (b_l + b_r) / 2.0
    return float(np.mean(per_step))


def run_metrics(t: Any, poses: Any, commands: Any, contact: Any, wall_distance: Any = None,
                proximity: Any = None, lap_centre: Sequence[float] | None = None, *,
                wheel_base: float = 0.16, v_max: float = 0.3,
                band: tuple[float, float] = (0.3, 0.7), min_laps: int = 3,
                max_collisions: int = 0, lap_direction: str = "clockwise") -> dict[str, Any]:
    """Metrics of one run of T steps (JSON-ready; None where an input was not given).

    t (T,) s, poses (T, 3) of (x, y, theta), commands (T, 2) of (v, omega), contact (T,) bool,
    wall_distance (T,) m (NaN: no wall seen; counts as outside the band), proximity (T, n) in
    [0, 1], lap_centre (x, y). ``laps`` is the winding number round lap_centre truncated towards
    0, positive in ``lap_direction`` ("clockwise", the default, for wall-on-the-left following:
    3.5 clockwise turns -> 3, 3.5 anticlockwise -> -3; "anticlockwise" for wall on the right).
    Wheel speeds for the fitness: v -+ omega wheel_base / 2, [-v_max, v_max] -> [0, 1]
    (see ``avoidance_fitness``). ``success``: at most ``max_collisions`` collision events and
    at least ``min_laps`` laps (lap_centre is then required; pass min_laps=0 for tasks without
    laps). ``mean_speed`` is distance over duration (the motion, not the commands).
    """
    t = _array("t", t, (None,))
    n = len(t)
    poses = _array("poses", poses, (n, 3))
    commands = _array("commands", commands, (n, 2))
    contact = _array("contact", contact, (n,), bool)
    if n == 0:
        raise ValueError("a run needs at least one step")
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        raise ValueError(f"t must increase strictly: t[{k}] = {t[k]}, t[{k + 1}] = {t[k + 1]}")
    if v_max <= 0 or wheel_base <= 0:
        raise ValueError(f"v_max ({v_max}) and wheel_base ({wheel_base}) must be > 0")
    if lap_direction not in ("clockwise", "anticlockwise"):
        raise ValueError(f"lap_direction must be 'clockwise' or 'anticlockwise', "
                         f"got {lap_direction!r}")
    if lap_centre is None and min_laps > 0:
        raise ValueError(f"success needs {min_laps} laps but no lap_centre was given "
                         "(pass min_laps=0 for a task without laps)")

    collisions = contact_events(contact)
    duration = float(t[-1] - t[0])
    distance = float(np.hypot(*np.diff(poses[:, :2], axis=0).T).sum())
    out: dict[str, Any] = {
        "n_steps": n,
        "duration_s": duration,
        "collisions": collisions,
        "contact_time_s": float(dt[contact[:-1]].sum()),
        "distance_m": distance,
        "mean_speed": distance / duration if duration > 0 else 0.0,
        "winding_laps": None, "laps": None,
        "wall_distance_mean": None, "wall_distance_std": None, "wall_in_band_fraction": None,
        "fitness": None,
    }
    laps_ok = True
    if lap_centre is not None:
        winding = winding_laps(poses[:, :2], lap_centre, lap_direction == "clockwise")
        out["winding_laps"] = winding
        out["laps"] = int(math.trunc(winding))
        laps_ok = out["laps"] >= min_laps
    if wall_distance is not None:
        wall = _array("wall_distance", wall_distance, (n,))
        seen = np.isfinite(wall)
        lo, hi = band
        out["wall_distance_mean"] = float(np.mean(wall[seen])) if seen.any() else None
        out["wall_distance_std"] = float(np.std(wall[seen])) if seen.any() else None
        out["wall_in_band_fraction"] = float(np.mean(seen & (wall >= lo) & (wall <= hi)))
    if proximity is not None:
        prox = _array("proximity", proximity, (n, None))
        out["fitness"] = avoidance_fitness(commands, prox, wheel_base, v_max)
    out["success"] = bool(collisions <= max_collisions and laps_ok)
    return out


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (two-sided, default 95 %)."""
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if n <= 0:
        raise ValueError(f"need n > 0 trials, got {n}")
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in 0..{n}, got {successes}")
    z = NormalDist().inv_cdf(0.5 + confidence / 2)
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def summarise_runs(runs: Sequence[dict[str, Any]], confidence: float = 0.95) -> dict[str, Any]:
    """Success rate with its Wilson interval (``success_ci``, at ``confidence``), and per
    numeric metric the median and quartiles (``q1``, ``q3``; linear interpolation) over the
    runs where it is a finite number (``n`` of them; None/NaN left out, text ignored)."""
    runs = list(runs)
    if not runs:
        raise ValueError("no runs to summarise")
    n_success = sum(bool(r["success"]) for r in runs)
    lo, hi = wilson_interval(n_success, len(runs), confidence)
    names = [k for k in dict.fromkeys(k for r in runs for k in r) if k not in _NOT_SUMMARISED]
    metrics: dict[str, dict[str, float | int | None]] = {}
    for name in names:
        values = [r.get(name) for r in runs]
        if not any(isinstance(v, int | float | np.number) for v in values):
            continue
        numbers = np.array([float(v) for v in values if isinstance(v, int | float | np.number)])
        numbers = numbers[np.isfinite(numbers)]
        if len(numbers):
            q1, median, q3 = np.percentile(numbers, [25, 50, 75])
            metrics[name] = {"median": float(median), "q1": float(q1), "q3": float(q3),
                             "n": len(numbers)}
        else:
            metrics[name] = {"median": None, "q1": None, "q3": None, "n": 0}
    return {"n_runs": len(runs), "n_success": n_success, "success_rate": n_success / len(runs),
            "success_ci": [lo, hi], "confidence": confidence, "metrics": metrics}
