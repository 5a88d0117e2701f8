"""Inputs of the bootstrapped NARMAX controllers (the study's Exp. 5), from one laser scan with
intensities: the target flag d, the obstacle flag o, the colour index c and the seeking turn
rate ω_w. The polynomial's other inputs are the already-learned sub-controllers (ω_o of Exp. 3,
ω_t of Exp. 4) evaluated on the same scan.

* d = 1 when a return of the target's intensity (the blue pillar) lies within
  ``reach_distance`` ahead (±``front_half_angle``): the target is reached.
* o = 1 when the free path ahead is shorter than ``obstacle_distance``: the nearest return
  in the corridor the body sweeps (|r sin a| < ``corridor_half_width``) at r cos a. (The
  front sectors' means miss a box corner the body would clip when heading past it.)
* c = the study's colour index (1 green, 2 red) of the nearest return within
  ``colour_distance`` ahead, 0 for anything else (walls, the target, nothing).
* ω_w seeks the target: ``seek_gain`` × the bearing of its nearest return when in view
  (with ``seek_objects``, else of the nearest object ahead: a return of neither the walls'
  nor no intensity, within ±``seek_half_angle``), clipped to ±``omega_max``; 0 with nothing
  to seek.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pipeline.features.narmax_inputs import COLOUR_INDEX, colour_index

FLAGS = ("d", "o", "c")  # and "target_seen": any return of the target's intensity


@dataclass(frozen=True)
class BootstrapInputs:
    intensities: dict[str, float] = field(default_factory=lambda: {
        "green": 300.0, "red": 700.0, "target": 400.0, "wall": 900.0})
    tolerance: float = 25.0
    reach_distance: float = 0.75
    obstacle_distance: float = 0.7
    corridor_half_width: float = 0.4  # the body's radius (SCITOS 0.29 m) and a margin
    colour_distance: float = 1.0
    front_half_angle: float = math.radians(60.0)
    seek_half_angle: float = math.radians(45.0)
    seek_gain: float = 1.0
    omega_max: float = 0.6
    # Seek the nearest object ahead when the target is out of view (the study's ω_w)? Off:
    # it drives into the boxes that hide the target, then chatters between avoiding and
    # seeking them (4 of 20 closed-loop starts stuck at the red box, the demonstrator too).
    seek_objects: bool = False

    def __post_init__(self) -> None:
        missing = {"green", "red", "target", "wall"} - set(self.intensities)
        if missing:
            raise ValueError(f"intensities lack {sorted(missing)} (have "
                             f"{sorted(self.intensities)})")

    def _near(self, inten: np.ndarray, name: str) -> np.ndarray:
        return np.abs(inten - self.intensities[name]) <= self.tolerance

    def flags(self, ranges: np.ndarray, intensities: np.ndarray, angles: np.ndarray,
              U: np.ndarray) -> dict[str, np.ndarray]:
        """d, o, c (int arrays) and omega_w (float) per scan."""
        r = np.where(np.isfinite(ranges), ranges, np.inf)
        inten = np.asarray(intensities, dtype=np.float64)
        a = (np.asarray(angles) + math.pi) % (2 * math.pi) - math.pi
        front = np.abs(a) <= self.front_half_angle
        target = self._near(inten, "target") & np.isfinite(r)
        d = (target & front & (r <= self.reach_distance)).any(axis=1)
        finite = np.where(np.isfinite(r), r, 1e6)  # (inf · sin 0 would be NaN)
        ahead, side = finite * np.cos(a), np.abs(finite * np.sin(a))
        blocking = (ahead > 0) & (side < self.corridor_half_width) & np.isfinite(r)
        o = np.where(blocking, ahead, np.inf).min(axis=1) < self.obstacle_distance
        near = np.where(front & (r <= self.colour_distance), r, np.inf)
        bands = {k: self.intensities[k] for k in COLOUR_INDEX}
        c = colour_index(near, np.where(np.isfinite(near), inten, 0.0), bands, self.tolerance)
        masks = [target]
        if self.seek_objects:
            masks.insert(0, ~self._near(inten, "wall") & (inten > 0) & np.isfinite(r)
                         & (np.abs(a) <= self.seek_half_angle))
        bearing = np.zeros(len(r))
        for mask in masks:  # the target, where in view, overrides
            dist = np.where(mask, r, np.inf)
            k = np.argmin(dist, axis=1)
            seen = np.isfinite(dist.min(axis=1))
            bearing = np.where(seen, a[k], bearing)
        omega_w = np.clip(self.seek_gain * bearing, -self.omega_max, self.omega_max)
        return {"d": d.astype(np.int64), "o": o.astype(np.int64), "c": c,
                "omega_w": omega_w, "target_seen": target.any(axis=1).astype(np.int64)}


def removed_flag(d: np.ndarray, target_seen: np.ndarray, groups: np.ndarray | None = None
                 ) -> np.ndarray:
    """The study's Exp. 6 state flag s per scan: 1 from the first scan, after the target was
    reached (d = 1), in which the target is nowhere in view (it has been taken away), to the
    end of the run; 0 before. Within each run of ``groups``."""
    d, seen = np.asarray(d, bool), np.asarray(target_seen, bool)
    g = np.zeros(len(d), np.int64) if groups is None else np.asarray(groups)
    out = np.zeros(len(d), np.int64)
    for run in np.unique(g):
        rows = np.flatnonzero(g == run)
        reached = np.maximum.accumulate(d[rows])
        out[rows] = np.maximum.accumulate(reached & ~seen[rows])
    return out
