"""Fitted models rebuilt from their stored form (JSON / NPZ), ready to ``predict``.

The fit stages store every model without pickle; replay stages (and users) load them back here.
Each loaded model takes a DataFrame of raw readings named as in training and returns actions.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipeline.features.coarse_coding import arc_minima
from pipeline.features.discretise import Discretiser
from pipeline.models.bayesnet import BayesNetClassifier
from pipeline.models.kth_set_knn import KthSetKNN


class _CodeMemo:
    """Predictions memoised by discrete state: a controller asks about the same few states over
    and over (at most the product of the bin counts), so each is computed once."""

    def __init__(self, predict_codes):
        self.predict_codes = predict_codes
        self.cache: dict[bytes, str] = {}

    def __call__(self, codes: np.ndarray) -> np.ndarray:
        # A dict lookup per row: a controller asks about tens of robots a step, for which
        # this is ~10x faster than np.unique over rows.
        codes = np.ascontiguousarray(codes, dtype=np.int64)
        keys = [row.tobytes() for row in codes]
        missing: dict[bytes, int] = {}
        for i, key in enumerate(keys):
            if key not in self.cache and key not in missing:
                missing[key] = i
        if missing:
            rows = codes[list(missing.values())]
            for key, action in zip(missing, self.predict_codes(rows), strict=True):
                self.cache[key] = str(action)
        return np.asarray([self.cache[key] for key in keys], dtype=object)


class MemoisedSensorModel:
    """A fitted :class:`~pipeline.models.sensor_model.SensorModel` whose classifier reads
    discrete codes, answering controllers through a memo keyed by the code row: the DAgger
    k-NN votes over tens of thousands of samples, but a robot keeps asking about the same few
    hundred states. The answers are the model's own (the classifier sees only the codes, and
    its prediction for a row does not depend on the other rows of the batch)."""

    def __init__(self, model: Any):
        self.model = model
        self.classes_ = model.classes_
        self._memo = _CodeMemo(self._predict_codes)
        self._columns = list(model.transform_features(pd.DataFrame(
            np.zeros((1, model.n_features_in_)), columns=list(model.feature_names_in_))).columns)
        # Raw readings straight to codes (the discretiser's own searchsorted) when nothing
        # comes between them; with coarse coding or scaling the model's own steps run.
        names = list(model.model_feature_names_)
        self._direct = model.coder_ is None and model.scaler_ is None
        self._keep = [names.index(c) for c in self._columns]

    def _predict_codes(self, codes: np.ndarray) -> np.ndarray:
        return self.model.estimator_.predict(pd.DataFrame(codes, columns=self._columns))

    def predict_array(self, values: np.ndarray, columns) -> np.ndarray:
        """Fast path for controllers: raw readings (n, p) in ``columns`` order."""
        if not self._direct:
            frame = self.model.transform_features(pd.DataFrame(values, columns=list(columns)))
            return self._memo(frame.to_numpy())
        _check_columns(columns, self.model.feature_names_in_)
        values = np.asarray(values, dtype=np.float64)
        if not np.isfinite(values).all():
            raise ValueError("readings must be finite (the controller maps no echo to a range)")
        return self._memo(_codes(values, self.model.discretiser_.cut_points_, self._keep))

    def predict(self, X: pd.DataFrame) -> np.ndarray:
        return self.model.predict(X)

    def predict_proba(self, X: pd.DataFrame) -> np.ndarray:
        return self.model.predict_proba(X)


def memoised(model: Any) -> Any:
    """``model`` behind a :class:`MemoisedSensorModel` when its classifier reads discrete
    codes (a fitted SensorModel with a discretiser), else ``model`` itself."""
    if getattr(model, "discretiser_", None) is None or not hasattr(model, "estimator_"):
        return model
    return MemoisedSensorModel(model)


def _codes(values: np.ndarray, cut_points, columns=None) -> np.ndarray:
    """Raw readings to state codes as ``Discretiser.transform`` computes them (without its
    per-call validation); ``columns``: the columns kept, in order (default: all)."""
    keep = range(len(cut_points)) if columns is None else columns
    return np.column_stack([np.searchsorted(cut_points[j], values[:, j], side="right")
                            for j in keep])


def _check_columns(columns, expected) -> None:
    if list(columns) != list(expected):
        raise ValueError(f"columns {list(columns)} differ from the model's {list(expected)}")


class StoredBayesNet:
    """A network from the fit_bayesnet stage: cut points, then the compiled posterior table."""

    def __init__(self, entry: Mapping[str, Any]):
        self.discretiser = Discretiser.from_dict(entry["discretiser"])
        self.network = BayesNetClassifier.from_dict(entry["model"])
        self.feature_names = [str(n) for n in self.network.feature_names_in_]
        self._memo = _CodeMemo(lambda codes: self.network.predict(
            pd.DataFrame(codes, columns=self.feature_names)))

    def predict_array(self, values: np.ndarray, columns) -> np.ndarray:
        """Fast path for controllers: raw readings (n, p) in ``columns`` order."""
        _check_columns(columns, self.feature_names)
        return self._memo(_codes(values, self.discretiser.cut_points_))

    def predict_proba(self, X: pd.DataFrame) -> np.ndarray:
        codes = self.discretiser.transform(X[self.feature_names])
        return self.network.predict_proba(pd.DataFrame(codes, columns=self.feature_names))

    def predict(self, X: pd.DataFrame) -> np.ndarray:
        proba = self.predict_proba(X)
        return np.asarray(self.network.classes_)[np.argmax(proba, axis=1)]


class StoredKnn:
    """A k-th-set k-NN from the fit_knn stage, with its coarse coding, scaler and cut points."""

    def __init__(self, meta: Mapping[str, Any], npz: str | Path):
        self.features_in = list(meta["features_in"])
        self.model_features = list(meta["model_features"])
        self.arcs = meta.get("coarse_arcs")
        scaler = meta.get("scaler")
        self.mean = np.asarray(scaler["mean"]) if scaler else None
        self.scale = np.asarray(scaler["scale"]) if scaler else None
        self.discretiser = Discretiser.from_dict(meta["discretiser"]) \
            if meta.get("discretiser") else None
        self.knn = KthSetKNN.from_npz(npz)
        # The codes are built here in the model's column order: no per-step validation.
        self._memo = _CodeMemo(lambda codes: self.knn.predict_unchecked(codes))

    def predict_array(self, values: np.ndarray, columns) -> np.ndarray:
        """Fast path for controllers: raw readings (n, p) in ``columns`` order."""
        _check_columns(columns, self.features_in)
        if self.arcs:
            values = arc_minima(values, self.arcs)
        if self.mean is not None:
            values = (values - self.mean) / self.scale
        if self.discretiser is None:
            return self.knn.predict(pd.DataFrame(values, columns=self.model_features))
        return self._memo(_codes(values, self.discretiser.cut_points_))

    def _inputs(self, X: pd.DataFrame) -> pd.DataFrame:
        values = X[self.features_in].to_numpy(dtype=np.float64)
        if self.arcs:
            values = arc_minima(values, self.arcs)
        if self.mean is not None:
            values = (values - self.mean) / self.scale
        if self.discretiser is not None:
            values = self.discretiser.transform(values).astype(np.float64)
        return pd.DataFrame(values, columns=self.model_features)

    def predict(self, X: pd.DataFrame) -> np.ndarray:
        return self.knn.predict(self._inputs(X))

    def predict_proba(self, X: pd.DataFrame) -> np.ndarray:
        return self.knn.predict_proba(self._inputs(X))
