"""Danger state of a scan from two per-side classifiers.

The scan's danger state is the more dangerous of its left and right states, and each side's
state depends only on what that side sees. So one model per side (seeing only that side's
features) is learned, and the scan state is fused from them: by taking the more dangerous
prediction ("max"), or by a meta-classifier on the side models' class probabilities
("stacked"), trained on out-of-fold predictions so it never sees a side model's answers on its
own training data.

The out-of-fold predictions come from inner folds. Contiguous blocks of the whole table
(``inner_groups=None``) put a state that occurs in one stretch of one log (all 38 terminal scans
of the real logs lie in 0.48 s of one log) into a single inner block: the inner side models never
see it, so the meta-classifier learns that state from features that say "safe", and class
balancing then labels thousands of safe scans with it. ``inner_groups`` names a column of X (the
log): the inner folds are then blocked per log, as the outer folds are, so every inner training
set holds part of every log.

States are ordered integers (0 not in view ... 4 terminal); ``fit`` takes ``Y`` with three
columns: left state, right state, scan state.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import KFold
from sklearn.utils.validation import check_is_fitted

from pipeline.evaluation.splits import blocked_kfold_per_log

N_STATES = 5


def state_labels(states: np.ndarray) -> np.ndarray:
    """Integer states as class labels "s0".."s4". Not "0".."4": scikit-learn 1.9's balanced
    class weights in random forests turn numeric strings into ints and then fail to find them."""
    return np.char.add("s", np.asarray(states, dtype=int).astype(str))


def label_states(labels: np.ndarray) -> np.ndarray:
    return np.char.lstrip(np.asarray(labels, dtype=str), "s").astype(int)


def _proba_over_states(model, X: pd.DataFrame) -> np.ndarray:
    """Class probabilities in columns 0..N_STATES-1 (a side model only knows states it saw)."""
    proba = model.predict_proba(X)
    out = np.zeros((len(X), N_STATES))
    out[:, label_states(model.classes_)] = proba
    return out


class SideFusionClassifier(ClassifierMixin, BaseEstimator):
    def __init__(self, side_model: BaseEstimator, left_features: Sequence[str],
                 right_features: Sequence[str], fusion: str = "max", inner_folds: int = 3,
                 random_state: int = 0, inner_groups: str | None = None,
                 inner_time: str = "t", inner_gap: int = 0):
        self.side_model = side_model
        self.left_features = left_features
        self.right_features = right_features
        self.fusion = fusion
        self.inner_folds = inner_folds
        self.random_state = random_state
        self.inner_groups = inner_groups
        self.inner_time = inner_time
        self.inner_gap = inner_gap

    def _inner_splits(self, X: pd.DataFrame) -> list[tuple[np.ndarray, np.ndarray]]:
        if self.inner_groups is None:
            return list(KFold(self.inner_folds).split(X))  # contiguous blocks of the table
        for column in (self.inner_groups, self.inner_time):
            if column not in X.columns:
                raise ValueError(f"inner folds per {self.inner_groups!r}: X has no column "
                                 f"{column!r}")
        return blocked_kfold_per_log(X[self.inner_groups].to_numpy(),
                                     X[self.inner_time].to_numpy(), self.inner_folds,
                                     self.inner_gap)

    def _side_inputs(self, X: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
        # Same column names for both sides, so one side model reads either side.
        names = [f"f{i}" for i in range(len(self.left_features))]
        left = X[list(self.left_features)].set_axis(names, axis=1)
        right = X[list(self.right_features)].set_axis(names, axis=1)
        return left, right

    def fit(self, X: pd.DataFrame, Y) -> SideFusionClassifier:
        if self.fusion not in ("max", "stacked"):
            raise ValueError(f"fusion must be 'max' or 'stacked', got {self.fusion!r}")
        if len(self.left_features) != len(self.right_features):
            raise ValueError("left and right sides need the same number of features")
        Y = np.asarray(Y, dtype=int)
        if Y.ndim != 2 or Y.shape[1] != 3 or len(Y) != len(X):
            raise ValueError(f"Y must be (n, 3): left, right, scan states; got {Y.shape}")
        left, right = self._side_inputs(X)
        self.left_model_ = clone(self.side_model).fit(left, state_labels(Y[:, 0]))
        self.right_model_ = clone(self.side_model).fit(right, state_labels(Y[:, 1]))
        if self.fusion == "stacked":
            meta_X = np.zeros((len(X), 2 * N_STATES))
            for train, test in self._inner_splits(X):
                for j, (side, y) in enumerate(((left, Y[:, 0]), (right, Y[:, 1]))):
                    model = clone(self.side_model).fit(side.iloc[train], state_labels(y[train]))
                    meta_X[test, j * N_STATES:(j + 1) * N_STATES] = \
                        _proba_over_states(model, side.iloc[test])
            self.meta_model_ = LogisticRegression(class_weight="balanced", max_iter=2000,
                                                  random_state=self.random_state)
            self.meta_model_.fit(meta_X, Y[:, 2])
        self.classes_ = np.arange(N_STATES)
        return self

    def side_proba(self, X: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
        check_is_fitted(self, "left_model_")
        left, right = self._side_inputs(X)
        return _proba_over_states(self.left_model_, left), \
            _proba_over_states(self.right_model_, right)

    def predict_sides(self, X: pd.DataFrame) -> np.ndarray:
        left, right = self._side_inputs(X)
        return np.column_stack([label_states(self.left_model_.predict(left)),
                                label_states(self.right_model_.predict(right))])

    def predict_proba(self, X: pd.DataFrame) -> np.ndarray:
        p_left, p_right = self.side_proba(X)
        if self.fusion == "stacked":
            out = np.zeros((len(X), N_STATES))
            out[:, self.meta_model_.classes_] = self.meta_model_.predict_proba(
                np.hstack([p_left, p_right]))
            return out
        # P(max(L, R) <= s) = P(L <= s) P(R <= s), the sides taken as independent.
        cdf = np.cumsum(p_left, axis=1) * np.cumsum(p_right, axis=1)
        return np.diff(cdf, axis=1, prepend=0.0)

    def predict(self, X: pd.DataFrame) -> np.ndarray:
        if self.fusion == "max":
            return self.predict_sides(X).max(axis=1)
        return np.argmax(self.predict_proba(X), axis=1)
