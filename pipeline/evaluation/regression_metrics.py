"""Regression metrics as plain, JSON-ready numbers (NaN predictions — rows without a lag
history — are left out and counted)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np


def regression_metrics(y_true: np.ndarray, y_pred: np.ndarray) -> dict:
    """RMSE, normalised RMSE (RMSE / std of the truth: 1.0 = no better than the mean), R²."""
    y_true = np.asarray(y_true, dtype=np.float64).ravel()
    y_pred = np.asarray(y_pred, dtype=np.float64).ravel()
    if y_true.shape != y_pred.shape:
        raise ValueError(f"truth {y_true.shape} and prediction {y_pred.shape} differ in shape")
    ok = np.isfinite(y_pred) & np.isfinite(y_true)
    if not ok.any():
        return {"rmse": None, "nrmse": None, "r2": None, "n": 0, "n_skipped": int(len(ok))}
    t, p = y_true[ok], y_pred[ok]
    rmse = float(np.sqrt(np.mean((t - p) ** 2)))
    std = float(np.std(t))
    ss_tot = float(np.sum((t - t.mean()) ** 2))
    # A truth constant up to rounding (e.g. a clamped speed) has no spread to normalise by.
    spread = std > 1e-12 * max(1.0, float(np.abs(t).max()))
    return {"rmse": rmse, "nrmse": rmse / std if spread else None,
            "r2": 1.0 - float(np.sum((t - p) ** 2)) / ss_tot if spread else None,
            "n": int(ok.sum()), "n_skipped": int((~ok).sum())}


def pooled(folds: list[dict]) -> dict:
    """Fold metrics pooled by sample count (RMSE as the root of the pooled mean square)."""
    usable = [f for f in folds if f["n"]]
    if not usable:
        return {"rmse": None, "nrmse": None, "r2": None, "n": 0}
    n = sum(f["n"] for f in usable)
    mse = sum(f["rmse"] ** 2 * f["n"] for f in usable) / n
    mean = lambda key: (float(np.mean([f[key] for f in usable if f[key] is not None]))  # noqa: E731
                        if any(f[key] is not None for f in usable) else None)
    return {"rmse": float(np.sqrt(mse)), "nrmse": mean("nrmse"), "r2": mean("r2"), "n": n,
            "n_folds": len(folds)}


def folds_by_run(table: Any, inputs: list[str], output: str, make_model: Callable[[], Any],
                 n_folds: int, run_column: str = "run") -> dict:
    """Blocked k-fold by run for a static regression model (never one run on both sides):
    every ``n_folds``-th run held out in turn; per-fold metrics, the held-out runs and the
    model's size, and the pooled metrics (one step = free run for a static model)."""
    runs = np.sort(table[run_column].unique())
    folds = []
    for k in range(n_folds):
        held = runs[k::n_folds]
        test = table[run_column].isin(held).to_numpy()
        model = make_model().fit(table.loc[~test, inputs], table.loc[~test, output])
        folds.append({**regression_metrics(table.loc[test, output].to_numpy(),
                                           model.predict(table.loc[test, inputs])),
                      "test_runs": held.tolist(), "n_terms": len(model.terms_)})
    return {"one_step": pooled(folds), "free_run": "= one_step (static model)", "folds": folds}
