"""Classification metrics as plain, JSON-ready numbers.

Per-class recall is reported for every class, because accuracy hides what matters on rare
classes (the UCI log has 6 % Slight-Left-Turn): a class absent from a test set gets ``None``
rather than a misleading 0 or 1.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sklearn.metrics import confusion_matrix, f1_score


def classification_metrics(
    y_true: np.ndarray, y_pred: np.ndarray, labels: Sequence[str]
) -> dict:
    """Accuracy, macro-F1 (over the classes present in truth or prediction), per-class recall
    and precision, and the confusion matrix (rows: truth, columns: prediction, ``labels`` order)."""
    y_true = np.asarray(y_true, dtype=str)
    y_pred = np.asarray(y_pred, dtype=str)
    labels = list(labels)
    cm = confusion_matrix(y_true, y_pred, labels=labels)
    present = [c for c in labels if c in set(y_true) | set(y_pred)]
    recall, precision = {}, {}
    for i, label in enumerate(labels):
        support, predicted = cm[i].sum(), cm[:, i].sum()
        recall[label] = float(cm[i, i] / support) if support else None
        precision[label] = float(cm[i, i] / predicted) if predicted else None
    return {
        "accuracy": float(np.mean(y_true == y_pred)),
        "macro_f1": float(f1_score(y_true, y_pred, labels=present, average="macro",
                                   zero_division=0)),
        "per_class_recall": recall,
        "per_class_precision": precision,
        "confusion_matrix": cm.tolist(),
        "labels": labels,
        "n_test": int(len(y_true)),
    }
