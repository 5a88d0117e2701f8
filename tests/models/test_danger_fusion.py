"""Per-side danger models fused into a scan state."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from sklearn.tree import DecisionTreeClassifier

from pipeline.models.danger_fusion import SideFusionClassifier, label_states, state_labels


def _side_state(d: np.ndarray) -> np.ndarray:
    return np.select([d <= 0.15, d <= 0.5, d <= 1.0, d < 3.5], [4, 3, 2, 1], default=0)


@pytest.fixture
def sides():
    rng = np.random.default_rng(0)
    n = 3000
    X = pd.DataFrame({"left_d": rng.uniform(0, 4, n), "right_d": rng.uniform(0, 4, n)})
    left, right = _side_state(X["left_d"].to_numpy()), _side_state(X["right_d"].to_numpy())
    return X, np.column_stack([left, right, np.maximum(left, right)])


def test_labels_round_trip():
    states = np.array([0, 4, 2])
    assert list(state_labels(states)) == ["s0", "s4", "s2"]
    np.testing.assert_array_equal(label_states(state_labels(states)), states)


@pytest.mark.parametrize("fusion", ["max", "stacked"])
def test_fusion_recovers_the_more_dangerous_side(sides, fusion):
    X, Y = sides
    model = SideFusionClassifier(DecisionTreeClassifier(random_state=0), ["left_d"], ["right_d"],
                                 fusion=fusion).fit(X.iloc[:2000], Y[:2000])
    predicted = model.predict(X.iloc[2000:])
    assert np.mean(predicted == Y[2000:, 2]) > 0.99
    proba = model.predict_proba(X.iloc[2000:])
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    if fusion == "max":
        np.testing.assert_array_equal(predicted, model.predict_sides(X.iloc[2000:]).max(axis=1))


def test_max_fusion_probabilities_are_those_of_the_maximum():
    X = pd.DataFrame({"l": [0.1, 2.0], "r": [2.0, 2.0]})
    Y = np.array([[4, 1, 4], [1, 1, 1]])
    model = SideFusionClassifier(DecisionTreeClassifier(), ["l"], ["r"]).fit(X, Y)
    proba = model.predict_proba(X)
    assert proba[0].argmax() == 4 and proba[1].argmax() == 1


def test_bad_targets_are_rejected(sides):
    X, Y = sides
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        SideFusionClassifier(DecisionTreeClassifier(), ["left_d"], ["right_d"]).fit(X, Y[:, :2])
    with pytest.raises(ValueError, match="fusion"):
        SideFusionClassifier(DecisionTreeClassifier(), ["left_d"], ["right_d"],
                             fusion="mean").fit(X, Y)


def _two_logs(seed: int = 0) -> tuple[pd.DataFrame, np.ndarray]:
    """A long log that never reaches terminal and a short one where it is common: the real
    logs' shape (every terminal scan is in one 0.48 s log at the end of the table)."""
    rng = np.random.default_rng(seed)
    frames = []
    for name, n, low in (("long", 3000, 0.2), ("short", 90, 0.0)):
        frames.append(pd.DataFrame({"log": name, "t": np.arange(n) * 0.1,
                                    "left_d": rng.uniform(low, 4, n),
                                    "right_d": rng.uniform(low, 4, n)}))
    X = pd.concat(frames, ignore_index=True)
    left, right = _side_state(X["left_d"].to_numpy()), _side_state(X["right_d"].to_numpy())
    return X, np.column_stack([left, right, np.maximum(left, right)])


def test_stacked_inner_folds_per_log_let_the_meta_model_see_a_rare_state():
    X, Y = _two_logs()
    test_X, test_Y = _two_logs(seed=1)
    terminal = test_Y[:, 2] == 4
    assert terminal.sum() >= 5 and (Y[:, 2] == 4).sum() >= 5

    def scores(**kwargs) -> tuple[float, float]:
        model = SideFusionClassifier(DecisionTreeClassifier(random_state=0), ["left_d"],
                                     ["right_d"], fusion="stacked", **kwargs).fit(X, Y)
        predicted = model.predict(test_X)
        return float(np.mean(predicted[terminal] == 4)), float(np.mean(predicted == test_Y[:, 2]))

    # contiguous inner blocks of the table hold the whole short log out at once: the inner
    # side models never see terminal, and the meta-model cannot recall it (measured: 0 of 8)
    assert scores()[0] < 0.5
    terminal_recall, accuracy = scores(inner_groups="log")  # measured: 7 of 8, accuracy 0.999
    assert terminal_recall >= 0.75 and accuracy > 0.99


def test_inner_folds_per_log_need_the_columns(sides):
    X, Y = sides
    with pytest.raises(ValueError, match="no column 'log'"):
        SideFusionClassifier(DecisionTreeClassifier(), ["left_d"], ["right_d"],
                             fusion="stacked", inner_groups="log").fit(X, Y)
