"""Laser return intensities by surface colour, as a real scanner reports them.

A Hokuyo (and most 2-D lidars) reports a return's strength beside its range; surfaces of
different paint return different strengths, which is how the colour-turning experiment's
robot can tell red boxes from green ones with nothing but its laser. The simulator knows the
colour id of every beam's hit (``BatchSim.colours``); this module turns ids into intensities
with one fixed reflectance per colour, independent of range (as a scanner with its range
compensation on reports it), and 0 for no return. The learner reads colours back from
intensity bands stated in params.toml (``pipeline.features.narmax_inputs.colour_index``).
"""

from __future__ import annotations

import numpy as np

from pipeline.sim.geometry import COLOURS, NO_HIT

#: Intensity (scanner units) of a return from each colour; far enough apart to tell any two
#: apart with a tolerance of 25 units.
INTENSITY: dict[str, float] = {
    "grey": 500.0, "white": 900.0, "black": 60.0, "red": 700.0, "green": 300.0,
    "blue": 400.0, "yellow": 800.0, "brown": 200.0, "orange": 600.0, "purple": 120.0,
}
_BY_ID = np.array([INTENSITY[name] for name in COLOURS])


def laser_intensities(colours: np.ndarray) -> np.ndarray:
    """(…, n_beams) colour ids (``NO_HIT`` = no return) -> float32 intensities (0: none)."""
    ids = np.asarray(colours, dtype=np.int64)
    bad = (ids != NO_HIT) & ((ids < 0) | (ids >= len(COLOURS)))
    if bad.any():
        raise ValueError(f"unknown colour id {int(ids[bad][0])} (known 0..{len(COLOURS) - 1}, "
                         f"{NO_HIT} = no hit)")
    out = np.where(ids == NO_HIT, 0.0, _BY_ID[np.clip(ids, 0, len(COLOURS) - 1)])
    return out.astype(np.float32)
