"""The early warning's out-of-fold probabilities and the rule chosen in hindsight on them
(issue 11a): an upper bound on any rule chosen on inner folds, never a forecast."""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.evaluation.early_warning import WarningParams, ordinal_forecast, rule_bound
from pipeline.models.danger_warning import decide


def closing_log(n: int = 2400, seed: int = 0) -> tuple[pd.DataFrame, np.ndarray]:
    """Two logs at 10 Hz: a state now and a noisy closing speed that moves the state ahead."""
    rng = np.random.default_rng(seed)
    now = rng.choice([1, 2, 3], size=n, p=[0.6, 0.3, 0.1])
    speed = rng.uniform(-1, 1, n)
    noisy = speed + rng.normal(0, 0.2, n)
    ahead = np.clip(now + np.where(noisy > 0.5, 1, np.where(noisy < -0.5, -1, 0)), 1, 3)
    frame = pd.DataFrame({"log": np.repeat(["a", "b"], n // 2),
                          "t": np.tile(np.arange(n // 2) * 0.1, 2),
                          "state_now": now, "speed": speed})
    return frame, ahead


def test_the_bound_is_at_least_the_honest_rule_and_every_rule_of_the_grid():
    frame, y = closing_log()
    params = WarningParams(max_iter=20, threshold_grid=[0.2, 0.4, 0.6, 0.8], two_way=False)
    goals = {2: 0.9}
    out = np.full((len(frame), 2), np.nan)
    forecasts = ordinal_forecast(frame, ["state_now", "speed"], y, 3, 1.5, params, goals, 0,
                                 ("margin",), out)
    assert np.isfinite(out).all() and ((out >= 0) & (out <= 1)).all()  # every row filled
    now = frame["state_now"].to_numpy()
    bound = rule_bound(out, y, now, params, goals)["margin"]
    states = np.unique(y)
    reference = np.array([np.mean(now[y == s] == s) for s in states])

    def worst_margin(predicted: np.ndarray) -> float:
        recall = np.array([np.mean(predicted[y == s] == s) for s in states])
        return float(min((recall - reference).min(), np.mean(predicted[y == 2] == 2) - 0.9))

    honest, _ = forecasts["margin"]
    assert bound["worst_margin"] >= worst_margin(honest) - 1e-12
    for a in params.threshold_grid:
        for b in params.threshold_grid:
            rule = decide(out, now, params.levels, (a, b), params.hold_from)
            assert bound["worst_margin"] >= worst_margin(rule) - 1e-12
    # and it is one of them: its thresholds reproduce its recalls
    rule = decide(out, now, params.levels, bound["thresholds"], params.hold_from)
    assert worst_margin(rule) == bound["worst_margin"]
