"""Lagged regressors: the columns a NARMAX term is built from.

A regressor is a (variable, lag) pair: ``("u4", 0)`` is u4(n), ``("y", 1)`` is y(n-1). Rows of
several runs (``groups``) are lagged within their own run only, so no regressor ever reaches
across the end of one demonstration into the start of the next.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

Regressor = tuple[str, int]


def regressor_list(input_names: Sequence[str], input_lags: Sequence[int], output_name: str,
                   output_lags: Sequence[int]) -> list[Regressor]:
    """Output lags first (as in the NARMAX literature), then every input at every input lag."""
    if any(int(lag) < 1 for lag in output_lags):
        raise ValueError(f"output lags must be >= 1 (y(n) cannot explain itself), got "
                         f"{list(output_lags)}")
    if any(int(lag) < 0 for lag in input_lags):
        raise ValueError(f"input lags must be >= 0, got {list(input_lags)}")
    if len(set(input_names)) != len(input_names) or output_name in input_names:
        raise ValueError(f"input names must be distinct and differ from the output "
                         f"{output_name!r}: {list(input_names)}")
    regs = [(output_name, int(lag)) for lag in sorted(set(output_lags))]
    regs += [(name, int(lag)) for name in input_names for lag in sorted(set(input_lags))]
    return regs


def max_lag(regressors: Sequence[Regressor]) -> int:
    return max((lag for _, lag in regressors), default=0)


def group_bounds(n: int, groups: np.ndarray | None) -> list[tuple[int, int]]:
    """(start, stop) of each run of consecutive equal group labels (one run if None)."""
    if groups is None:
        return [(0, n)]
    groups = np.asarray(groups)
    if groups.shape != (n,):
        raise ValueError(f"groups must have shape ({n},), got {groups.shape}")
    cuts = np.flatnonzero(groups[1:] != groups[:-1]) + 1
    edges = np.concatenate([[0], cuts, [n]])
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]


def lagged_matrix(X: np.ndarray, y: np.ndarray | None, input_names: Sequence[str],
                  output_name: str, regressors: Sequence[Regressor],
                  groups: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(R, rows): R[i, j] = regressor j at row rows[i]; rows are those with a full history
    (the first ``max_lag`` rows of every run are left out)."""
    n = len(X)
    index = {name: k for k, name in enumerate(input_names)}
    lag = max_lag(regressors)
    rows = np.concatenate([np.arange(a + lag, b) for a, b in group_bounds(n, groups)]
                          or [np.empty(0, dtype=np.int64)]).astype(np.int64)
    R = np.empty((len(rows), len(regressors)))
    for j, (name, k) in enumerate(regressors):
        if name == output_name:
            if y is None:
                raise ValueError(f"the model has output lag {output_name}(n-{k}): pass y")
            R[:, j] = y[rows - k]
        else:
            R[:, j] = X[rows - k, index[name]]
    return R, rows
