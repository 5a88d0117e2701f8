"""Turn continuous range readings into discrete integer states.

The discrete Bayesian network and the k-NN-on-states models need each sensor reading mapped to a
small number of intervals. ``Discretiser`` learns the cut points between those intervals with one
of four methods: "mdl" (Fayyad & Irani 1993 minimum-entropy partitioning with the MDL stopping
rule), "tree" (the split thresholds of a one-feature decision tree), "quantile" (equal-frequency
bins) or "fixed" (thresholds given by hand).

"mdl" and "tree" are supervised: they place cuts where the behaviour label changes. Evaluation
must therefore fit the discretiser on the training fold only (as a step of a scikit-learn
``Pipeline``, which refits it per fold). Cuts learned on all the data encode where the test labels
change, so a model scored on states cut that way is scored partly on its own answers. On a 9 Hz
log neighbouring rows are near-copies, so the folds should also be blocked in time.

Codes are ``np.searchsorted(cuts, x, side="right")``: the number of cut points <= x.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, OneToOneFeatureMixin, TransformerMixin
from sklearn.tree import DecisionTreeClassifier
from sklearn.utils.validation import check_is_fitted, validate_data

METHODS = ("mdl", "tree", "quantile", "fixed")
SUPERVISED = ("mdl", "tree")


# Mixins go left of BaseEstimator: with the other order sklearn's tags lose "transformer".
class Discretiser(OneToOneFeatureMixin, TransformerMixin, BaseEstimator):
    """Learn per-feature cut points and map readings to integer bin codes 0..n_bins_j-1."""

    def __init__(
        self,
        *,
        method: str = "mdl",
        max_bins: int = 8,
        n_bins: int = 4,
        thresholds: Mapping[str, Sequence[float]] | Sequence[Sequence[float]] | None = None,
        min_samples_leaf: int = 5,
        random_state: int | None = 0,
    ) -> None:
        self.method = method
        self.max_bins = max_bins
        self.n_bins = n_bins
        self.thresholds = thresholds
        self.min_samples_leaf = min_samples_leaf
        self.random_state = random_state

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.positive_only = True
        tags.target_tags.required = self.method in SUPERVISED
        tags.transformer_tags.preserves_dtype = []  # floats in, int64 state codes out
        return tags

    def fit(self, X: Any, y: Any = None) -> Discretiser:
        self._check_params()
        # Feature names and counts come from sklearn; finiteness is checked by us so the error
        # can say which column and row hold the bad reading.
        X = validate_data(self, X, reset=True, dtype=np.float64, ensure_all_finite=False)
        _check_readings(X, self._column_names(X.shape[1]))
        if self.method in SUPERVISED:
            codes, n_classes = _encode_labels(y, X.shape[0], self.method)
        if self.method == "mdl":
            cuts = [_mdl_cuts(X[:, j], codes, n_classes, self.max_bins) for j in range(X.shape[1])]
        elif self.method == "tree":
            cuts = [self._tree_cuts(X[:, [j]], codes) for j in range(X.shape[1])]
        elif self.method == "quantile":
            cuts = [_quantile_cuts(X[:, j], self.n_bins) for j in range(X.shape[1])]
        else:
            cuts = self._fixed_cuts(X.shape[1])
        self.cut_points_ = cuts
        self.n_bins_ = np.array([c.size + 1 for c in cuts], dtype=np.int64)
        return self

    def transform(self, X: Any) -> np.ndarray:
        check_is_fitted(self, "cut_points_")
        # reset=False makes sklearn reject a wrong column count ("X has 3 features, but
        # Discretiser is expecting 4") and renamed or reordered DataFrame columns.
        X = validate_data(self, X, reset=False, dtype=np.float64, ensure_all_finite=False)
        _check_readings(X, self._column_names(X.shape[1]))
        out = np.empty(X.shape, dtype=np.int64)
        for j, cuts in enumerate(self.cut_points_):
            out[:, j] = np.searchsorted(cuts, X[:, j], side="right")
        return out

    def state_labels(self, j: int) -> list[str]:
        """Interval labels for feature j, e.g. ["<0.875", "0.875-1.62", ">=1.62"] (metres)."""
        check_is_fitted(self, "cut_points_")
        cuts = self.cut_points_[j]
        if cuts.size == 0:
            return ["all"]
        text = _format_distinct(cuts)
        middle = [f"{lo}-{hi}" for lo, hi in zip(text[:-1], text[1:], strict=True)]
        return [f"<{text[0]}", *middle, f">={text[-1]}"]

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description of the fitted transformer (see ``from_dict``)."""
        check_is_fitted(self, "cut_points_")
        params = self.get_params()
        params["thresholds"] = _plain_thresholds(self.thresholds)
        names = getattr(self, "feature_names_in_", None)
        return {
            "method": self.method,
            "params": params,
            "n_features_in": int(self.n_features_in_),
            "feature_names": None if names is None else [str(n) for n in names],
            # repr of a Python float round-trips float64 exactly through JSON.
            "cut_points": [[float(c) for c in cuts] for cuts in self.cut_points_],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Discretiser:
        """Rebuild a fitted transformer from ``to_dict`` output, without refitting."""
        est = cls(**d["params"])
        cuts = [np.asarray(c, dtype=np.float64).reshape(-1) for c in d["cut_points"]]
        for j, c in enumerate(cuts):
            _check_increasing(c, f"cut_points[{j}]")
        if len(cuts) != d["n_features_in"]:
            raise ValueError(
                f"cut_points has {len(cuts)} features but n_features_in is {d['n_features_in']}"
            )
        est.cut_points_ = cuts
        est.n_bins_ = np.array([c.size + 1 for c in cuts], dtype=np.int64)
        est.n_features_in_ = int(d["n_features_in"])
        if d.get("feature_names") is not None:
            est.feature_names_in_ = np.asarray(d["feature_names"], dtype=object)
        return est

    # -- helpers -------------------------------------------------------------------------------

    def _check_params(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        for name, low in (("max_bins", 2), ("n_bins", 2), ("min_samples_leaf", 1)):
            value = getattr(self, name)
            if not _is_int(value) or value < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
        if self.random_state is not None and not _is_int(self.random_state):
            raise ValueError(f"random_state must be an integer or None, got {self.random_state!r}")
        if self.method == "fixed" and self.thresholds is None:
            raise ValueError("method='fixed' needs thresholds (a dict by column name or a list)")

    def _column_names(self, n_features: int) -> list[str]:
        names = getattr(self, "feature_names_in_", None)
        if names is not None and len(names) == n_features:
            return [str(n) for n in names]
        return [f"x{j}" for j in range(n_features)]

    def _tree_cuts(self, x: np.ndarray, codes: np.ndarray) -> np.ndarray:
        tree = DecisionTreeClassifier(
            max_leaf_nodes=self.max_bins,
            min_samples_leaf=self.min_samples_leaf,
            random_state=self.random_state,
        ).fit(x, codes)
        internal = tree.tree_.feature >= 0  # leaves carry feature == -2
        return np.unique(tree.tree_.threshold[internal]).astype(np.float64)

    def _fixed_cuts(self, n_features: int) -> list[np.ndarray]:
        names = getattr(self, "feature_names_in_", None)
        if isinstance(self.thresholds, Mapping):
            if names is None:
                raise ValueError(
                    "thresholds is a dict by column name, but X has no column names; "
                    "pass a DataFrame or give thresholds as a list in column order"
                )
            keys = {str(k) for k in self.thresholds}
            missing = [n for n in names if n not in keys]
            unknown = sorted(keys.difference(str(n) for n in names))
            if missing or unknown:
                raise ValueError(
                    f"thresholds keys must match the columns {list(names)}: "
                    f"missing {missing}, unknown {unknown}"
                )
            by_name = {str(k): v for k, v in self.thresholds.items()}
            raw = [by_name[n] for n in names]
        else:
            raw = list(self.thresholds)
            if len(raw) != n_features:
                raise ValueError(f"thresholds has {len(raw)} lists but X has {n_features} columns")
        labels = self._column_names(n_features)
        cuts = [np.asarray(t, dtype=np.float64).reshape(-1) for t in raw]
        for label, c in zip(labels, cuts, strict=True):
            _check_increasing(c, f"thresholds for column {label!r}")
        return cuts


def _is_int(value: Any) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _check_readings(X: np.ndarray, names: list[str]) -> None:
    # The wording keeps sklearn's phrases ("NaN", "Negative values in data") so its common
    # estimator checks recognise these as deliberate input errors.
    for bad, rule in (
        (~np.isfinite(X), "readings must be finite (no NaN or inf)"),
        (X < 0, "Negative values in data: readings must be >= 0"),
    ):
        if not bad.any():
            continue
        rows, cols = np.nonzero(bad)
        row, col = int(rows[0]), int(cols[0])
        more = f" ({rows.size - 1} more such values)" if rows.size > 1 else ""
        raise ValueError(
            f"{rule}; column {names[col]!r} (index {col}) has {float(X[row, col])!r} "
            f"at row {row}{more}"
        )


def _check_increasing(cuts: np.ndarray, what: str) -> None:
    if not np.isfinite(cuts).all():
        raise ValueError(f"{what} must be finite, got {cuts.tolist()}")
    if cuts.size > 1 and not (np.diff(cuts) > 0).all():
        raise ValueError(f"{what} must be sorted strictly increasing, got {cuts.tolist()}")


def _encode_labels(y: Any, n_samples: int, method: str) -> tuple[np.ndarray, int]:
    if y is None:
        raise ValueError(
            f"Discretiser with method={method!r} requires y to be passed, but the target y is None"
        )
    if isinstance(y, pd.DataFrame):
        raise ValueError(f"y must be one-dimensional, got a DataFrame of shape {y.shape}")
    if pd.isna(np.asarray(y, dtype=object)).any():
        raise ValueError("y contains missing labels")
    # pandas 3 strings are Arrow-backed; sklearn indexing rejects those arrays.
    labels = np.asarray(y.to_numpy(dtype=str)) if hasattr(y, "to_numpy") else np.asarray(y)
    if labels.ndim != 1:
        raise ValueError(f"y must be one-dimensional, got shape {labels.shape}")
    if labels.shape[0] != n_samples:
        raise ValueError(f"y has {labels.shape[0]} labels but X has {n_samples} rows")
    classes, codes = np.unique(labels, return_inverse=True)
    return codes.astype(np.intp), classes.size


def _entropy(counts: np.ndarray) -> np.ndarray:
    """Class entropy in bits of each row of a (..., k) count array."""
    n = counts.sum(axis=-1)
    c_log_c = np.where(counts > 0, counts * np.log2(np.where(counts > 0, counts, 1)), 0.0)
    safe_n = np.where(n > 0, n, 1)
    return np.log2(safe_n) - c_log_c.sum(axis=-1) / safe_n


def _mdl_cuts(x: np.ndarray, codes: np.ndarray, n_classes: int, max_bins: int) -> np.ndarray:
    order = np.argsort(x, kind="stable")
    xs = x[order]
    # cum[i] = class counts of the i smallest values, so any interval's counts are a difference.
    cum = np.zeros((xs.size + 1, n_classes), dtype=np.int64)
    np.cumsum(np.eye(n_classes, dtype=np.int64)[codes[order]], axis=0, out=cum[1:])
    # A cut may only fall between distinct values: tied readings cannot be told apart.
    boundaries = np.flatnonzero(xs[1:] != xs[:-1]) + 1

    def best_split(lo: int, hi: int) -> tuple[float, int] | None:
        first, stop = np.searchsorted(boundaries, [lo + 1, hi], side="left")
        cand = boundaries[first:stop]
        if cand.size == 0:
            return None
        n = hi - lo
        total = cum[hi] - cum[lo]
        left = cum[cand] - cum[lo]
        right = total - left
        ent_l, ent_r = _entropy(left), _entropy(right)
        weighted = ((cand - lo) * ent_l + (hi - cand) * ent_r) / n
        b = int(np.argmin(weighted))
        ent_s = float(_entropy(total))
        gain = ent_s - float(weighted[b])
        k, k1, k2 = (int(np.count_nonzero(c)) for c in (total, left[b], right[b]))
        delta = math.log2(3**k - 2) - (k * ent_s - k1 * ent_l[b] - k2 * ent_r[b])
        if gain <= (math.log2(n - 1) + delta) / n:
            return None
        # n * gain is the drop in total class information over the whole training set, so under
        # a max_bins cap the split that explains the most samples goes first.
        return n * gain, int(cand[b])

    heap: list[tuple[float, int, int, int]] = []

    def push(lo: int, hi: int) -> None:
        found = best_split(lo, hi)
        if found is not None:
            heapq.heappush(heap, (-found[0], found[1], lo, hi))

    push(0, xs.size)
    cut_at: list[int] = []
    # Without the cap this accepts exactly the splits of Fayyad & Irani's recursion.
    while heap and len(cut_at) + 1 < max_bins:
        _, i, lo, hi = heapq.heappop(heap)
        cut_at.append(i)
        push(lo, i)
        push(i, hi)
    idx = np.sort(np.asarray(cut_at, dtype=np.intp))
    return (xs[idx - 1] + xs[idx]) / 2.0


def _quantile_cuts(x: np.ndarray, n_bins: int) -> np.ndarray:
    cuts = np.unique(np.quantile(x, np.linspace(0.0, 1.0, n_bins + 1)[1:-1]))
    # A cut at the minimum would leave bin 0 empty (codes count cuts <= x); many ties at the
    # low end, or a column of one value, produce that.
    return cuts[cuts > x.min()].astype(np.float64)


def _format_distinct(cuts: np.ndarray) -> list[str]:
    # 3 significant digits reads well in metres, but two close cuts must not print the same.
    for digits in range(3, 18):
        text = [f"{c:.{digits}g}" for c in cuts]
        if len(set(text)) == len(text):
            return text
    return [repr(float(c)) for c in cuts]


def _plain_thresholds(thresholds: Any) -> Any:
    if thresholds is None:
        return None
    if isinstance(thresholds, Mapping):
        return {str(k): [float(v) for v in np.ravel(t)] for k, t in thresholds.items()}
    return [[float(v) for v in np.ravel(t)] for t in thresholds]
