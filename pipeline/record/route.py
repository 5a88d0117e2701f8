"""Planned path and avoidance: how far the robot is from a scenario's route, and where it left
the route and rejoined it (the monitoring study's "deviations when the robot avoided
something"). The route is closed (laps), as the closed-loop gates read it.
"""

from __future__ import annotations

import numpy as np


def route_distance(xy: np.ndarray, route: np.ndarray, closed: bool = True) -> np.ndarray:
    """(T,) distance of each position to the route polyline (waypoints (R, 2))."""
    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    r = np.asarray(route, dtype=np.float64).reshape(-1, 2)
    a, b = (r, np.roll(r, -1, axis=0)) if closed else (r[:-1], r[1:])
    e = b - a  # (S, 2)
    length2 = np.maximum((e * e).sum(axis=1), 1e-18)
    u = np.clip(((p[:, None, :] - a[None]) * e[None]).sum(axis=2) / length2, 0.0, 1.0)
    nearest = a[None] + u[..., None] * e[None]
    return np.sqrt(((p[:, None, :] - nearest) ** 2).sum(axis=2)).min(axis=1)


def excursions(distance: np.ndarray, tolerance: float) -> list[tuple[int, str]]:
    """(index, "left" | "rejoined") where the distance crosses ``tolerance``: left at the first
    step beyond it, rejoined at the first step back within it."""
    off = np.asarray(distance) > tolerance
    change = np.flatnonzero(off[1:] != off[:-1]) + 1
    events = [(0, "left")] if len(off) and off[0] else []
    events += [(int(k), "left" if off[k] else "rejoined") for k in change]
    return events
