"""The colour-turning demonstrator of the NARMAX study's Exp. 4: red boxes -> turn right,
green boxes -> turn left, and never touch a wall.

The colour is that of the nearest red or green return in the whole scan, held while no
coloured return is in view (the robot remembers what it is going round). The turning sense
s = +1 (green, left) or -1 (red, right) then applies to everything, walls included: at a free
path ahead the robot drives on a wide arc (``omega_min``), and as the path closes it slows and
turns harder, down to turning on the spot (``stop_distance``) — a round robot turning in place
cannot hit anything. Before any colour is seen it turns towards the freer side.

The free path ahead is measured against the body, not along one ray: a return at angle a and
range d blocks the path when it lies in the corridor the body sweeps (|d sin a| < radius +
``margin``, ahead of the robot); the path is free up to the nearest such d cos a.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pipeline.sim.geometry import COLOUR_IDS

GREEN, RED = 1, 2  # the study's colour index c


@dataclass
class ColourAvoider:
    angles: tuple[float, ...]
    radius: float
    v_max: float = 0.2
    omega_min: float = 0.15
    omega_max: float = 1.0
    slow_distance: float = 1.2  # free path (m, from the centre) below which it slows
    stop_distance: float = 0.5  # ... and at which it turns on the spot
    margin: float = 0.08
    red: int = COLOUR_IDS["red"]
    green: int = COLOUR_IDS["green"]

    def __post_init__(self) -> None:
        self.angles = tuple(float(a) for a in np.ravel(self.angles))
        if not self.radius < self.stop_distance < self.slow_distance:
            raise ValueError(f"need radius {self.radius} < stop_distance {self.stop_distance} "
                             f"< slow_distance {self.slow_distance}")
        self.colour: np.ndarray | None = None  # c per robot (0 = none seen yet)

    def colour_index(self, ranges: np.ndarray, colours: np.ndarray) -> np.ndarray:
        """c per robot from this scan, the held one where nothing coloured is in view."""
        coloured = (colours == self.red) | (colours == self.green)
        d = np.where(coloured & np.isfinite(ranges), ranges, np.inf)
        nearest = np.argmin(d, axis=1)
        hit = colours[np.arange(len(d)), nearest]
        now = np.where(np.isfinite(d.min(axis=1)), np.where(hit == self.red, RED, GREEN), 0)
        held = np.zeros(len(d), np.int64) if self.colour is None else self.colour
        self.colour = np.where(now > 0, now, held)
        return self.colour

    def free_path(self, ranges: np.ndarray) -> np.ndarray:
        a = np.asarray(self.angles)
        d = np.where(np.isfinite(ranges), ranges, 1e6)  # (finite: inf · sin 0 would be NaN)
        ahead, side = d * np.cos(a), np.abs(d * np.sin(a))
        blocking = (ahead > 0) & (side < self.radius + self.margin)
        return np.where(blocking & (d < 1e6), ahead, np.inf).min(axis=1)

    def freer_side(self, ranges: np.ndarray) -> np.ndarray:
        a = np.asarray(self.angles)
        d = np.minimum(np.where(np.isfinite(ranges), ranges, 4.0), 4.0)
        left = d[:, (a > 0) & (a <= math.pi / 2)].mean(axis=1)
        right = d[:, (a < 0) & (a >= -math.pi / 2)].mean(axis=1)
        return np.where(left >= right, 1.0, -1.0)

    def __call__(self, ranges: Any, colours: Any) -> np.ndarray:
        r = np.array(ranges, dtype=np.float64)
        r[np.isnan(r)] = np.inf
        r[np.isneginf(r)] = 0.0
        c = np.asarray(colours)
        if c.shape != r.shape:
            raise ValueError(f"colours shape {c.shape} differs from ranges shape {r.shape}")
        colour = self.colour_index(r, c)
        sense = np.where(colour == GREEN, 1.0, np.where(colour == RED, -1.0,
                                                        self.freer_side(r)))
        danger = np.clip((self.slow_distance - self.free_path(r))
                         / (self.slow_distance - self.stop_distance), 0.0, 1.0)
        omega = sense * (self.omega_min + (self.omega_max - self.omega_min) * danger)
        return np.column_stack([self.v_max * (1.0 - danger), omega])
