"""Laser coarse coding: the field of view cut into a few angular sectors, one number per sector.

Why: a behaviour model that sees 500+ correlated beams needs far more data than one that sees
"how near is the nearest thing in each of 11 directions". The classic setting for a 240° scanner
is 11 sectors of about 22°, each summarised by the mean of its readings after clipping them at
1.5 m, so that only nearby objects count; that is the default here.

Conventions (shared with :mod:`pipeline.features.danger`, which imports them from here):

* Angles. Beam ``i`` is at ``angle_min + i * angle_increment`` in the scanner frame (radians,
  0 = the scanner's forward axis, positive = anticlockwise = to the LEFT, as in ROS). A scanner
  mounted with a yaw offset ``yaw_offset`` (robot frame = scanner frame + yaw_offset) sees beam
  ``i`` at robot-frame angle ``angle_min + i * angle_increment + yaw_offset``. Robot-frame angles
  are wrapped to (-π, π], so "the front 180°" is [-90°, +90°] whether a 360° scanner reports
  0..2π or -π..π, and whatever the sign of the increment.
* Laser position. A scanner mounted away from the robot's centre (``laser_xy``, metres, robot
  frame: x forward, y left; from the log's ``/tf_static``, see the scan table's ``laser_x`` /
  ``laser_y``) sees a reading r of beam angle a (robot frame) at the point
  ``laser_xy + r (cos a, sin a)``; its distance from the robot's centre and its bearing from
  there are what the sectors (and danger parts) use (:func:`robot_frame_readings`), so a sector
  is "how near is the nearest thing in this direction from the robot", whatever the mounting.
  With ``laser_xy = (0, 0)`` (the default) readings and beam angles are used as they are. A
  no-return reading keeps its beam's angle.
* Readings, after ROS REP 117 (:func:`rep117_distances`):
  ``+inf`` = no return (nothing within range_max); ``-inf`` = too close to measure (nearer than
  range_min) and is taken as an obstacle at distance :data:`TOO_CLOSE_DISTANCE` = 0.0, the most
  dangerous reading there is (range_min would only be an upper bound on the true distance);
  ``NaN`` = invalid, ignored; finite readings outside [range_min, range_max] are invalid and, by
  default, ignored. A reading of exactly 0.0 is always invalid: real drivers write 0.0 for "no
  reading", and some publish range_min = 0, which would otherwise make it an obstacle at 0 m.
* Sectors. The field of view [-fov/2, +fov/2] (robot frame, centred on the heading) is split into
  ``n_sectors`` equal half-open sectors ``[lo, hi)`` (the last one closed), numbered from the
  RIGHT (most negative angle) to the LEFT: column 0 is the rightmost sector, column n-1 the
  leftmost. With fov = 360° column 0 starts directly behind the robot and turns via the right.
* Coverage. A sector the scanner does not cover (no beam strictly inside it, e.g. a 240° fov
  asked of a 180° scanner) would otherwise read "nothing near" for ever. Its column is all NaN and
  an :class:`UncoveredWarning` names it (``uncovered="raise"`` makes it a ValueError instead). A
  sector covered only in part is summarised over the beams it has.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Literal

import numpy as np

#: Distance given to a -inf ("too close") reading: an obstacle touching the scanner.
TOO_CLOSE_DISTANCE = 0.0
#: Angular tolerance (rad). Scan angles travel as float32, so -π/2 arrives as -1.57079637.
ANGLE_TOL = 1e-6

Reduce = Literal["mean", "min"]
NoReturn = Literal["clip", "ignore"]
Invalid = Literal["ignore", "no_return", "raise"]
Uncovered = Literal["warn", "raise"]


class UncoveredWarning(UserWarning):
    """Part of the requested field of view has no beam in it; its output is NaN or 'not seen'."""


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Wrap angles (rad) to (-π, π]."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=np.float64), 2.0 * np.pi)


def beam_angles(
    n_beams: int, angle_min: float, angle_increment: float, yaw_offset: float = 0.0
) -> np.ndarray:
    """Robot-frame angle (rad, wrapped to (-π, π]) of each of ``n_beams`` beams."""
    if int(n_beams) != n_beams or n_beams < 1:
        raise ValueError(f"n_beams must be a positive integer, got {n_beams!r}")
    if not (math.isfinite(angle_increment) and angle_increment != 0.0):
        raise ValueError(f"angle_increment must be finite and non-zero, got {angle_increment!r}")
    if not (math.isfinite(angle_min) and math.isfinite(yaw_offset)):
        raise ValueError("angle_min and yaw_offset must be finite")
    i = np.arange(int(n_beams), dtype=np.float64)
    return wrap_angle(float(angle_min) + i * float(angle_increment) + float(yaw_offset))


def scanner_span(
    n_beams: int, angle_min: float, angle_increment: float, yaw_offset: float = 0.0
) -> str:
    """The scanner's beams as a robot-frame range in degrees (unwrapped), for error messages."""
    a0 = math.degrees(angle_min + yaw_offset)
    a1 = math.degrees(angle_min + (n_beams - 1) * angle_increment + yaw_offset)
    lo, hi = sorted((a0, a1))
    yaw = f" (yaw offset {math.degrees(yaw_offset):+.1f}° included)" if yaw_offset else ""
    return f"{lo:.1f}°..{hi:.1f}° over {n_beams} beams{yaw}"


def as_scans(ranges: np.ndarray) -> np.ndarray:
    """``ranges`` as a 2-D (n_scans, n_beams) array; a single 1-D scan becomes one row."""
    R = np.asarray(ranges)
    if R.ndim == 1:
        R = R[np.newaxis, :]
    if R.ndim != 2 or R.shape[1] == 0:
        raise ValueError(f"ranges must have shape (n_scans, n_beams), got {R.shape}")
    if not np.issubdtype(R.dtype, np.floating):
        R = R.astype(np.float64)
    return R


def rep117_distances(
    ranges: np.ndarray, range_min: float, range_max: float, *, invalid: Invalid = "ignore"
) -> np.ndarray:
    """Readings as float64 distances: value, +inf (no return), 0.0 (too close) or NaN (ignore).

    ``invalid`` says what a finite reading outside [range_min, range_max] (or exactly 0.0)
    becomes: "ignore" -> NaN, "no_return" -> +inf (nothing seen), "raise" -> ValueError.
    """
    if not (0.0 <= range_min < range_max):
        raise ValueError(f"need 0 <= range_min < range_max, got {range_min}, {range_max}")
    raw = as_scans(ranges)
    # Compare in the readings' precision: float32(0.02) < 0.02, so a scanner reporting exactly its
    # float32 range_min would otherwise lose that reading.
    lo, hi = (float(raw.dtype.type(x)) for x in (range_min, range_max))
    r = raw.astype(np.float64)
    bad = np.isfinite(r) & ((r < lo) | (r > hi) | (r == 0.0))
    D = r.copy()
    D[np.isneginf(r)] = TOO_CLOSE_DISTANCE
    if bad.any():
        if invalid == "ignore":
            D[bad] = np.nan
        elif invalid == "no_return":
            D[bad] = np.inf
        elif invalid == "raise":
            raise ValueError(
                f"{int(bad.sum())} finite readings lie outside [{range_min}, {range_max}] or are 0"
            )
        else:
            raise ValueError(f"invalid must be 'ignore', 'no_return' or 'raise', got {invalid!r}")
    return D


def robot_frame_readings(
    D: np.ndarray, angles: np.ndarray, laser_xy: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """(distance from the robot's centre, bearing) of every reading, both (n_scans, n_beams).

    ``D``: REP 117 distances (:func:`rep117_distances`), ``angles``: robot-frame beam angles;
    +inf and NaN readings keep their value and their beam's angle.
    """
    lx, ly = (float(v) for v in laser_xy)
    if not (math.isfinite(lx) and math.isfinite(ly)):
        raise ValueError(f"laser_xy must be finite, got {laser_xy!r}")
    A = np.broadcast_to(np.asarray(angles, dtype=np.float64), D.shape)
    finite = np.isfinite(D)
    r = np.where(finite, D, 0.0)
    px, py = lx + r * np.cos(A), ly + r * np.sin(A)
    return np.where(finite, np.hypot(px, py), D), np.where(finite, np.arctan2(py, px), A)


def sector_names(n_sectors: int) -> list[str]:
    """Column names, rightmost sector first: sector_00 (right) ... sector_{n-1} (left)."""
    if int(n_sectors) != n_sectors or n_sectors < 1:
        raise ValueError(f"n_sectors must be a positive integer, got {n_sectors!r}")
    width = max(2, len(str(int(n_sectors) - 1)))
    return [f"sector_{k:0{width}d}" for k in range(int(n_sectors))]


def sector_edges(n_sectors: int, fov_deg: float) -> np.ndarray:
    """The ``n_sectors + 1`` sector edges (rad, robot frame), right to left."""
    half = math.radians(fov_deg) / 2.0
    return np.linspace(-half, half, int(n_sectors) + 1)


def sector_index(angles: np.ndarray, n_sectors: int, fov_deg: float) -> np.ndarray:
    """Sector (0 = rightmost) of each robot-frame angle, or -1 outside the field of view."""
    half = math.radians(fov_deg) / 2.0
    width = 2.0 * half / n_sectors
    a = np.asarray(angles, dtype=np.float64)
    idx = np.clip(np.floor((a + half + ANGLE_TOL) / width), 0, n_sectors - 1).astype(np.intp)
    inside = (a >= -half - ANGLE_TOL) & (a <= half + ANGLE_TOL)
    return np.where(inside, idx, -1)


def covered_sectors(angles: np.ndarray, n_sectors: int, fov_deg: float) -> np.ndarray:
    """True for each sector with at least one beam strictly inside it (not only on an edge)."""
    edges = sector_edges(n_sectors, fov_deg)
    a = np.asarray(angles, dtype=np.float64)[:, np.newaxis]
    inside = (a > edges[:-1] + ANGLE_TOL) & (a < edges[1:] - ANGLE_TOL)
    return inside.any(axis=0)


@dataclass(frozen=True)
class SectorCoder:
    """Settings of the laser coarse coding; ``transform`` applies them (see the module doc)."""

    n_sectors: int = 11
    fov_deg: float = 240.0
    reduce: Reduce = "mean"
    clip: float = 1.5
    no_return: NoReturn = "clip"
    invalid: Invalid = "ignore"
    uncovered: Uncovered = "warn"

    def __post_init__(self) -> None:
        sector_names(self.n_sectors)  # validates n_sectors
        if not (0.0 < self.fov_deg <= 360.0):
            raise ValueError(f"fov_deg must be in (0, 360], got {self.fov_deg}")
        if self.reduce not in ("mean", "min"):
            raise ValueError(f"reduce must be 'mean' or 'min', got {self.reduce!r}")
        if not (math.isfinite(self.clip) and self.clip > 0.0):
            raise ValueError(f"clip must be a finite distance > 0, got {self.clip}")
        if self.no_return not in ("clip", "ignore"):
            raise ValueError(f"no_return must be 'clip' or 'ignore', got {self.no_return!r}")
        if self.invalid not in ("ignore", "no_return", "raise"):
            raise ValueError(f"invalid must be 'ignore', 'no_return' or 'raise': {self.invalid!r}")
        if self.uncovered not in ("warn", "raise"):
            raise ValueError(f"uncovered must be 'warn' or 'raise', got {self.uncovered!r}")

    @property
    def names(self) -> list[str]:
        return sector_names(self.n_sectors)

    def transform(
        self,
        ranges: np.ndarray,
        angle_min: float,
        angle_increment: float,
        range_min: float,
        range_max: float,
        yaw_offset: float = 0.0,
        laser_xy: tuple[float, float] = (0.0, 0.0),
    ) -> np.ndarray:
        """(n_scans, n_sectors) float64 sector values; NaN columns for uncovered sectors.
        ``yaw_offset`` and ``laser_xy``: the scanner's pose in the robot frame."""
        R = as_scans(ranges)
        n_scans, n_beams = R.shape
        n = self.n_sectors
        angles = beam_angles(n_beams, angle_min, angle_increment, yaw_offset)
        D = rep117_distances(R, range_min, range_max, invalid=self.invalid)
        covered = covered_sectors(angles, n, self.fov_deg)
        if not covered.all():
            self._report_uncovered(covered, n_beams, angle_min, angle_increment, yaw_offset)

        V = np.minimum(D, self.clip)  # +inf (no return) -> clip; NaN stays NaN
        if self.no_return == "ignore":
            V[np.isposinf(D)] = np.nan
        valid = ~np.isnan(V)
        if tuple(laser_xy) != (0.0, 0.0):
            return self._reduce_per_reading(D, angles, laser_xy, covered)
        sector = sector_index(angles, n, self.fov_deg)
        member = (sector[:, np.newaxis] == np.arange(n)) & covered  # (n_beams, n_sectors)

        if self.reduce == "mean":
            M = member.astype(np.float64)
            sums = np.where(valid, V, 0.0) @ M
            counts = valid.astype(np.float64) @ M
            out = np.full((n_scans, n), self.clip)
            np.divide(sums, counts, out=out, where=counts > 0)
        else:
            filled = np.where(valid, V, self.clip)  # every kept value is <= clip
            out = np.full((n_scans, n), self.clip)
            for k in np.flatnonzero(member.any(axis=0)):
                out[:, k] = filled[:, member[:, k]].min(axis=1)
        out[:, ~covered] = np.nan
        return out

    def _reduce_per_reading(
        self, D: np.ndarray, angles: np.ndarray, laser_xy: tuple[float, float],
        covered: np.ndarray,
    ) -> np.ndarray:
        """As ``transform``, for a scanner off the robot's centre: a reading's sector depends
        on its distance too, so readings are grouped one by one (``np.bincount``)."""
        n_scans, n = D.shape[0], self.n_sectors
        dist, bearing = robot_frame_readings(D, angles, laser_xy)
        V = np.minimum(dist, self.clip)
        if self.no_return == "ignore":
            V[np.isposinf(dist)] = np.nan
        sector = sector_index(bearing, n, self.fov_deg)
        keep = (sector >= 0) & ~np.isnan(V) & covered[np.maximum(sector, 0)]
        cell = (np.arange(n_scans)[:, np.newaxis] * n + sector)[keep]
        size = n_scans * n
        if self.reduce == "mean":
            sums = np.bincount(cell, weights=V[keep], minlength=size).reshape(n_scans, n)
            counts = np.bincount(cell, minlength=size).reshape(n_scans, n)
            out = np.full((n_scans, n), self.clip)
            np.divide(sums, counts, out=out, where=counts > 0)
        else:
            flat = np.full(size, self.clip)
            np.minimum.at(flat, cell, V[keep])
            out = flat.reshape(n_scans, n)
        out[:, ~covered] = np.nan
        return out

    def _report_uncovered(
        self,
        covered: np.ndarray,
        n_beams: int,
        angle_min: float,
        angle_increment: float,
        yaw_offset: float,
    ) -> None:
        edges = np.degrees(sector_edges(self.n_sectors, self.fov_deg))
        which = ", ".join(
            f"{self.names[k]} ({edges[k]:.1f}°..{edges[k + 1]:.1f}°)"
            for k in np.flatnonzero(~covered)
        )
        msg = (
            f"{self.fov_deg:g}° field of view in {self.n_sectors} sectors: {which} not covered "
            f"by the scanner, whose beams span "
            f"{scanner_span(n_beams, angle_min, angle_increment, yaw_offset)}"
        )
        if self.uncovered == "raise":
            raise ValueError(msg)
        warnings.warn(msg + "; their columns are NaN", UncoveredWarning, stacklevel=4)


def sector_features(
    ranges: np.ndarray,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    *,
    n_sectors: int = 11,
    fov_deg: float = 240.0,
    reduce: Reduce = "mean",
    clip: float = 1.5,
    yaw_offset: float = 0.0,
    laser_xy: tuple[float, float] = (0.0, 0.0),
    no_return: NoReturn = "clip",
    invalid: Invalid = "ignore",
    uncovered: Uncovered = "warn",
) -> np.ndarray:
    """Coarse-code laser scans into (n_scans, n_sectors) values, rightmost sector first.

    Each sector's readings are clipped at ``clip`` metres, then reduced with ``reduce`` ("mean"
    or "min"). +inf counts as ``clip`` (``no_return="clip"``) or is left out ("ignore"); -inf
    counts as 0.0; NaN and out-of-range readings are left out (see ``invalid``). A scan with no
    reading left in a sector gets ``clip`` there (nothing near). Uncovered sectors: NaN + warning
    (or ValueError with ``uncovered="raise"``). Names: :func:`sector_names`.
    """
    coder = SectorCoder(n_sectors, fov_deg, reduce, clip, no_return, invalid, uncovered)
    return coder.transform(ranges, angle_min, angle_increment, range_min, range_max, yaw_offset,
                           laser_xy)


__all__ = [
    "ANGLE_TOL",
    "TOO_CLOSE_DISTANCE",
    "SectorCoder",
    "UncoveredWarning",
    "as_scans",
    "beam_angles",
    "covered_sectors",
    "rep117_distances",
    "robot_frame_readings",
    "scanner_span",
    "sector_edges",
    "sector_features",
    "sector_index",
    "sector_names",
    "wrap_angle",
]
