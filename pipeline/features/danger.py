"""Five danger states of a laser scan, after a published design for a wayfinding robot (360° LDS).

Why: the danger state is the label a collision-aware behaviour is learned against, and a reference
for checking that a learned model reacts to what is near. States, least to most dangerous
(:data:`STATE_NAMES`): 0 not in view, 1 in view & safe, 2 avoidance needed, 3 dangerous,
4 terminal. Larger is more dangerous, so "the worse of two states" is ``max``.

The front 180° of the robot is split into a left and a right half and each half into an *inner*
part next to the heading (0..45° left, 0..-45° right) and an *outer* part (45..90°, -45..-90°).
Each part is classified by its nearest valid reading d (:func:`classify_nearest`):

==========  ========  =========  ===============  ======================  ===========
part        terminal  dangerous  avoidance needed in view, safe           not in view
inner       d ≤ 0.15  d ≤ 0.5    d ≤ 1.0          d < 3.5 (view limit)    otherwise
outer       d ≤ 0.05  d ≤ 0.1    d ≤ 0.2          d < 3.5                 otherwise
==========  ========  =========  ===============  ======================  ===========

All thresholds and angles are fields of :class:`DangerParams` (robots differ in size). A side's
state is the worse of its two parts, the scan's state the worse side. The published code set its
label inside a loop over the readings and so kept the state of the LAST reading, not the worst;
here every state is a max over the beams (the tests check a scan whose last beam is far).

Details:

* Part membership is closed with a 1e-6 rad tolerance: a beam exactly on 0°, ±45° or ±90° counts
  in both parts it borders (a beam dead ahead belongs to both sides), which can only make a state
  more dangerous, never less.
* Readings follow REP 117 via :func:`~pipeline.features.laser_sectors.rep117_distances`:
  +inf = nothing there (not in view); -inf = too close to measure, taken as d = 0.0, so the part
  is terminal whatever range_min is; NaN, 0.0 and finite readings outside [range_min, range_max]
  are ignored. A part with no valid reading has d = +inf (not in view).
* Thresholds are compared in the precision of the readings: a float32 reading of 0.15 is
  float32(0.15) = 0.150000006, and it is terminal for the inner part as a reading "exactly at the
  threshold" should be (≤ is inclusive).
* A part with no beam strictly inside it (e.g. the outer parts of a 90° scanner) raises
  :class:`UncoveredPartError` naming the part and the scanner's angular range, unless
  ``params.allow_uncovered``: then that part is "not in view", with an UncoveredWarning.

:func:`danger_features` gives what a classifier would learn the states from; it holds no state.
It does hold each part's nearest distance (clipped at the view limit), a legitimate sensor feature,
and the states are a deterministic function of those four numbers
(``classify_nearest(features["left_inner_nearest"], "inner")`` reproduces ``left_inner_state``),
so a classifier, e.g. a decision tree, can in principle be exact. A model scored on these features
is therefore scored on re-learning fixed thresholds, not on anything harder.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pandas as pd

from pipeline.features.laser_sectors import (
    ANGLE_TOL,
    UncoveredWarning,
    as_scans,
    beam_angles,
    rep117_distances,
    robot_frame_readings,
    scanner_span,
)

NOT_IN_VIEW, SAFE, AVOIDANCE_NEEDED, DANGEROUS, TERMINAL = range(5)
STATE_NAMES: dict[int, str] = {
    NOT_IN_VIEW: "not_in_view",
    SAFE: "in_view_safe",
    AVOIDANCE_NEEDED: "avoidance_needed",
    DANGEROUS: "dangerous",
    TERMINAL: "terminal",
}
#: The four parts, in column order.
PARTS: tuple[str, ...] = ("left_inner", "left_outer", "right_inner", "right_outer")


class UncoveredPartError(ValueError):
    """A part of the front 180° has no beam of the scanner in it."""


@dataclass(frozen=True)
class DangerParams:
    """Angles (degrees) and distances (metres) of the danger states, plus feature settings."""

    inner_deg: float = 45.0
    outer_deg: float = 45.0
    inner_terminal_m: float = 0.15
    inner_dangerous_m: float = 0.5
    inner_avoid_m: float = 1.0
    outer_terminal_m: float = 0.05
    outer_dangerous_m: float = 0.1
    outer_avoid_m: float = 0.2
    view_limit_m: float = 3.5
    allow_uncovered: bool = False
    #: danger_features: a beam is "close" below this distance ...
    close_m: float = 1.0
    #: ... and this percentile of each part's readings is reported.
    percentile: float = 10.0

    def __post_init__(self) -> None:
        if not (self.inner_deg > 0 and self.outer_deg > 0 and self.inner_deg + self.outer_deg
                <= 180.0):
            raise ValueError("need inner_deg > 0, outer_deg > 0, inner_deg + outer_deg <= 180")
        for kind in ("inner", "outer"):
            t = self.thresholds(kind)
            if not (0.0 <= t[0] <= t[1] <= t[2] <= t[3]) or not math.isfinite(t[3]):
                raise ValueError(
                    f"{kind} thresholds must satisfy 0 <= terminal <= dangerous <= avoid "
                    f"<= view_limit < inf, got {t}"
                )
        if not (self.close_m > 0 and 0.0 <= self.percentile <= 100.0):
            raise ValueError("need close_m > 0 and 0 <= percentile <= 100")

    def thresholds(self, kind: Literal["inner", "outer"]) -> tuple[float, float, float, float]:
        """(terminal, dangerous, avoid, view limit) distances of an inner or outer part."""
        if kind not in ("inner", "outer"):
            raise ValueError(f"kind must be 'inner' or 'outer', got {kind!r}")
        return (
            getattr(self, f"{kind}_terminal_m"),
            getattr(self, f"{kind}_dangerous_m"),
            getattr(self, f"{kind}_avoid_m"),
            self.view_limit_m,
        )

    def part_bounds(self) -> dict[str, tuple[float, float]]:
        """Robot-frame angular interval (rad, lo < hi) of each part."""
        a, b = math.radians(self.inner_deg), math.radians(self.inner_deg + self.outer_deg)
        return {"left_inner": (0.0, a), "left_outer": (a, b),
                "right_inner": (-a, 0.0), "right_outer": (-b, -a)}


def classify_nearest(
    d: np.ndarray | float, kind: Literal["inner", "outer"], params: DangerParams = DangerParams()
) -> np.ndarray:
    """int8 state of a part from its nearest distance(s) ``d`` (+inf = nothing seen).

    Thresholds are inclusive (d ≤ t) and rounded to d's float precision first.
    """
    d = np.asarray(d)
    if not np.issubdtype(d.dtype, np.floating):
        d = d.astype(np.float64)
    term, dang, avoid, view = (d.dtype.type(t) for t in params.thresholds(kind))
    conditions = [d <= term, d <= dang, d <= avoid, d < view]
    states = np.select(conditions, [TERMINAL, DANGEROUS, AVOIDANCE_NEEDED, SAFE], NOT_IN_VIEW)
    return states.astype(np.int8)


def _part_distances(
    ranges: np.ndarray,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    params: DangerParams,
    yaw_offset: float,
    laser_xy: tuple[float, float] = (0.0, 0.0),
) -> tuple[dict[str, np.ndarray], np.dtype]:
    """Per part, the (n_scans, n_part_beams) REP 117 distances; also the readings' dtype.

    A scanner off the robot's centre (``laser_xy``): distances and bearings from the centre
    (:func:`~pipeline.features.laser_sectors.robot_frame_readings`); a part then gets every
    beam, NaN (ignored) where the reading's bearing lies outside it. Coverage is judged on the
    beam angles either way.
    """
    R = as_scans(ranges)
    n_beams = R.shape[1]
    angles = beam_angles(n_beams, angle_min, angle_increment, yaw_offset)
    D = rep117_distances(R, range_min, range_max, invalid="ignore")
    shifted = tuple(laser_xy) != (0.0, 0.0)
    if shifted:
        D, bearing = robot_frame_readings(D, angles, laser_xy)
    out: dict[str, np.ndarray] = {}
    uncovered: list[str] = []
    for part, (lo, hi) in params.part_bounds().items():
        member = (angles >= lo - ANGLE_TOL) & (angles <= hi + ANGLE_TOL)
        strictly_inside = (angles > lo + ANGLE_TOL) & (angles < hi - ANGLE_TOL)
        if not strictly_inside.any():
            uncovered.append(f"{part} ({math.degrees(lo):.1f}°..{math.degrees(hi):.1f}°)")
            member[:] = False
        if shifted and member.any():
            inside = (bearing >= lo - ANGLE_TOL) & (bearing <= hi + ANGLE_TOL)
            out[part] = np.where(inside, D, np.nan)
            continue
        out[part] = D[:, member]
    if uncovered:
        msg = (
            f"danger parts {', '.join(uncovered)} are not covered by the scanner, whose beams "
            f"span {scanner_span(n_beams, angle_min, angle_increment, yaw_offset)}"
        )
        if not params.allow_uncovered:
            raise UncoveredPartError(msg + "; set DangerParams(allow_uncovered=True) to label "
                                     "them 'not in view'")
        warnings.warn(msg + "; labelled 'not in view'", UncoveredWarning, stacklevel=3)
    return out, R.dtype


def _nearest(Dp: np.ndarray) -> np.ndarray:
    """Row-wise minimum ignoring NaN; +inf where a row has no valid reading (or no beam)."""
    if Dp.shape[1] == 0:
        return np.full(Dp.shape[0], np.inf)
    return np.where(np.isnan(Dp), np.inf, Dp).min(axis=1)


def danger_labels(
    ranges: np.ndarray,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    params: DangerParams = DangerParams(),
    yaw_offset: float = 0.0,
    laser_xy: tuple[float, float] = (0.0, 0.0),
) -> pd.DataFrame:
    """Per scan: each part's nearest valid reading (``*_d``, +inf if none) and state, each
    side's state and the scan's ``state`` (all states int8, see :data:`STATE_NAMES`).

    ``*_d`` keeps the readings' dtype, so ``classify_nearest(df.left_inner_d, "inner")``
    reproduces ``df.left_inner_state`` exactly.
    """
    parts, dtype = _part_distances(
        ranges, angle_min, angle_increment, range_min, range_max, params, yaw_offset, laser_xy
    )
    cols: dict[str, np.ndarray] = {}
    for part, Dp in parts.items():
        cols[f"{part}_d"] = _nearest(Dp).astype(dtype)  # exact: the minimum is a reading
    for part in PARTS:
        cols[f"{part}_state"] = classify_nearest(cols[f"{part}_d"], part.split("_")[1], params)
    for side in ("left", "right"):
        cols[f"{side}_state"] = np.maximum(cols[f"{side}_inner_state"], cols[f"{side}_outer_state"])
    cols["state"] = np.maximum(cols["left_state"], cols["right_state"])
    return pd.DataFrame(cols)


def label_frequencies(states: Iterable[int] | np.ndarray | pd.Series) -> dict[str, dict]:
    """{state name: {"state", "count", "share"}} for all five states, absent ones with 0."""
    s = np.asarray(list(states) if not isinstance(states, np.ndarray) else states).ravel()
    f = s.astype(np.float64) if s.size else np.zeros(0)  # raises for non-numbers
    if s.dtype == bool or np.any(~np.isin(f, np.arange(len(STATE_NAMES)))):
        raise ValueError(f"states must be integers in 0..{TERMINAL}")
    counts = np.bincount(f.astype(np.intp), minlength=len(STATE_NAMES))
    n = int(counts.sum())
    return {
        name: {"state": k, "count": int(counts[k]), "share": float(counts[k] / n) if n else 0.0}
        for k, name in STATE_NAMES.items()
    }


def _row_percentile(V: np.ndarray, q: float, empty: float) -> np.ndarray:
    """Row-wise ``np.nanpercentile(V, q, axis=1)`` (linear method), vectorised; ``empty`` for
    rows with no finite value."""
    if V.shape[1] == 0:
        return np.full(V.shape[0], empty)
    S = np.sort(V, axis=1)  # NaN sorts last
    k = (~np.isnan(V)).sum(axis=1)
    pos = (q / 100.0) * np.maximum(k - 1, 0)
    lo = np.floor(pos).astype(np.intp)
    hi = np.minimum(lo + 1, np.maximum(k - 1, 0))
    v_lo = np.take_along_axis(S, lo[:, None], axis=1)[:, 0]
    v_hi = np.take_along_axis(S, hi[:, None], axis=1)[:, 0]
    out = v_lo + (v_hi - v_lo) * (pos - lo)
    return np.where(k > 0, out, empty)


def danger_features(
    ranges: np.ndarray,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    params: DangerParams = DangerParams(),
    yaw_offset: float = 0.0,
    laser_xy: tuple[float, float] = (0.0, 0.0),
) -> pd.DataFrame:
    """Sensor features to learn the danger states from, per part, in the readings' dtype:

    ``{part}_nearest``: nearest valid reading, clipped at the view limit (no reading -> limit);
    ``{part}_p{q}``: q-th percentile (``params.percentile``) of the part's readings, +inf counted
    as the view limit, clipped there; ``{part}_n_close``: beams nearer than ``params.close_m``.
    No state is included; the states are a deterministic function of the ``*_nearest`` columns.
    """
    parts, dtype = _part_distances(
        ranges, angle_min, angle_increment, range_min, range_max, params, yaw_offset, laser_xy
    )
    view = params.view_limit_m
    cols: dict[str, np.ndarray] = {}
    for part, Dp in parts.items():
        clipped = np.minimum(Dp, view)  # NaN stays NaN, +inf -> view limit
        cols[f"{part}_nearest"] = np.minimum(_nearest(Dp), view)
        cols[f"{part}_p{params.percentile:g}"] = _row_percentile(clipped, params.percentile, view)
        cols[f"{part}_n_close"] = (Dp < params.close_m).sum(axis=1)
    return pd.DataFrame({name: col.astype(dtype) for name, col in cols.items()})


__all__ = [
    "AVOIDANCE_NEEDED",
    "DANGEROUS",
    "NOT_IN_VIEW",
    "PARTS",
    "SAFE",
    "STATE_NAMES",
    "TERMINAL",
    "DangerParams",
    "UncoveredPartError",
    "classify_nearest",
    "danger_features",
    "danger_labels",
    "label_frequencies",
]
