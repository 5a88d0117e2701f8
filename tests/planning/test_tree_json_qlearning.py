"""Tree tables reproduce scikit-learn; tabular Q-learning learns a small task; both store
as JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest
from sklearn.ensemble import RandomForestClassifier
from sklearn.tree import DecisionTreeClassifier

from pipeline.models.qlearning import TabularQLearner
from pipeline.models.tree_json import TreeTable, forest_to_dict


@pytest.mark.parametrize("model", [DecisionTreeClassifier(random_state=0),
                                   RandomForestClassifier(8, random_state=0)])
def test_tree_table_matches_sklearn(model):
    rng = np.random.default_rng(0)
    X = rng.normal(size=(400, 4))
    y = np.where(X[:, 0] + X[:, 1] ** 2 > 0.5, 2, np.where(X[:, 2] > 0, 1, 0))
    model.fit(X, y)
    table = TreeTable(json.loads(json.dumps(forest_to_dict(model, list("abcd")))))
    test = rng.normal(size=(200, 4))
    assert np.allclose(table.predict_proba(test), model.predict_proba(test), atol=1e-6)
    assert np.array_equal(table.predict(test), model.predict(test))
    with pytest.raises(ValueError, match="order"):
        table.predict(test[:, :3])


class Corridor:
    """A batch of walkers on cells 0..4: action 1 moves right, 0 left; reaching 4 pays 1 and
    ends; every step costs 0.05. Mimics the masks of the avoidance environment."""

    def __init__(self, n: int, steps: int = 20):
        self.n, self.steps = n, steps

    def reset(self, seed=None):
        self.pos = np.zeros(self.n, dtype=np.int64)
        self.done = np.zeros(self.n, dtype=bool)
        self.k = 0
        return self.pos.copy(), {}

    @property
    def finished(self):
        return self.k >= self.steps or self.done.all()

    def step(self, action):
        active = ~self.done
        self.pos = np.where(active, np.clip(self.pos + np.where(action == 1, 1, -1), 0, 4),
                            self.pos)
        self.k += 1
        goal = active & (self.pos == 4)
        reward = np.where(active, np.where(goal, 1.0, -0.05), 0.0)
        self.done |= goal
        return self.pos.copy(), reward, goal, active & ~goal & (self.k >= self.steps), \
            {"active": active, "success": goal, "collision": np.zeros(self.n, dtype=bool)}


def test_q_learning_learns_to_walk_right_and_round_trips():
    model = TabularQLearner(n_states=5, n_actions=2, alpha=0.5, gamma=0.9, epsilon_start=0.5,
                            epsilon_end=0.1, n_episodes=15, random_state=0).fit(Corridor(16))
    assert np.array_equal(model.predict(np.arange(4)), np.ones(4, dtype=int))
    assert model.curve_[-1]["success_rate"] > model.curve_[0]["success_rate"] - 1e-9
    assert model.curve_[-1]["success_rate"] == 1.0
    again = TabularQLearner.from_json(model.to_json())
    assert np.allclose(again.q_, model.q_, atol=1e-6) and again.curve_ == model.curve_
    with pytest.raises(ValueError, match="observations"):
        model.predict(np.array([5]))


def test_duplicate_visits_are_averaged_not_summed():
    model = TabularQLearner(n_states=2, n_actions=1, alpha=0.5, gamma=0.0)
    model.q_ = np.zeros((2, 1))
    model.visits_ = np.zeros((2, 1), dtype=np.int64)
    s = np.zeros(10, dtype=np.int64)
    model._update(s, s, np.ones(10), s, np.ones(10, dtype=bool))
    assert model.q_[0, 0] == pytest.approx(0.5) and model.visits_[0, 0] == 10
