"""A classifier together with the feature steps it was trained with.

Every step that learns from data (scaling, supervised cut points) is fitted inside ``fit``, so
when cross-validation fits a ``SensorModel`` on a training fold nothing is learned from the test
fold: the cut points and the scaler are part of the model and travel with it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from pipeline.features.coarse_coding import ArcCoarseCoder


def _labels(y) -> np.ndarray:
    return np.asarray(y.to_numpy(dtype=str) if hasattr(y, "to_numpy") else y, dtype=str)


class SensorModel(ClassifierMixin, BaseEstimator):
    """Readings -> [arc coarse coding] -> [scaling] -> [discretisation] -> classifier.

    ``ignore_features`` names features the classifier must not use: a classifier with an
    ``evidence`` parameter (the Bayesian network) keeps them in its structure and answers
    without them; any other classifier simply does not see those columns.
    """

    def __init__(
        self,
        estimator: BaseEstimator,
        coarse_arcs: Mapping[str, Sequence[int]] | None = None,
        scale: bool = False,
        discretiser: BaseEstimator | None = None,
        ignore_features: Sequence[str] = (),
    ):
        self.estimator = estimator
        self.coarse_arcs = coarse_arcs
        self.scale = scale
        self.discretiser = discretiser
        self.ignore_features = ignore_features

    def _features(self, X, fitting: bool, y=None) -> tuple[np.ndarray, list[str]]:
        if isinstance(X, pd.DataFrame):
            names = [str(c) for c in X.columns]
            values = X.to_numpy(dtype=np.float64)
        else:
            values = np.asarray(X, dtype=np.float64)
            names = [f"x{i}" for i in range(values.shape[1])]
        if fitting:
            self.feature_names_in_ = np.asarray(names, dtype=object)
            self.n_features_in_ = values.shape[1]
            self.coder_ = ArcCoarseCoder(self.coarse_arcs).fit(values) if self.coarse_arcs else None
        elif values.shape[1] != self.n_features_in_:
            raise ValueError(f"expected {self.n_features_in_} features, got {values.shape[1]}")
        if self.coder_ is not None:
            values, names = self.coder_.transform(values), list(self.coder_.arcs_)
        if fitting:
            self.scaler_ = StandardScaler().fit(values) if self.scale else None
        if self.scaler_ is not None:
            values = self.scaler_.transform(values)
        if fitting:
            self.discretiser_ = clone(self.discretiser).fit(values, y) if self.discretiser else None
        if self.discretiser_ is not None:
            values = self.discretiser_.transform(values)
        return values, names

    def _estimator_input(self, values: np.ndarray, names: list[str]) -> pd.DataFrame:
        frame = pd.DataFrame(values, columns=names)
        if not self.uses_evidence_:
            frame = frame.drop(columns=[n for n in self.ignore_features if n in names])
        return frame

    def fit(self, X, y) -> SensorModel:
        y = _labels(y)
        values, names = self._features(X, fitting=True, y=y)
        unknown = [n for n in self.ignore_features if n not in names]
        if unknown:
            raise ValueError(f"ignore_features {unknown} are not among the features {names}")
        self.model_feature_names_ = names
        estimator = clone(self.estimator)
        params = estimator.get_params(deep=False)
        self.uses_evidence_ = "evidence" in params
        if self.uses_evidence_:
            estimator.set_params(evidence=[n for n in names if n not in self.ignore_features])
        if "n_states" in params and self.discretiser_ is not None:
            estimator.set_params(n_states=[int(k) for k in self.discretiser_.n_bins_])
        self.estimator_ = estimator.fit(self._estimator_input(values, names), y)
        self.classes_ = self.estimator_.classes_
        return self

    def transform_features(self, X) -> pd.DataFrame:
        """The inputs exactly as the classifier sees them (codes, scaled or raw values)."""
        check_is_fitted(self, "estimator_")
        values, names = self._features(X, fitting=False)
        return self._estimator_input(values, names)

    def predict_proba(self, X) -> np.ndarray:
        return self.estimator_.predict_proba(self.transform_features(X))

    def predict(self, X) -> np.ndarray:
        return self.estimator_.predict(self.transform_features(X))

    def predict_with_belief(self, X) -> tuple[np.ndarray, np.ndarray]:
        """Predicted action and the model's belief in it (probability of the chosen class)."""
        features = self.transform_features(X)
        predicted = np.asarray(self.estimator_.predict(features), dtype=str)
        proba = self.estimator_.predict_proba(features)
        column = np.searchsorted(np.asarray(self.classes_, dtype=str), predicted)
        return predicted, proba[np.arange(len(predicted)), column]
