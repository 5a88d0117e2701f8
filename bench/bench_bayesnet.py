"""Benchmark: BayesNetClassifier's compiled posterior table vs pgmpy's own ``predict``.

Same fitted hill-climbing network, same ~2000 held-out rows of the real 4-sensor log. pgmpy
groups identical evidence rows and runs one inference per unique row, so its speed depends on the
number of unique rows, which is reported in ``what``. The predictions must be identical.
"""

from __future__ import annotations

import contextlib
import io
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
from sklearn.tree import DecisionTreeClassifier

from bench.timing import best_of
from pipeline.models.bayesnet import BayesNetClassifier

DATA = Path(__file__).resolve().parents[1] / "logs" / "uci" / "sensor_readings_4.data"
SENSORS = ["SD_front", "SD_left", "SD_right", "SD_back"]
TEST_BLOCK = slice(1000, 3000)  # contiguous block of the time-ordered log


def _discretise(values: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Cut points of a 6-leaf decision tree per sensor (not the project discretiser)."""
    codes = []
    for j in range(values.shape[1]):
        tree = DecisionTreeClassifier(max_leaf_nodes=6, random_state=0).fit(values[:, [j]], y)
        cuts = np.sort(tree.tree_.threshold[tree.tree_.feature >= 0])
        codes.append(np.digitize(values[:, j], cuts))
    return np.column_stack(codes)


def run() -> list[dict]:
    raw = pd.read_csv(DATA, header=None)
    y = np.asarray(raw[4].to_numpy(dtype=str))
    X = pd.DataFrame(_discretise(raw.iloc[:, :4].to_numpy(dtype=float), y), columns=SENSORS)
    test = np.zeros(len(X), dtype=bool)
    test[TEST_BLOCK] = True
    start = time.perf_counter()
    clf = BayesNetClassifier(structure="hill_climb", n_states=[6] * 4).fit(X[~test], y[~test])
    fit_seconds = time.perf_counter() - start
    X_test = X[test]
    rel = clf.relevant_evidence_
    n_rows, n_unique = len(X_test), len(X_test[rel].drop_duplicates())

    ours_s = best_of(lambda: clf.predict(X_test), repeats=20)[0]
    # pgmpy_predict = DiscreteBayesianNetwork.predict on the R columns (all sensors are evidence,
    # so the class posterior factorises; see its docstring). One inference per unique row: once.
    start = time.perf_counter()
    reference = clf.pgmpy_predict(X_test)
    reference_s = time.perf_counter() - start
    ours = clf.predict(X_test)
    if not np.array_equal(ours, reference):
        raise AssertionError(f"{int(np.sum(ours != reference))} predictions differ from pgmpy")
    # For context: what a pgmpy user gets when handing predict all four sensor columns.
    start = time.perf_counter()
    with contextlib.redirect_stderr(io.StringIO()), warnings.catch_warnings():
        warnings.filterwarnings("ignore", module="pgmpy")
        all_columns = clf.model_.predict(X_test.astype(str), n_jobs=1)[clf.target_name]
    all_columns_s = time.perf_counter() - start
    if not np.array_equal(all_columns.to_numpy(dtype=str), ours):
        raise AssertionError("pgmpy's predict on all four sensors differs from the table")

    ours_rate, reference_rate = n_rows / ours_s, n_rows / reference_s
    return [
        {
            "name": "bayesnet_predict_compiled_vs_pgmpy",
            "what": (
                f"predict on {n_rows} held-out rows (a time block) of the discretised 4-sensor "
                f"log; hill-climbing BN ({len(clf.edges_)} edges, fit {fit_seconds:.2f} s on "
                f"{int((~test).sum())} rows), relevant evidence {rel}; compiled table (best of "
                f"20) vs pgmpy DiscreteBayesianNetwork.predict(n_jobs=1) on those columns "
                f"({n_unique} unique evidence rows); identical predictions (accuracy "
                f"{np.mean(ours == y[test]):.4f}). pgmpy predict given all 4 sensors "
                f"({len(X_test.drop_duplicates())} unique rows): "
                f"{n_rows / all_columns_s:,.0f} rows/s"
            ),
            "ours": ours_rate,
            "reference": reference_rate,
            "unit": "rows/s",
            "ratio": ours_rate / reference_rate,
        }
    ]


if __name__ == "__main__":
    for entry in run():
        print(entry)
