"""Coarse coding of a sonar ring: the nearest echo over each arc of sensors.

A model that sees 24 correlated readings needs far more data than one that sees "how far is the
nearest thing in front, to the left, ...". Taking the minimum over an arc is what the published
simplified distances of the UCI log did; the default arcs (1-based sensor numbers) reproduce that
file exactly, row for row.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted

#: Arcs that reproduce the published 4-sensor file (checked against it in the tests).
UCI_ARCS: dict[str, list[int]] = {
    "SD_front": [11, 12, 13, 14, 15],
    "SD_left": [18, 19, 20],
    "SD_right": [5, 6, 7, 8, 9],
    "SD_back": [23, 24],
}


def validate_arcs(arcs: Mapping[str, Sequence[int]], n_sensors: int) -> None:
    """Raise ValueError naming the arc if it is empty or names a sensor outside 1..n_sensors."""
    if not arcs:
        raise ValueError("no arcs given")
    for name, sensors in arcs.items():
        if len(sensors) == 0:
            raise ValueError(f"arc {name!r} has no sensors")
        bad = [s for s in sensors if isinstance(s, bool | np.bool_)
               or not (isinstance(s, int | np.integer) and 1 <= s <= n_sensors)]
        if bad:
            raise ValueError(
                f"arc {name!r} names sensors {bad}; sensors are numbered 1..{n_sensors}"
            )


def arc_minima(readings: np.ndarray, arcs: Mapping[str, Sequence[int]]) -> np.ndarray:
    """Minimum reading over each arc: (n, n_sensors) -> (n, len(arcs)), arcs in mapping order."""
    readings = np.asarray(readings, dtype=np.float64)
    if readings.ndim != 2:
        raise ValueError(f"readings must be 2-D (samples x sensors), got shape {readings.shape}")
    validate_arcs(arcs, readings.shape[1])
    return np.column_stack(
        [readings[:, np.asarray(sensors) - 1].min(axis=1) for sensors in arcs.values()]
    )


class ArcCoarseCoder(TransformerMixin, BaseEstimator):
    """scikit-learn transformer form of ``arc_minima``, for use inside model pipelines."""

    def __init__(self, arcs: Mapping[str, Sequence[int]] | None = None):
        self.arcs = arcs

    @staticmethod
    def _as_matrix(X) -> np.ndarray:
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2:
            raise ValueError(f"X must be 2-D (samples x sensors), got shape {X.shape}")
        return X

    def fit(self, X, y=None) -> ArcCoarseCoder:
        X = self._as_matrix(X)
        arcs = dict(self.arcs) if self.arcs is not None else dict(UCI_ARCS)
        validate_arcs(arcs, X.shape[1])
        self.arcs_ = arcs
        self.n_features_in_ = X.shape[1]
        return self

    def transform(self, X) -> np.ndarray:
        check_is_fitted(self, "arcs_")
        X = self._as_matrix(X)
        if X.shape[1] != self.n_features_in_:
            raise ValueError(f"expected {self.n_features_in_} sensor columns, got {X.shape[1]}")
        return arc_minima(X, self.arcs_)

    def get_feature_names_out(self, input_features=None) -> np.ndarray:
        check_is_fitted(self, "arcs_")
        return np.asarray(list(self.arcs_), dtype=object)
