"""Benchmark: the supervised MDL discretiser fitted on all 24 sonars of the real UCI log,
against scikit-learn fitting one 8-leaf decision tree per sonar (the "tree" cut points)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
from sklearn.tree import DecisionTreeClassifier

from bench.timing import best_of
from pipeline.features.discretise import Discretiser

DATA = Path(__file__).resolve().parents[1] / "logs" / "uci" / "sensor_readings_24.data"


def run() -> list[dict]:
    raw = pd.read_csv(DATA, header=None)
    X = raw.iloc[:, :24].to_numpy(dtype=float)
    y = raw[24].to_numpy(dtype=str)
    ours = best_of(lambda: Discretiser(method="mdl").fit(X, y), repeats=3)[0]
    reference = best_of(lambda: [DecisionTreeClassifier(max_leaf_nodes=8, random_state=0)
                                    .fit(X[:, [j]], y) for j in range(X.shape[1])], repeats=3)[0]
    return [{"name": "mdl_fit_24", "what": "MDL cut points, 24 sonars x 5,456 rows (was a "
             "timed unit test: under 1 s)", "ours": ours, "reference": reference, "unit": "s",
             "ratio": reference / ours}]
