"""Compiled twin of the k-th-set k-NN's exact squared distances (the same float64 operations
in the same order, so the same bits): numpy's version streams a (rows x n_train) temporary
through memory three times per feature."""

from __future__ import annotations

from numba import njit


@njit(cache=True, error_model="numpy")
def squared_distances_kernel(queries, train_cols, out):  # pragma: no cover - compiled
    """``out[i, j] = sum over f, in order, of (queries[i, f] - train_cols[f, j]) ** 2``,
    accumulated from 0.0 one feature at a time, as ``_squared_distances`` does."""
    n_rows, n_features = queries.shape
    n_train = train_cols.shape[1]
    for i in range(n_rows):
        for j in range(n_train):
            out[i, j] = 0.0
        for f in range(n_features):
            q = queries[i, f]
            for j in range(n_train):
                d = q - train_cols[f, j]
                out[i, j] += d * d
    return out
