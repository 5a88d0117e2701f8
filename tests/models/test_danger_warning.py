"""The ordinal early warning: P(state ahead >= level), a thresholded rule, thresholds chosen
on held-out rows."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline.models.danger_warning import OrdinalWarning, choose_rules, choose_thresholds, decide


def closing_rows(n: int = 3000, seed: int = 0):
    """The state now and a noisy closing speed: the state ahead rises with a fast approach
    and falls (to no lower than safe) with a fast retreat."""
    rng = np.random.default_rng(seed)
    now = rng.choice([0, 1, 2, 3], size=n, p=[0.05, 0.6, 0.3, 0.05])
    speed = rng.uniform(-1, 1, n)
    noisy = speed + rng.normal(0, 0.15, n)
    step = np.where(noisy > 0.5, 1, np.where(noisy < -0.5, -1, 0))
    ahead = np.where(now == 0, 0, np.clip(now + step, 1, 3))
    return pd.DataFrame({"state_now": now, "speed": speed}), ahead


def test_the_rule():
    p = np.array([[0.1, 0.0], [0.6, 0.1], [0.6, 0.5], [0.1, 0.1], [0.0, 0.0]])
    now = np.array([1, 1, 1, 3, 0])
    np.testing.assert_array_equal(decide(p, now, (2, 3), (0.5, 0.4), 3), [1, 2, 3, 3, 0])
    # a state >= hold_from now is kept, even when the model says it clears
    np.testing.assert_array_equal(decide(p, np.array([4] * 5), (2, 3), (0.5, 0.4), 3), [4] * 5)


def test_lower_thresholds_trade_precision_for_recall():
    X, y = closing_rows()
    model = OrdinalWarning(max_iter=30).fit(X.iloc[:2000], y[:2000])
    p = model.level_probabilities(X.iloc[2000:])
    test, now = y[2000:], X["state_now"].to_numpy()[2000:]
    recall, precision = [], []
    for tau in (0.7, 0.5, 0.2):
        pred = decide(p, now, (2, 3), (tau, tau), 3)
        recall.append(np.mean(pred[test == 2] == 2))
        precision.append(np.mean(test[pred == 2] == 2))
    assert recall[0] < recall[1] < recall[2]
    assert precision[0] > precision[2]
    # it beats persistence at "avoidance needed": the speed tells it what comes
    assert np.mean(model.predict(X.iloc[2000:])[test == 2] == 2) > np.mean(now[test == 2] == 2)


def test_thresholds_chosen_on_held_out_rows_beat_persistence():
    X, y = closing_rows()
    model = OrdinalWarning(max_iter=30).fit(X.iloc[:1500], y[:1500])
    p = model.level_probabilities(X.iloc[1500:2250])
    now = X["state_now"].to_numpy()
    thresholds, reached = choose_thresholds(p, y[1500:2250], now[1500:2250], (2, 3), 3,
                                            [0.2, 0.35, 0.5, 0.65, 0.8], {2: 0.5})
    # 0: "not in view" stays so here, persistence is perfect on it and can only be tied
    assert reached["worst_margin"] == 0.0
    reference = {s: np.mean(now[1500:2250][y[1500:2250] == s] == s) for s in (1, 2, 3)}
    assert all(reached["recall"][s] > reference[s] for s in (1, 2, 3))
    chosen = OrdinalWarning(max_iter=30, thresholds=thresholds).fit(X.iloc[:1500], y[:1500])
    pred, test = chosen.predict(X.iloc[2250:]), y[2250:]
    for state in (1, 2, 3):  # on rows the thresholds never saw, too
        assert np.mean(pred[test == state] == state) > np.mean(now[2250:][test == state]
                                                               == state) - 0.02


def test_bad_input_is_named():
    X, y = closing_rows(100)
    with pytest.raises(ValueError, match="state_now"):
        OrdinalWarning().fit(X.drop(columns="state_now"), y)
    with pytest.raises(ValueError, match="one threshold per level"):
        OrdinalWarning(thresholds=[0.5]).fit(X, y)
    with pytest.raises(ValueError, match="levels must increase"):
        OrdinalWarning(levels=(3, 2)).fit(X, y)


def test_stay_thresholds_keep_the_current_state_unless_the_model_is_confident():
    # P(>= avoidance needed) 0.4: between the stay threshold (0.3) and the threshold (0.6)
    p = np.array([[0.4, 0.0], [0.4, 0.0], [0.2, 0.0], [0.7, 0.0]])
    now = np.array([1, 2, 2, 1])
    np.testing.assert_array_equal(decide(p, now, (2, 3), (0.6, 0.5), 3, stay=(0.3, 0.5)),
                                  [1, 2, 1, 2])  # no escalation, kept, cleared, escalated
    # without stay thresholds: one threshold for both directions, as before
    np.testing.assert_array_equal(decide(p, now, (2, 3), (0.6, 0.5), 3), [1, 1, 1, 2])
    model = OrdinalWarning(max_iter=5, thresholds=[0.6, 0.5], stay_thresholds=[0.3])
    with pytest.raises(ValueError, match="one stay threshold per level"):
        model.fit(*closing_rows(100))


def test_the_floor_objective_loses_no_state_to_persistence_where_the_margin_one_does():
    X, y = closing_rows(4000, seed=1)
    model = OrdinalWarning(max_iter=30).fit(X.iloc[:2000], y[:2000])
    p, test = model.level_probabilities(X.iloc[2000:]), y[2000:]
    now = X["state_now"].to_numpy()[2000:]
    # a goal out of reach: the margin objective trades other states' recall for it
    rules = choose_rules(p, test, now, (2, 3), 3, [0.1, 0.2, 0.35, 0.5, 0.65, 0.8, 0.9],
                         {2: 0.999})
    reference = {s: np.mean(now[test == s] == s) for s in (0, 1, 2, 3)}

    def recall(rule):
        pred = decide(p, now, (2, 3), rule.thresholds, 3, rule.stay)
        return {s: np.mean(pred[test == s] == s) for s in (0, 1, 2, 3)}

    floor, margin = recall(rules["floor"]), recall(rules["margin"])
    assert all(floor[s] >= reference[s] for s in reference)
    assert rules["floor"].info["floor_margin"] >= 0.0
    assert min(margin[s] - reference[s] for s in reference) < 0.0
    assert margin[2] > floor[2]  # what the margin objective bought with it
    assert rules["floor"].info["recall"][2] == pytest.approx(floor[2])
    # two-way rules search the stay threshold: at least as good as one threshold per level
    one_way = choose_rules(p, test, now, (2, 3), 3, [0.1, 0.2, 0.35, 0.5, 0.65, 0.8, 0.9],
                           {2: 0.999}, two_way=False)
    assert rules["margin"].info["worst_margin"] >= one_way["margin"].info["worst_margin"]
    with pytest.raises(ValueError, match="unknown objectives"):
        choose_rules(p, test, now, (2, 3), 3, [0.5], {}, objectives=("best",))
