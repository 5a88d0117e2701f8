"""The demonstrator of the NARMAX study's Exp. 5: a route to a target (a blue pillar) past
red and green boxes, as a switch over three simple behaviours — what the person showing the
robot does, and what the bootstrapped polynomial has to find from the logs:

* target reached (d = 1): stop;
* an obstacle close (o = 1): if it is red or green (c > 0), turn by colour (the Exp. 4
  demonstrator, ``ColourAvoider``), else avoid towards the freer side (the Exp. 3
  demonstrator, ``FreerSideAvoider``);
* otherwise seek the target, or the nearest object ahead (ω_w);

at a constant ``v`` (the study's v_r = 0.1 − 0.1 d). The flags come from the scan's ranges
and intensities (the simulator's hit colours through ``laser_intensities``), computed by the
same function the learner uses on the logged scans (``features.narmax_bootstrap``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pipeline.features.laser_sectors import SectorCoder
from pipeline.features.narmax_bootstrap import BootstrapInputs
from pipeline.sim.colour_avoider import ColourAvoider
from pipeline.sim.controllers import FreerSideAvoider
from pipeline.sim.laser_intensity import laser_intensities


class TargetRouteDemonstrator:
    def __init__(self, scan: Any, radius: float, inputs: BootstrapInputs | None = None,
                 v: float = 0.1, colour: dict[str, float] | None = None,
                 avoid: dict[str, float] | None = None):
        self.scan, self.v = scan, v
        self.inputs = inputs or BootstrapInputs()
        self.angles = scan.angle_min + scan.angle_increment * np.arange(scan.n_beams)
        self.coder = SectorCoder(n_sectors=11, fov_deg=240.0, reduce="mean", clip=1.5)
        self.colour = ColourAvoider(angles=tuple(self.angles), radius=radius, **(colour or {}))
        self.avoid = FreerSideAvoider(angles=tuple(self.angles), range_max=scan.range_max,
                                      **{"stop_distance": radius + 0.15,
                                         "slow_distance": radius + 0.6, **(avoid or {})})

    def parts(self, ranges: np.ndarray, colours: np.ndarray) -> dict[str, np.ndarray]:
        """The flags, ω_w and the two sub-behaviours' ω for one scan per robot."""
        r = np.asarray(ranges, dtype=np.float64)
        U = self.coder.transform(r, self.scan.angle_min, self.scan.angle_increment,
                                 self.scan.range_min, self.scan.range_max)
        flags = self.inputs.flags(r, laser_intensities(colours), self.angles, U)
        return {**flags, "omega_o": self.avoid(r)[:, 1],
                "omega_t": self.colour(r, colours)[:, 1]}

    def __call__(self, ranges: Any, colours: Any) -> np.ndarray:
        p = self.parts(np.asarray(ranges), np.asarray(colours, dtype=np.int64))
        obstacle = np.where(p["c"] > 0, p["omega_t"], p["omega_o"])
        omega = np.where(p["d"] == 1, 0.0, np.where(p["o"] == 1, obstacle, p["omega_w"]))
        return np.column_stack([np.where(p["d"] == 1, 0.0, self.v), omega])
