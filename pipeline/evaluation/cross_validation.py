"""Fit a model per training split, predict its test split, and pool the results.

Metrics are computed on the pooled predictions of all folds (every sample predicted once in
k-fold protocols), with the per-fold accuracies kept to show the spread. Timings are measured
but are not part of what must be reproducible: everything else is identical for the same seed.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np
import pandas as pd

from pipeline.evaluation.metrics import classification_metrics
from pipeline.evaluation.splits import Split

#: Keys of a result that are wall-clock measurements, excluded from determinism checks.
TIMING_KEYS = ("fit_s", "predict_rows_per_s")


def cross_validate(
    make_model: Callable[[], object],
    X: pd.DataFrame,
    y: np.ndarray,
    splits: Sequence[Split],
    labels: Sequence[str],
    keep_samples: bool = False,
    sample_ids: np.ndarray | None = None,
    keep_predictions: bool = False,
) -> dict:
    """Pooled metrics over ``splits``; with ``keep_samples`` also every test sample's evidence,
    expected and predicted action and belief (the original study's table layout); with
    ``keep_predictions`` the out-of-fold prediction of every sample (``oof_predictions``: row
    order of ``X``, None for a row no fold tested), for replaying a model on the log it was
    validated on without it having seen the rows it answers."""
    y = np.asarray(y, dtype=str)
    truths, predictions, beliefs, tested = [], [], [], []
    fit_seconds, predict_seconds, fold_accuracy = [], 0.0, []
    for train, test in splits:
        model = make_model()
        started = time.perf_counter()
        model.fit(X.iloc[train], y[train])
        fit_seconds.append(time.perf_counter() - started)
        started = time.perf_counter()
        predicted, belief = model.predict_with_belief(X.iloc[test])
        predict_seconds += time.perf_counter() - started
        predicted = np.asarray(predicted, dtype=str)
        truths.append(y[test])
        predictions.append(predicted)
        beliefs.append(np.asarray(belief, dtype=float))
        tested.append(np.asarray(test))
        fold_accuracy.append(float(np.mean(predicted == y[test])))

    truth, predicted = np.concatenate(truths), np.concatenate(predictions)
    result = classification_metrics(truth, predicted, labels)
    n_predicted = len(truth)
    result.update(
        n_folds=len(splits),
        fold_accuracy=fold_accuracy,
        accuracy_std=float(np.std(fold_accuracy)),
        fit_s=float(np.mean(fit_seconds)),
        predict_rows_per_s=float(n_predicted / predict_seconds) if predict_seconds > 0 else None,
    )
    if keep_predictions:
        oof: list[str | None] = [None] * len(y)
        for rows, answer in zip(tested, predictions, strict=True):
            for row, label in zip(rows.tolist(), answer.tolist(), strict=True):
                oof[row] = str(label)
        result["oof_predictions"] = oof
    if keep_samples:
        index = np.concatenate(tested)
        ids = sample_ids[index] if sample_ids is not None else index
        evidence = X.iloc[index]
        result["samples"] = [
            {
                "fold": int(fold),
                "sample": int(sample),
                "evidence": {str(k): float(v) for k, v in evidence.iloc[row].items()},
                "expected": str(truth[row]),
                "predicted": str(predicted[row]),
                "belief": float(b),
            }
            for row, (fold, sample, b) in enumerate(
                zip(np.repeat(np.arange(len(tested)), [len(t) for t in tested]), ids,
                    np.concatenate(beliefs), strict=True)
            )
        ]
    return result
