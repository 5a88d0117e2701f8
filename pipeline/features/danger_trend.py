"""Features for forecasting a scan's danger state ``horizon_s`` ahead: the recent trend.

The state half a second from now is mostly the state now (persistence is a strong forecast:
a robot moves a few centimetres in 0.5 s), so what a forecaster needs beyond today's scan is
how fast each part's nearest reading is closing. Per log, in time order, every row gets:

* the current features (the part features, and the laser sectors where a caller passes them)
  and states (``state_now``, ``left_state_now``, ...);
* per lag in ``history_s``: the part features then and their change, each part's nearest
  reading's rate of change (m/s), its time to contact (s, capped at ``TTC_CAP``; the cap when
  not closing), and the reading extrapolated to the horizon;
* ``<part>_rrate``: a robust rate of each part's nearest reading, the median of its slopes
  from the ``robust_k`` previous scans to this one (one jump of the nearest reading, when the
  nearest thing changes, moves it less than a two-point difference);
* the commanded speed and turn rate (0 where a log has none);
* the ``passthrough`` columns as they are (e.g. the ego-motion forecast ``ego_*`` of
  :mod:`pipeline.features.danger_ego`, already a forecast: no lags);
* ``kinematic_state<lag>``: the labeller's own thresholds applied to each part's nearest
  reading extrapolated to the horizon at the rate over that lag (closing only), worst part:
  a model-free forecast, "where will things be if they keep coming";
* with ``boundary=True`` (issue 11), per level k of :data:`BOUNDARY_LEVELS` (avoidance needed,
  dangerous): ``bnd<k>``, the scan's log distance to that level's boundary,
  log(min over the parts of d / the part's threshold for k), <= 0 exactly where the state is
  k or worse (:func:`boundary_distance`). The labeller's state is the worst of four parts with
  two kinds of thresholds; trees see one boundary in one number instead of four distances on
  two scales. Per lag in ``history_s``: its value then (``bnd<k>_lag<lag>``) and its slope
  (``bnd<k>_slope<lag>``, 1/s); over the longest lag its minimum (``bnd<k>_wmin<lag>``); and
  per ego-motion horizon among the ``passthrough`` columns (``ego_<part>_d<h>``) the same
  distance of the moved scan (``bnd<k>_ego<h>``).

:func:`forecast_table` also gives the target, the state at the first scan at or after
t + horizon (rows without one, or across a gap in the log, are dropped), and the
horizon-aware ``target_worst``: the worst state of the scans after t up to and including that
one (the state a warning has to cover, not only the one at the horizon).

Every feature of a row uses only that scan and earlier ones (tests/features/test_danger_trend.py
changes the future and checks).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.features.danger import (
    AVOIDANCE_NEEDED,
    DANGEROUS,
    PARTS,
    DangerParams,
    classify_nearest,
)

TTC_CAP = 30.0
#: The levels that get a boundary distance (``boundary=True``): avoidance needed, dangerous.
BOUNDARY_LEVELS = (AVOIDANCE_NEEDED, DANGEROUS)
#: Part nearest distances beyond this are capped (an unseen part reads +inf).
DISTANCE_CAP = 10.0
MAX_STEP_S = 0.5  # a longer jump to the horizon's scan is a gap in the log, not a forecast


def _finite(x: np.ndarray) -> np.ndarray:
    return np.minimum(np.where(np.isfinite(x), x, DISTANCE_CAP), DISTANCE_CAP)


def robust_rate(t: np.ndarray, d: np.ndarray, k: int) -> np.ndarray:
    """Per row, the median of the slopes (d[i] - d[i-j]) / (t[i] - t[i-j]), j = 1..k (fewer
    at the start of a log; 0 for the first row)."""
    slopes = np.full((k, len(t)), np.nan)
    for j in range(1, k + 1):
        if j >= len(t):
            break
        elapsed = t[j:] - t[:-j]
        slopes[j - 1, j:] = np.where(elapsed > 1e-6, (d[j:] - d[:-j]) / np.maximum(
            elapsed, 1e-6), np.nan)
    valid = ~np.isnan(slopes).all(axis=0)
    out = np.zeros(len(t))
    out[valid] = np.nanmedian(slopes[:, valid], axis=0)
    return out


def boundary_distance(distances: dict[str, np.ndarray], level: int,
                      params: DangerParams | None = None) -> np.ndarray:
    """log(min over the parts of d / the part's threshold for ``level``) of the nearest
    distances per part (+inf, nothing seen, reads as :data:`DISTANCE_CAP`): <= 0 exactly where
    :func:`~pipeline.features.danger.classify_nearest` gives ``level`` or worse."""
    params = DangerParams() if params is None else params
    if level not in BOUNDARY_LEVELS:
        raise ValueError(f"level must be one of {BOUNDARY_LEVELS}, got {level}")
    index = 2 - (level - AVOIDANCE_NEEDED)  # thresholds(): (terminal, dangerous, avoid, view)
    ratios = [_finite(np.asarray(distances[part], dtype=np.float64))
              / params.thresholds(part.split("_")[1])[index] for part in PARTS]
    return np.log(np.maximum(np.min(ratios, axis=0), 1e-3))


def window_min(t: np.ndarray, x: np.ndarray, window_s: float) -> np.ndarray:
    """Per row, the minimum of ``x`` over the rows at most ``window_s`` earlier (and itself)."""
    start = np.searchsorted(t, t - window_s - 1e-9, side="left")
    rows = np.arange(len(t))
    out = np.asarray(x, dtype=np.float64).copy()
    for j in range(1, int((rows - start).max(initial=0)) + 1):
        inside = rows - j >= start
        out[inside] = np.minimum(out[inside], x[rows[inside] - j])
    return out


def _boundary_columns(one: pd.DataFrame, t: np.ndarray, history_s: list[float],
                      passthrough: tuple[str, ...], params: DangerParams
                      ) -> dict[str, np.ndarray]:
    cols: dict[str, np.ndarray] = {}
    now = {part: one[f"{part}_d"].to_numpy(dtype=np.float64) for part in PARTS}
    horizons = sorted({c.rsplit("_d", 1)[1] for c in passthrough
                       if c.startswith("ego_") and c.rsplit("_d", 1)[0][4:] in PARTS},
                      key=float)
    for level in BOUNDARY_LEVELS:
        b = boundary_distance(now, level, params)
        cols[f"bnd{level}"] = b
        for lag in history_s:
            back = np.clip(np.searchsorted(t, t - lag, side="right") - 1, 0, None)
            elapsed = t - t[back]
            cols[f"bnd{level}_lag{lag:g}"] = b[back]
            cols[f"bnd{level}_slope{lag:g}"] = np.where(
                elapsed > 1e-6, (b - b[back]) / np.maximum(elapsed, 1e-6), 0.0)
        cols[f"bnd{level}_wmin{max(history_s):g}"] = window_min(t, b, max(history_s))
        for h in horizons:
            moved = {part: one[f"ego_{part}_d{h}"].to_numpy(dtype=np.float64) for part in PARTS}
            cols[f"bnd{level}_ego{h}"] = boundary_distance(moved, level, params)
    return cols


def trend_features(one: pd.DataFrame, features: list[str], horizon_s: float,
                   history_s: list[float], params: DangerParams | None = None,
                   robust_k: int = 5, passthrough: tuple[str, ...] = (),
                   boundary: bool = False) -> pd.DataFrame:
    """The forecasting features of one log's rows (sorted by ``t``); see the module doc."""
    params = DangerParams() if params is None else params
    t = one["t"].to_numpy(dtype=np.float64)
    cols: dict[str, np.ndarray] = {c: one[c].to_numpy()
                                   for c in ("log", "t", *features, *passthrough)}
    for column in ("state", "left_state", "right_state"):
        cols[f"{column}_now"] = one[column].to_numpy()
    for column in ("v", "omega"):
        values = one[column].to_numpy(dtype=np.float64) if column in one else np.zeros(len(t))
        cols[f"{column}_cmd"] = np.nan_to_num(values)
    nearest = {part: _finite(one[f"{part}_d"].to_numpy(dtype=np.float64)) for part in PARTS}
    for part, d in nearest.items():
        cols[f"{part}_rrate"] = robust_rate(t, d, robust_k)
    for lag in history_s:
        back = np.clip(np.searchsorted(t, t - lag, side="right") - 1, 0, None)
        elapsed = t - t[back]
        for f in features:
            now, lagged = one[f].to_numpy(), one[f].to_numpy()[back]
            cols[f"{f}_lag{lag:g}"] = lagged
            cols[f"{f}_delta{lag:g}"] = now - lagged
        states = []
        for part, d in nearest.items():
            rate = np.where(elapsed > 1e-6, (d - d[back]) / np.maximum(elapsed, 1e-6), 0.0)
            closing = np.minimum(rate, 0.0)
            cols[f"{part}_rate{lag:g}"] = rate
            cols[f"{part}_ttc{lag:g}"] = np.where(closing < 0.0, d / np.maximum(-closing, 1e-6),
                                                  TTC_CAP).clip(0.0, TTC_CAP)
            ahead = np.maximum(d + closing * horizon_s, 0.0)
            cols[f"{part}_ahead{lag:g}"] = ahead
            raw = one[f"{part}_d"].to_numpy(dtype=np.float64)
            states.append(classify_nearest(np.where(np.isfinite(raw), ahead, raw),
                                           part.split("_")[1], params))
        cols[f"kinematic_state{lag:g}"] = np.max(states, axis=0)
    if boundary:
        cols.update(_boundary_columns(one, t, history_s, passthrough, params))
    return pd.DataFrame(cols)


def worst_ahead(states: np.ndarray, ahead: np.ndarray) -> np.ndarray:
    """Per row i, the worst of ``states[i + 1 .. ahead[i]]`` (``states[i]`` where that range is
    empty, ``ahead[i] <= i``); ``ahead`` must lie in [0, len)."""
    states = np.asarray(states, dtype=np.int64)
    rows = np.arange(len(states))
    worst = states.copy()
    for k in range(int(states.min(initial=0)), int(states.max(initial=0)) + 1):
        seen = np.concatenate([[0], np.cumsum(states >= k)])  # seen[j]: count in states[:j]
        some = seen[ahead + 1] - seen[rows + 1] > 0
        worst = np.where(ahead > rows, np.where(some, k, worst), worst)
    return worst


def forecast_table(table: pd.DataFrame, features: list[str], horizon_s: float,
                   history_s: list[float], params: DangerParams | None = None,
                   robust_k: int = 5, passthrough: tuple[str, ...] = (),
                   boundary: bool = False) -> tuple[pd.DataFrame, list[str]]:
    """Per log: :func:`trend_features`, the ``target`` state ``horizon_s`` ahead and the
    horizon-aware ``target_worst``; the feature column names."""
    parts = []
    for _, one in table.groupby("log", sort=True):
        one = one.sort_values("t").reset_index(drop=True)
        t = one["t"].to_numpy()
        ahead = np.searchsorted(t, t + horizon_s, side="left")
        valid = ahead < len(t)
        valid[valid] &= (t[ahead[valid]] - t[valid]) <= horizon_s + MAX_STEP_S
        out = trend_features(one, features, horizon_s, history_s, params, robust_k, passthrough,
                             boundary)
        states, last = one["state"].to_numpy(), np.minimum(ahead, len(t) - 1)
        out = out.assign(target=np.where(valid, states[last], -1),
                         target_worst=np.where(valid, worst_ahead(states, last), -1))
        parts.append(out[valid])
    result = pd.concat(parts, ignore_index=True)
    return result, [c for c in result.columns if c not in ("log", "t", "target", "target_worst")]
