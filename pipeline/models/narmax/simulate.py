"""One-step-ahead prediction and free-run simulation of a polynomial model.

Free run feeds the model's own past outputs back: each step depends on the previous one, so the
loop over time stays (vectorised over the terms and over runs of equal length)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pipeline.models.narmax.basis import Term, term_matrix
from pipeline.models.narmax.lags import Regressor, group_bounds, lagged_matrix, max_lag


def one_step(X: np.ndarray, y: np.ndarray | None, input_names: Sequence[str], output_name: str,
             regressors: Sequence[Regressor], terms: list[Term], coef: np.ndarray,
             groups: np.ndarray | None = None) -> np.ndarray:
    """Predictions (n,) from measured past outputs; NaN where a run has no full history."""
    R, rows = lagged_matrix(X, y, input_names, output_name, regressors, groups)
    out = np.full(len(X), np.nan)
    out[rows] = term_matrix(R, terms) @ coef
    return out


def free_run(X: np.ndarray, y: np.ndarray | None, input_names: Sequence[str], output_name: str,
             regressors: Sequence[Regressor], terms: list[Term], coef: np.ndarray,
             groups: np.ndarray | None = None) -> np.ndarray:
    """Simulated outputs (n,): the first ``max_lag`` values of each run are taken from y, the
    rest from the model's own earlier outputs."""
    has_output = any(name == output_name for name, _ in regressors)
    if not has_output:
        return one_step(X, None, input_names, output_name, regressors, terms, coef, groups)
    if y is None:
        raise ValueError(f"free run of a model with output lags needs y for the first "
                         f"{max_lag(regressors)} steps of each run")
    lag = max_lag(regressors)
    index = {name: k for k, name in enumerate(input_names)}
    out = np.full(len(X), np.nan)
    for a, b in group_bounds(len(X), groups):
        sim = np.array(y[a:b], dtype=np.float64)
        xs = X[a:b]
        r = np.empty(len(regressors))
        idx = [(j, name, k) for j, (name, k) in enumerate(regressors)]
        for t in range(lag, b - a):
            for j, name, k in idx:
                r[j] = sim[t - k] if name == output_name else xs[t - k, index[name]]
            sim[t] = float(term_matrix(r[None, :], terms)[0] @ coef)
        out[a + lag:b] = sim[lag:]
        out[a:a + lag] = np.nan
    return out
