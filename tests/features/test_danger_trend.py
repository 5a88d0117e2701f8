"""Forecasting features of the danger state: rates, time to contact, the kinematic forecast,
and the target half a second ahead."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline.features.danger import AVOIDANCE_NEEDED, DANGEROUS, PARTS, classify_nearest
from pipeline.features.danger_trend import (
    TTC_CAP,
    boundary_distance,
    forecast_table,
    robust_rate,
    window_min,
    worst_ahead,
)


def approaching_log(speed: float = 1.0, dt: float = 0.1, n: int = 40) -> pd.DataFrame:
    """Something closing on the left inner part at ``speed`` m/s from 3 m; nothing elsewhere."""
    t = np.arange(n) * dt
    d = 3.0 - speed * t
    rows = {"log": "a", "t": t, "v": np.full(n, 0.3), "omega": np.zeros(n)}
    for part in PARTS:
        rows[f"{part}_d"] = d if part == "left_inner" else np.full(n, np.inf)
    rows["left_inner_nearest"] = d
    state = classify_nearest(d, "inner")
    rows.update(state=state, left_state=state, right_state=np.zeros(n, dtype=np.int8))
    return pd.DataFrame(rows)


def test_rate_time_to_contact_and_target():
    frame, columns = forecast_table(approaching_log(), ["left_inner_nearest"], 0.5, [0.2])
    assert "target" not in columns and "state_now" in columns and "v_cmd" in columns
    late = frame.iloc[10]  # t = 1.0: d = 2.0
    assert late["left_inner_rate0.2"] == pytest.approx(-1.0)
    assert late["left_inner_ttc0.2"] == pytest.approx(2.0)
    assert late["left_inner_ahead0.2"] == pytest.approx(1.5)
    assert late["right_inner_ttc0.2"] == TTC_CAP  # nothing closing there
    # The target is the state at t + 0.5 s; the last 0.5 s have none and are dropped.
    assert len(frame) == 40 - 5
    np.testing.assert_array_equal(frame["target"], approaching_log()["state"].to_numpy()[5:])


def test_kinematic_forecast_sees_a_constant_approach_coming():
    frame, _ = forecast_table(approaching_log(), ["left_inner_nearest"], 0.5, [0.2])
    ok = frame["t"] >= 0.2  # a full lag of history
    np.testing.assert_array_equal(frame.loc[ok, "kinematic_state0.2"], frame.loc[ok, "target"])
    assert (frame["state_now"] != frame["target"]).any()  # persistence misses the changes


def test_a_gap_in_the_log_has_no_target():
    log = approaching_log()
    log.loc[20:, "t"] += 5.0  # five seconds missing after t = 1.9
    frame, _ = forecast_table(log, ["left_inner_nearest"], 0.5, [0.2])
    assert not ((frame["t"] > 1.45) & (frame["t"] < 1.95)).any()


def test_the_worst_state_up_to_the_horizon():
    states = np.array([1, 1, 3, 1, 2, 1, 1])
    ahead = np.array([2, 3, 4, 5, 6, 6, 6])  # the horizon's scan of each row
    np.testing.assert_array_equal(worst_ahead(states, ahead), [3, 3, 2, 2, 1, 1, 1])
    frame, _ = forecast_table(approaching_log(), ["left_inner_nearest"], 0.5, [0.2])
    # closing steadily, the worst state ahead is the one at the horizon
    np.testing.assert_array_equal(frame["target_worst"], frame["target"])


def test_a_robust_rate_shrugs_off_one_jump():
    t = np.arange(10) * 0.1
    d = 2.0 - 0.5 * t
    d[7] = 0.3  # the nearest reading jumps for one scan (something crossed the beam)
    rate = robust_rate(t, d, 5)
    assert rate[9] == pytest.approx(-0.5)
    assert abs((d[8] - d[7]) / 0.1) > 10  # a two-point difference is thrown far off


def test_the_boundary_distance_is_the_labellers_level():
    """bnd<k> <= 0 exactly where the labeller's worst part is at level k or worse, on random
    distances of both kinds of part (and parts that see nothing)."""
    rng = np.random.default_rng(0)
    d = {part: rng.uniform(0.0, 1.5, 5000) for part in PARTS}
    d["right_outer"][::7] = np.inf
    state = np.max([classify_nearest(d[p], p.split("_")[1]) for p in PARTS], axis=0)
    for level in (AVOIDANCE_NEEDED, DANGEROUS):
        b = boundary_distance(d, level)
        np.testing.assert_array_equal(b <= 0.0, state >= level)
        assert np.isfinite(b).all()
    with pytest.raises(ValueError, match="level"):
        boundary_distance(d, 4)


def test_window_min_is_the_minimum_over_the_last_seconds():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.05, 0.2, 200))
    x = rng.normal(size=200)
    got = window_min(t, x, 0.5)
    expected = [x[(t >= t[i] - 0.5 - 1e-9) & (t <= t[i])].min() for i in range(200)]
    np.testing.assert_allclose(got, expected)


def test_boundary_features_of_an_approach():
    log = approaching_log()
    for part in PARTS:  # an ego-motion forecast: the scan moved 0.5 s ahead
        log[f"ego_{part}_d0.5"] = np.maximum(log[f"{part}_d"] - 0.5, 0.0)
    ego = tuple(f"ego_{part}_d0.5" for part in PARTS)
    frame, columns = forecast_table(log, ["left_inner_nearest"], 0.5, [0.2, 0.5],
                                    passthrough=ego, boundary=True)
    assert {"bnd2", "bnd3", "bnd2_lag0.5", "bnd2_slope0.2", "bnd2_wmin0.5",
            "bnd3_ego0.5"} <= set(columns)
    row = frame.iloc[10]  # t = 1.0: d = 2.0 on the left inner part (threshold 1.0 / 0.5)
    assert row["bnd2"] == pytest.approx(np.log(2.0))
    assert row["bnd3"] == pytest.approx(np.log(4.0))
    assert row["bnd2_lag0.5"] == pytest.approx(np.log(2.5))
    assert row["bnd2_slope0.5"] == pytest.approx((np.log(2.0) - np.log(2.5)) / 0.5)
    assert row["bnd2_wmin0.5"] == pytest.approx(np.log(2.0))  # closing: the latest is least
    assert row["bnd3_ego0.5"] == pytest.approx(np.log(1.5 / 0.5))
    plain, plain_columns = forecast_table(log, ["left_inner_nearest"], 0.5, [0.2, 0.5],
                                          passthrough=ego)
    assert not any(c.startswith("bnd") for c in plain_columns)  # only when asked for


def test_features_never_look_ahead():
    """Change everything after t0 (the future: readings, states, commands): no feature of a
    row at or before t0 moves (the boundary distances included); only the targets do."""
    log = approaching_log(n=60)
    frame, columns = forecast_table(log, ["left_inner_nearest"], 0.5, [0.2, 0.5],
                                    boundary=True)
    assert "bnd2_wmin0.5" in columns
    future = log.copy()
    later = future["t"] > 2.0
    rng = np.random.default_rng(0)
    for c in ("left_inner_d", "left_inner_nearest", "v", "omega"):
        future.loc[later, c] = rng.permutation(future.loc[later, c].to_numpy()) * 0.5
    future.loc[later, ["state", "left_state"]] = 3
    changed, _ = forecast_table(future, ["left_inner_nearest"], 0.5, [0.2, 0.5],
                                boundary=True)
    past = frame["t"] <= 2.0
    pd.testing.assert_frame_equal(frame.loc[past, columns], changed.loc[past, columns])
    assert (frame.loc[past, "target"] != changed.loc[past, "target"]).any()
