"""k-th *set* nearest-neighbour classifier.

The method (from a robot-navigation study) differs from textbook k-NN in what a "neighbour" is.
Textbook k-NN takes the k nearest *samples*; when several samples sit at exactly the same
distance from the query, which of them make the cut depends on the order of the training set,
so the vote is arbitrary.  Here the neighbourhood is built from *distinct distance values*:

1. Euclidean distance from the query to every training sample, over all columns of X.
2. Take the ``s = n_sets`` smallest distinct distances and put ALL training samples at those
   distances into the neighbourhood (the "k-th set": every sample in sets 1..s).
3. Majority vote.  If the top classes tie, grow ``s`` by ``tie_step`` and vote again, until the
   tie breaks or every distinct distance is in use.  A tie that survives that is resolved in
   favour of the tied class that comes first in ``classes_`` (sorted labels) - deterministic,
   and the same rule ``numpy.argmax`` applies.

Why sets: sonar readings are logged in millimetres (3 decimals) and neighbouring 9 Hz samples
are near-duplicates, so many training samples are at *identical* distances from a query; on
discretised integer features ties are the norm.  Counting samples would cut through a group of
equidistant samples at an arbitrary index; counting distance values treats them all alike.

Equal distances.  Two distances are "equal" when they agree to within ``distance_tol``,
relative: a set anchored at distance ``d`` holds every sample with distance ``<= d * (1 + tol)``.
The tolerance absorbs float rounding only: 1.688 - 1.687 and 1.689 - 1.688 differ in the 13th
significant digit, while real differences between 3-decimal readings are far above 1e-9.

Exact distances.  Squared distances are accumulated feature by feature from exact differences
``(q - x) ** 2`` in float64, never via ``|q|^2 + |x|^2 - 2 q.x``.  The Gram form has an
absolute error of about ``eps * |x|^2``: for readings of ~2 m over 4 features that is ~4e-15 on a
squared distance that can be 1e-6 (1 mm apart), a relative error of several 1e-9 - the size of
the tolerance - so ties would be split or merged at random.  The difference form costs one
vectorised pass over a (chunk x n_train) block per feature; no Python loop runs per sample.

Speed.  Queries are processed in chunks of ``chunk_size`` rows.  The first ``n_sets`` sets and
the vote are fully vectorised over the chunk; only rows whose vote is tied enter the
tie-growing loop, which is itself vectorised over those rows (one iteration per growth step).
"""

from __future__ import annotations

import json
import numbers
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Self

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

# Bump when the npz layout changes, so old files fail loudly instead of loading wrongly.
_NPZ_FORMAT = 1
# Default distance block: 2**16 float64 values (512 KB); with the two temporaries the loop
# touches ~1.5 MB, inside a typical L2 cache.  Measured here (4,911 training rows): 13-row
# blocks predict ~2x faster than 512-row blocks, which stream 20 MB arrays through memory.
_BLOCK_ELEMENTS = 2**16


def _as_label_array(y: Any) -> np.ndarray:
    """Labels as a plain numpy array (pandas 3 strings are Arrow-backed; sklearn rejects them)."""
    if not hasattr(y, "to_numpy"):
        return np.asarray(y)
    try:
        kind = np.dtype(y.dtype).kind
    except TypeError:  # pandas extension dtypes: Arrow strings, categoricals, nullable ints
        kind = "O"
    if kind in "biuf":
        # Numeric labels stay numeric: as strings, predictions ("1") would not match the
        # caller's y (1) when scored.
        return np.asarray(y.to_numpy())
    return np.asarray(y.to_numpy(dtype=str))


class KthSetKNN(ClassifierMixin, BaseEstimator):
    """Nearest-neighbour classifier whose neighbourhood is the first ``n_sets`` distance sets.

    Parameters
    ----------
    n_sets : int, default 1
        Number of smallest distinct distance values whose samples form the neighbourhood.
    tie_step : int, default 1
        How many more distance sets to add each time the vote is tied.
    distance_tol : float, default 1e-9
        Relative tolerance under which two distances count as equal (float rounding only).
    balance : bool, default False
        Undersample every class at fit time to the smallest class count.
    random_state : int or None, default 0
        Seed for ``np.random.default_rng`` used by ``balance``.
    chunk_size : int or None, default None
        Query rows per distance block (memory about ``chunk_size * n_train * 8`` bytes, x3).
        None picks ``2**16 // n_train`` rows (at least 1), so a block stays in the L2 cache.

    Attributes
    ----------
    classes_ : ndarray of sorted unique labels; ``predict_proba`` columns follow this order.
    X_fit_, y_fit_ : the (possibly balanced) training set, in original time order.
    class_counts_ : samples per class in ``X_fit_`` (after balancing), aligned with ``classes_``.
    n_samples_fit_, n_features_in_ : sizes of the fitted training set.
    """

    def __init__(
        self,
        n_sets: int = 1,
        tie_step: int = 1,
        distance_tol: float = 1e-9,
        balance: bool = False,
        random_state: int | None = 0,
        chunk_size: int | None = None,
    ) -> None:
        self.n_sets = n_sets
        self.tie_step = tie_step
        self.distance_tol = distance_tol
        self.balance = balance
        self.random_state = random_state
        self.chunk_size = chunk_size

    # ------------------------------------------------------------------ fitting
    def _validate_params(self) -> None:
        for name in ("n_sets", "tie_step", "chunk_size"):
            value = getattr(self, name)
            if name == "chunk_size" and value is None:
                continue
            if not isinstance(value, numbers.Integral) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        tol = self.distance_tol
        if not isinstance(tol, numbers.Real) or not np.isfinite(tol) or tol < 0:
            raise ValueError(f"distance_tol must be a finite number >= 0, got {tol!r}")
        if not isinstance(self.balance, bool | np.bool_):
            raise ValueError(f"balance must be a bool, got {self.balance!r}")
        rs = self.random_state
        if rs is not None and (not isinstance(rs, numbers.Integral) or isinstance(rs, bool)):
            raise ValueError(f"random_state must be an int or None, got {rs!r}")

    def fit(self, X: Any, y: Any) -> Self:
        """Store the training set (balanced first if ``balance=True``)."""
        self._validate_params()
        X, y = validate_data(self, X, _as_label_array(y), dtype=np.float64)
        check_classification_targets(y)
        if y.dtype == object and np.array_equal(y.astype(str), y):
            # Object arrays holding only str become a fixed-width str dtype, which npz can
            # store without pickle; other object labels (e.g. boxed ints) are left as they are.
            y = y.astype(str)
        classes = np.unique(y)
        if self.balance:
            keep = self._balanced_indices(y, classes)
            X, y = X[keep], y[keep]
        self._set_fitted_state(X, y, classes)
        return self

    def _balanced_indices(self, y: np.ndarray, classes: np.ndarray) -> np.ndarray:
        rng = np.random.default_rng(self.random_state)
        per_class = [np.flatnonzero(y == c) for c in classes]
        n_min = min(len(idx) for idx in per_class)
        chosen = [rng.choice(idx, size=n_min, replace=False) for idx in per_class]
        # Sorting keeps the training set in time order, which keeps index ties reproducible.
        return np.sort(np.concatenate(chosen))

    def _set_fitted_state(self, X: np.ndarray, y: np.ndarray, classes: np.ndarray) -> None:
        self.X_fit_ = np.ascontiguousarray(X, dtype=np.float64)
        self.y_fit_ = y
        self.classes_ = classes
        codes = np.searchsorted(classes, y)
        self.class_counts_ = np.bincount(codes, minlength=len(classes))
        self.n_samples_fit_ = int(X.shape[0])
        # One-hot labels turn "count votes inside a boolean mask" into one matrix product.
        self._onehot_ = np.zeros((len(y), len(classes)), dtype=np.float64)
        self._onehot_[np.arange(len(y)), codes] = 1.0

    # --------------------------------------------------------------- prediction
    def predict(self, X: Any) -> np.ndarray:
        """Majority label of each row's final neighbourhood (ties: first in ``classes_``)."""
        counts = self._vote_counts(X)
        return self.classes_[np.argmax(counts, axis=1)]

    def predict_proba(self, X: Any) -> np.ndarray:
        """Vote shares in the final neighbourhood; columns in ``classes_`` order."""
        counts = self._vote_counts(X)
        return counts / counts.sum(axis=1, keepdims=True)

    def predict_unchecked(self, X: np.ndarray) -> np.ndarray:
        """:meth:`predict` without sklearn's input validation, for a controller's few rows a
        step (the validation costs more than the vote): ``X`` a finite float64 array in the
        fitted column order, which the caller guarantees."""
        check_is_fitted(self)
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.n_features_in_:
            raise ValueError(f"X has shape {X.shape}; expected (n, {self.n_features_in_})")
        counts = np.concatenate([c for _, _, c in self._iter_chunks(X)])
        return self.classes_[np.argmax(counts, axis=1)]

    def kneighbors_sets(self, X: Any) -> list[np.ndarray]:
        """Per query row, indices into ``X_fit_`` of its final neighbourhood, nearest first."""
        out: list[np.ndarray] = []
        for d2, upper, _ in self._iter_chunks(self._validate_query(X)):
            for row, limit in zip(d2, upper, strict=True):
                idx = np.flatnonzero(row <= limit)
                out.append(idx[np.argsort(row[idx], kind="stable")])
        return out

    def _vote_counts(self, X: Any) -> np.ndarray:
        X = self._validate_query(X)
        return np.concatenate([counts for _, _, counts in self._iter_chunks(X)])

    def _validate_query(self, X: Any) -> np.ndarray:
        # Eager, not inside the generator below, so errors surface at the call.
        check_is_fitted(self)
        return validate_data(self, X, dtype=np.float64, reset=False)

    def _iter_chunks(self, X: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Yield (squared distances, neighbourhood bound, vote counts) per chunk of queries."""
        train_cols = np.ascontiguousarray(self.X_fit_.T)  # one contiguous row per feature
        # Compare squared distances: d <= a * (1 + tol)  <=>  d^2 <= a^2 * (1 + tol)^2.
        factor = (1.0 + float(self.distance_tol)) ** 2
        rows = self.chunk_size or max(1, _BLOCK_ELEMENTS // self.n_samples_fit_)
        for start in range(0, X.shape[0], rows):
            d2 = _squared_distances(X[start : start + rows], train_cols)
            upper = d2.min(axis=1) * factor  # the first set needs no masking
            for _ in range(self.n_sets - 1):
                upper = _next_set_bound(d2, upper, factor)
            counts = (d2 <= upper[:, None]).astype(np.float64) @ self._onehot_
            self._grow_ties(d2, upper, counts, factor)
            yield d2, upper, counts

    def _grow_ties(
        self, d2: np.ndarray, upper: np.ndarray, counts: np.ndarray, factor: float
    ) -> None:
        """Add ``tie_step`` sets to tied rows until untied or exhausted (updates in place)."""
        rows = np.flatnonzero(_is_tied(counts))
        if not rows.size:
            return
        row_max = d2.max(axis=1)
        rows = rows[upper[rows] < row_max[rows]]
        # One iteration per growth step, vectorised over the still-tied rows; ties are rare on
        # continuous readings, so this usually runs zero or a few times on a handful of rows.
        while rows.size:
            sub_d2, sub_upper = d2[rows], upper[rows]
            for _ in range(self.tie_step):
                sub_upper = _next_set_bound(sub_d2, sub_upper, factor)
            upper[rows] = sub_upper
            counts[rows] = (sub_d2 <= sub_upper[:, None]).astype(np.float64) @ self._onehot_
            still = _is_tied(counts[rows]) & (sub_upper < row_max[rows])
            rows = rows[still]

    # ------------------------------------------------------------ serialisation
    def to_npz(self, path: str | Path) -> Path:
        """Save parameters (as JSON) and fitted arrays to ``path``; loadable without pickle."""
        check_is_fitted(self)
        if self.y_fit_.dtype == object:
            raise ValueError(
                f"labels of dtype object (e.g. {self.y_fit_[0]!r}) cannot be saved without "
                "pickle; fit with str or numeric labels"
            )
        arrays: dict[str, np.ndarray] = {
            "params_json": np.array(json.dumps(self.get_params(), default=_json_scalar)),
            "format": np.array(_NPZ_FORMAT),
            "X_fit": self.X_fit_,
            "y_fit": self.y_fit_,
            "classes": self.classes_,
        }
        if hasattr(self, "feature_names_in_"):
            arrays["feature_names_in"] = self.feature_names_in_.astype(str)
        path = Path(path)
        # Writing through a file object stops numpy from appending ".npz" to the name.
        with path.open("wb") as fh:
            np.savez_compressed(fh, **arrays)
        return path

    @classmethod
    def from_npz(cls, path: str | Path) -> KthSetKNN:
        """Load a model written by :meth:`to_npz`."""
        with np.load(Path(path), allow_pickle=False) as data:
            version = int(data["format"])
            if version != _NPZ_FORMAT:
                raise ValueError(f"{path}: npz format {version}, expected {_NPZ_FORMAT}")
            model = cls(**json.loads(str(data["params_json"])))
            X, y, classes = data["X_fit"], data["y_fit"], data["classes"]
            if "feature_names_in" in data:
                model.feature_names_in_ = data["feature_names_in"].astype(object)
        model.n_features_in_ = int(X.shape[1])
        model._set_fitted_state(X, y, classes)
        return model


def _json_scalar(value: Any) -> Any:
    """numpy scalars in parameters (np.int64(3)) as plain Python values for JSON."""
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"parameter value {value!r} is not JSON serialisable")


def _squared_distances(queries: np.ndarray, train_cols: np.ndarray) -> np.ndarray:
    """Exact squared Euclidean distances, accumulated one feature at a time (see module doc),
    by the compiled twin of :func:`_squared_distances_numpy` (the same bits)."""
    from pipeline.models.knn_kernel import squared_distances_kernel

    queries = np.ascontiguousarray(queries, dtype=np.float64)
    train_cols = np.ascontiguousarray(train_cols, dtype=np.float64)
    out = np.empty((queries.shape[0], train_cols.shape[1]))
    return squared_distances_kernel(queries, train_cols, out)


def _squared_distances_numpy(queries: np.ndarray, train_cols: np.ndarray) -> np.ndarray:
    """The reference: one vectorised pass per feature."""
    d2 = np.zeros((queries.shape[0], train_cols.shape[1]))
    diff = np.empty_like(d2)
    for f in range(train_cols.shape[0]):
        np.subtract(queries[:, f, None], train_cols[f][None, :], out=diff)
        np.multiply(diff, diff, out=diff)
        d2 += diff
    return d2


def _next_set_bound(d2: np.ndarray, upper: np.ndarray, factor: float) -> np.ndarray:
    """Bound that adds the next distance set: its smallest distance beyond ``upper``, widened.

    A set is anchored at its smallest member, so grouping does not chain: values spread over
    many tolerances never merge into one set.  Rows with no distance left keep their bound.
    """
    anchor = np.where(d2 > upper[:, None], d2, np.inf).min(axis=1)
    return np.where(np.isfinite(anchor), anchor * factor, upper)


def _is_tied(counts: np.ndarray) -> np.ndarray:
    """True for rows where more than one class has the top vote count."""
    top = counts.max(axis=1, keepdims=True)
    return (counts == top).sum(axis=1) > 1
