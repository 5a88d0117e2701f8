"""Forecasting features of the danger state: rates, time to contact, the kinematic forecast,
and the target half a second ahead."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline.features.danger import PARTS, classify_nearest
from pipeline.features.danger_trend import TTC_CAP, forecast_table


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
