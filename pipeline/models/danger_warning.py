"""An early warning of the danger state a moment ahead: ordinal boosted trees, a tuned rule.

Why this shape: the state ahead is mostly the state now, and the states that matter are rare.
A multi-class model's arg-max then answers "no change" almost everywhere and misses most new
dangers; a warning has to trade some precision for recall, and how much is a decision, not a
fit. So the model estimates, per warning level k (avoidance needed, dangerous),
P(state ahead >= k) with one gradient-boosted classifier each (scikit-learn's
HistGradientBoostingClassifier), and the decision rule says: the highest level whose
probability reaches its threshold; states at or above ``hold_from`` now persist (a robot in
danger now is warned, whatever the trend says); otherwise "not in view" if nothing is in view
now, else "in view, safe". The thresholds are chosen by :func:`choose_thresholds` on folds the
test data plays no part in (the stage's inner folds).

Two refinements (issue 11):

* a level may have a second threshold, ``stay``, for rows already at or above it now (below
  ``hold_from``): the rule then changes the current state only where the model is confident of
  the change, escalating past one threshold and clearing below the other, and falls back to
  the current state (persistence) in between;
* :func:`choose_rules` chooses the rule for several objectives from one set of held-out
  probabilities: ``"margin"`` (the worst margin over "above persistence per state" and "reach
  the goal per level", as :func:`choose_thresholds`) and ``"floor"`` (first no state below
  persistence, then the goals' worst margin): a warning that may reach its goals less often
  but, on the rows it was chosen on, loses no state to the persistence forecast.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, ClassifierMixin

NOT_IN_VIEW, SAFE = 0, 1
#: The objectives :func:`choose_rules` knows (see the module doc).
OBJECTIVES = ("margin", "floor")


class OrdinalWarning(ClassifierMixin, BaseEstimator):
    """P(state >= k) per level by boosted trees; the thresholded rule above as ``predict``.

    ``X`` is a DataFrame holding ``now_column`` (the current state) among its features.
    """

    def __init__(self, levels: Sequence[int] = (2, 3), thresholds: Sequence[float] | None = None,
                 hold_from: int = 3, now_column: str = "state_now", max_iter: int = 100,
                 learning_rate: float = 0.1, max_leaf_nodes: int = 31,
                 min_samples_leaf: int = 20, random_state: int = 0,
                 stay_thresholds: Sequence[float] | None = None,
                 l2_regularization: float = 0.0):
        self.levels = levels
        self.thresholds = thresholds
        self.stay_thresholds = stay_thresholds
        self.hold_from = hold_from
        self.now_column = now_column
        self.max_iter = max_iter
        self.learning_rate = learning_rate
        self.max_leaf_nodes = max_leaf_nodes
        self.min_samples_leaf = min_samples_leaf
        self.random_state = random_state
        self.l2_regularization = l2_regularization

    def fit(self, X: pd.DataFrame, y: np.ndarray) -> OrdinalWarning:
        from sklearn.ensemble import HistGradientBoostingClassifier

        y = np.asarray(y, dtype=np.int64)
        if self.now_column not in X:
            raise ValueError(f"OrdinalWarning: X has no column {self.now_column!r} (the "
                             f"current state)")
        if len(y) != len(X):
            raise ValueError(f"OrdinalWarning: {len(X)} rows of X but {len(y)} labels")
        levels = [int(k) for k in self.levels]
        if levels != sorted(set(levels)):
            raise ValueError(f"OrdinalWarning: levels must increase, got {self.levels}")
        self.thresholds_ = np.asarray(self.thresholds if self.thresholds is not None
                                      else [0.5] * len(levels), dtype=np.float64)
        if self.thresholds_.shape != (len(levels),):
            raise ValueError(f"OrdinalWarning: one threshold per level {levels}, got "
                             f"{self.thresholds}")
        self.stay_thresholds_ = (self.thresholds_ if self.stay_thresholds is None else
                                 np.asarray(self.stay_thresholds, dtype=np.float64))
        if self.stay_thresholds_.shape != (len(levels),):
            raise ValueError(f"OrdinalWarning: one stay threshold per level {levels}, got "
                             f"{self.stay_thresholds}")
        self.classes_ = np.unique(y)
        self.feature_names_in_ = np.asarray(X.columns, dtype=object)
        self.models_ = []
        for k in levels:
            above = (y >= k).astype(np.int64)
            if above.min() == above.max():  # a level never (or always) reached: constant
                self.models_.append(float(above[0]))
                continue
            model = HistGradientBoostingClassifier(
                max_iter=self.max_iter, learning_rate=self.learning_rate,
                max_leaf_nodes=self.max_leaf_nodes, min_samples_leaf=self.min_samples_leaf,
                l2_regularization=self.l2_regularization, early_stopping=False,
                random_state=self.random_state)
            self.models_.append(model.fit(X.to_numpy(np.float64), above))
        return self

    def level_probabilities(self, X: pd.DataFrame) -> np.ndarray:
        """(n, n_levels): P(state ahead >= k) for each level."""
        values = X[list(self.feature_names_in_)].to_numpy(np.float64)
        return np.column_stack([
            np.full(len(X), m) if isinstance(m, float) else m.predict_proba(values)[:, 1]
            for m in self.models_])

    def predict(self, X: pd.DataFrame) -> np.ndarray:
        return decide(self.level_probabilities(X), X[self.now_column].to_numpy(),
                      self.levels, self.thresholds_, self.hold_from, self.stay_thresholds_)


def decide(probabilities: np.ndarray, now: np.ndarray, levels: Sequence[int],
           thresholds: Sequence[float], hold_from: int,
           stay: Sequence[float] | None = None) -> np.ndarray:
    """The decision rule of the module doc, for level probabilities (n, n_levels): level k
    where its probability reaches ``thresholds`` (rows below k now) or ``stay`` (rows at or
    above k now; default: the same thresholds)."""
    now = np.asarray(now, dtype=np.int64)
    stay = thresholds if stay is None else stay
    out = np.where(now == NOT_IN_VIEW, NOT_IN_VIEW, SAFE)
    for j, (k, tau, keep) in enumerate(zip(levels, thresholds, stay, strict=True)):
        out = np.where(probabilities[:, j] >= np.where(now >= k, keep, tau), k, out)
    return np.where(now >= hold_from, np.maximum(out, now), out)


@dataclass(frozen=True)
class Rule:
    """A chosen decision rule: thresholds and stay thresholds per level, and what they reached
    on the rows they were chosen on (``worst_margin``, ``floor_margin``: the worst recall minus
    persistence's over the states, ``recall`` per state)."""

    thresholds: np.ndarray
    stay: np.ndarray
    info: dict = field(default_factory=dict)


def _recalls(y: np.ndarray, predicted: np.ndarray, states: np.ndarray) -> np.ndarray:
    return np.array([np.mean(predicted[y == s] == s) for s in states])


def choose_rules(probabilities: np.ndarray, y: np.ndarray, now: np.ndarray,
                 levels: Sequence[int], hold_from: int, grid: Sequence[float],
                 goals: Mapping[int, float], objectives: Sequence[str] = OBJECTIVES,
                 two_way: bool = True) -> dict[str, Rule]:
    """Per objective (:data:`OBJECTIVES`), the rule from ``grid`` that is best on these
    (held-out) rows. Every level gets a threshold; with ``two_way`` the levels below
    ``hold_from`` get a stay threshold of their own, searched on the same grid. Keys, larger
    is better: ``"margin"``: (the worst margin over each state's recall minus persistence's and
    each level's recall minus its goal, the sum of recalls); ``"floor"``: (the worst recall
    minus persistence's, capped at 0, then the worst margin over the goals, then the sum)."""
    unknown = [o for o in objectives if o not in OBJECTIVES]
    if unknown:
        raise ValueError(f"choose_rules: unknown objectives {unknown}; known: {OBJECTIVES}")
    y, now = np.asarray(y, dtype=np.int64), np.asarray(now, dtype=np.int64)
    probabilities = np.asarray(probabilities, dtype=np.float64)
    states = np.unique(y)
    index = np.searchsorted(states, y)
    counts = np.bincount(index, minlength=len(states)).astype(np.float64)

    def recalls(predicted: np.ndarray) -> np.ndarray:
        return np.bincount(index[predicted == y], minlength=len(states)) / counts

    reference = recalls(now)
    goal_index = [(int(np.flatnonzero(states == k)[0]), g) for k, g in goals.items()
                  if k in states]
    levels = [int(k) for k in levels]
    free = [j for j, k in enumerate(levels) if two_way and k < hold_from]
    # combo = (threshold per level, stay threshold per free level); a level's stay threshold
    # is its threshold unless it is free
    stay_at = [len(levels) + free.index(j) if j in free else j for j in range(len(levels))]
    grid = np.asarray(grid, dtype=np.float64)
    n_axes = len(levels) + len(free)
    # A row's forecast depends only on the thresholds that apply to its current state: per
    # group of rows with the same state now, the hits per state for every setting of those
    # (a table over their axes of the grid), summed over the groups by broadcasting.
    hits = np.zeros((len(grid),) * n_axes + (len(states),))
    for n in np.unique(now):
        rows = np.flatnonzero(now == n)
        used = sorted({stay_at[j] if n >= k else j for j, k in enumerate(levels)})
        table = np.zeros((len(grid),) * len(used) + (len(states),))
        for at in np.ndindex(*table.shape[:-1]):
            combo = np.zeros(n_axes)
            combo[used] = grid[list(at)]
            predicted = decide(probabilities[rows], now[rows], levels, combo[:len(levels)],
                               hold_from, combo[stay_at])
            table[at] = np.bincount(index[rows][predicted == y[rows]], minlength=len(states))
        shape = [len(grid) if axis in used else 1 for axis in range(n_axes)]
        hits = hits + table.reshape(*shape, len(states))
    recall = hits.reshape(-1, len(states)) / counts
    combos = np.column_stack([m.ravel() for m in np.meshgrid(*[grid] * n_axes, indexing="ij")])
    to_reference = (recall - reference).min(axis=1)
    to_goals = np.min([recall[:, i] - g for i, g in goal_index], axis=0) if goal_index else \
        np.zeros(len(combos))
    total = recall.sum(axis=1)
    first = -np.arange(len(combos))  # ties: the first combination of the grid
    keys = {"margin": (first, total, np.minimum(to_reference, to_goals)),
            "floor": (first, total, to_goals, np.minimum(to_reference, 0.0))}
    best: dict[str, tuple] = {}
    for objective in objectives:
        i = int(np.lexsort(keys[objective])[-1])
        best[objective] = (None, combos[i, :len(levels)], combos[i, stay_at], recall[i],
                           float(to_reference[i]), float(to_goals[i]))
    out = {}
    for objective, (_, thresholds, stay, recall, to_reference, to_goals) in best.items():
        out[objective] = Rule(thresholds, stay, {
            "worst_margin": min(to_reference, to_goals), "floor_margin": to_reference,
            "goal_margin": to_goals,
            "recall": dict(zip(states.tolist(), recall.tolist(), strict=True))})
    return out


def choose_thresholds(probabilities: np.ndarray, y: np.ndarray, now: np.ndarray,
                      levels: Sequence[int], hold_from: int, grid: Sequence[float],
                      goals: Mapping[int, float]) -> tuple[np.ndarray, dict]:
    """The thresholds (one per level, from ``grid``) that maximise the worst margin of all the
    warning's targets on these (held-out) rows: each state's recall over persistence's, and
    each level's recall over its goal in ``goals``; ties: the larger sum of recalls.
    Returns the thresholds and what they reach here."""
    y, now = np.asarray(y, dtype=np.int64), np.asarray(now, dtype=np.int64)
    states = np.unique(y)
    reference = _recalls(y, now, states)
    goal_index = [(int(np.flatnonzero(states == k)[0]), g) for k, g in goals.items()
                  if k in states]
    best, best_key, best_info = None, None, {}
    mesh = np.meshgrid(*[np.asarray(grid, dtype=np.float64)] * len(levels), indexing="ij")
    for combo in np.column_stack([m.ravel() for m in mesh]):
        recall = _recalls(y, decide(probabilities, now, levels, combo, hold_from), states)
        margins = [*(recall - reference), *(recall[i] - g for i, g in goal_index)]
        key = (min(margins), float(recall.sum()))
        if best_key is None or key > best_key:
            best, best_key = combo, key
            best_info = {"worst_margin": key[0],
                         "recall": dict(zip(states.tolist(), recall.tolist(), strict=True))}
    return best, best_info
