"""Inputs of the published NARMAX controllers, from scans: u1..u11 (11 sector means over
240°, clipped at 1.5 m; u1 the rightmost sector) and the reduced wall-following inputs
û1 = min of the sectors, û2 = the rightmost sector."""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.features.laser_sectors import SectorCoder

SECTORS = [f"u{k}" for k in range(1, 12)]
WALL_INPUTS = ["uhat1", "uhat2"]


def sector_matrix(ranges: np.ndarray, angle_min: float, angle_increment: float,
                  range_min: float, range_max: float, fov_deg: float = 240.0,
                  n_sectors: int = 11, clip: float = 1.5) -> np.ndarray:
    """(n, n_sectors) sector means, rightmost first."""
    coder = SectorCoder(n_sectors=n_sectors, fov_deg=fov_deg, reduce="mean", clip=clip)
    return coder.transform(ranges, angle_min, angle_increment, range_min, range_max)


def sector_frame(scalars: pd.DataFrame, ranges: np.ndarray, fov_deg: float = 240.0
                 ) -> pd.DataFrame:
    """u1..u11 of a scan table (one geometry per table, as every ingested log has)."""
    first = scalars.iloc[0]
    U = sector_matrix(ranges, float(first["angle_min"]), float(first["angle_increment"]),
                      float(first["range_min"]), float(first["range_max"]), fov_deg)
    return pd.DataFrame(U, columns=SECTORS, index=scalars.index)


def wall_inputs(U: np.ndarray) -> np.ndarray:
    """(n, 2): û1 = min over the sectors, û2 = the rightmost sector."""
    U = np.asarray(U, dtype=np.float64)
    return np.column_stack([U.min(axis=1), U[:, 0]])


def input_matrix(U: np.ndarray, names: list[str]) -> np.ndarray:
    """(n, len(names)) columns by name from the sectors: u1..u11, uhat1, uhat2."""
    U = np.asarray(U, dtype=np.float64)
    columns = {"uhat1": lambda: U.min(axis=1), "uhat2": lambda: U[:, 0]}
    out = np.empty((len(U), len(names)))
    for k, name in enumerate(names):
        if name in SECTORS[:U.shape[1]]:
            out[:, k] = U[:, SECTORS.index(name)]
        elif name in columns:
            out[:, k] = columns[name]()
        else:
            raise ValueError(f"unknown controller input {name!r}: expected u1..u{U.shape[1]}, "
                             "uhat1 or uhat2")
    return out


#: The study's colour index c of the nearest obstacle (Exp. 4): 1 green, 2 red; 0 = none.
COLOUR_INDEX = {"green": 1, "red": 2}


def colour_index(ranges: np.ndarray, intensities: np.ndarray, bands: dict[str, float],
                 tolerance: float) -> np.ndarray:
    """(n,) c per scan: that of the nearest return whose intensity lies within ``tolerance``
    of a colour's intensity in ``bands`` ({"green": I_g, "red": I_r}); 0 when none does."""
    unknown = sorted(set(bands) - set(COLOUR_INDEX))
    if unknown:
        raise ValueError(f"colour bands {unknown}: only {sorted(COLOUR_INDEX)} have an index")
    r = np.asarray(ranges, dtype=np.float64)
    inten = np.asarray(intensities, dtype=np.float64)
    if r.shape != inten.shape:
        raise ValueError(f"intensities shape {inten.shape} differs from ranges {r.shape}")
    label = np.zeros(r.shape, np.int64)
    for name, level in bands.items():
        label[np.abs(inten - level) <= tolerance] = COLOUR_INDEX[name]
    d = np.where((label > 0) & np.isfinite(r), r, np.inf)
    nearest = np.argmin(d, axis=1)
    c = label[np.arange(len(r)), nearest]
    return np.where(np.isfinite(d.min(axis=1)), c, 0)


def hold_colour(c: np.ndarray, groups: np.ndarray | None = None) -> np.ndarray:
    """c carried forward over scans with no coloured return (0), within each run: the
    robot remembers the colour of what it is going round. Leading zeros stay 0."""
    c = np.asarray(c, dtype=np.int64)
    g = np.zeros(len(c), np.int64) if groups is None else np.asarray(groups)
    idx = np.where(c > 0, np.arange(len(c)), -1)
    start = np.r_[True, g[1:] != g[:-1]]
    # The last index with a colour so far, reset at every run start (a run's -1 marks).
    run_first = np.maximum.accumulate(np.where(start, np.arange(len(c)), 0))
    last = np.maximum.accumulate(np.where(idx >= 0, idx, -1))
    valid = last >= run_first
    return np.where(valid, c[np.maximum(last, 0)], 0)
