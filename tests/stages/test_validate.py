"""Validation is deterministic and leakage-aware."""

from __future__ import annotations

import dataclasses

import numpy as np

from pipeline.evaluation.cross_validation import TIMING_KEYS
from pipeline.features.discretise import Discretiser
from pipeline.io.uci import sensor_matrix
from pipeline.models.bayesnet import BayesNetClassifier
from pipeline.models.sensor_model import SensorModel
from stages import validate


def _without_timings(result: dict) -> dict:
    return {
        c: {m: {p: {k: v for k, v in r.items() if k not in TIMING_KEYS} for p, r in ps.items()}
            for m, ps in ms.items()}
        for c, ms in result["uci"].items()
    }


def _small(params, n_jobs: int, seed: int = 0):
    models = {k: dict(params.models[k]) for k in ("bn_hill_climb_bic", "kth_set_knn")}
    return dataclasses.replace(params, models=models, n_jobs=n_jobs, seed=seed,
                               protocols=["static", "stratified_10fold", "blocked_10fold"])


def test_same_seed_same_metrics_whatever_the_number_of_jobs(repo_graph, uci_inputs):
    params = repo_graph.params["validate"]
    one = validate.run(uci_inputs, _small(params, n_jobs=1))["uci_validation"]
    two = validate.run(uci_inputs, _small(params, n_jobs=2))["uci_validation"]
    assert _without_timings(one) == _without_timings(two)
    other = validate.run(uci_inputs, _small(params, n_jobs=1, seed=1))["uci_validation"]
    # The blocked folds do not depend on the seed; the random protocols do.
    assert _without_timings(other)["4"]["kth_set_knn"]["blocked_10fold"] == \
        _without_timings(one)["4"]["kth_set_knn"]["blocked_10fold"]
    assert other["uci"]["4"]["kth_set_knn"]["static"]["samples"] != \
        one["uci"]["4"]["kth_set_knn"]["static"]["samples"]


def test_every_result_has_the_documented_keys(repo_graph, uci_inputs):
    params = repo_graph.params["validate"]
    result = validate.run(uci_inputs, _small(params, n_jobs=1))["uci_validation"]
    entry = result["uci"]["24"]["bn_hill_climb_bic"]["blocked_10fold"]
    for key in ("accuracy", "macro_f1", "per_class_recall", "n_test", "fit_s",
                "predict_rows_per_s", "confusion_matrix"):
        assert key in entry
    assert entry["n_test"] == 5456
    assert np.asarray(entry["confusion_matrix"]).sum() == 5456
    static = result["uci"]["4"]["kth_set_knn"]["static"]
    assert static["n_test"] == 15 and len(static["samples"]) == 15
    assert set(static["samples"][0]["evidence"]) == {"SD_front", "SD_left", "SD_right", "SD_back"}


def test_cut_points_are_learned_on_the_training_fold_only(uci_inputs):
    X, y = sensor_matrix(uci_inputs["uci_readings_4"])
    train = np.arange(len(y)) < 2000
    model = SensorModel(BayesNetClassifier(structure="naive_bayes"),
                        discretiser=Discretiser(method="mdl")).fit(X[train], y[train])
    alone = Discretiser(method="mdl").fit(X[train], y[train])
    everything = Discretiser(method="mdl").fit(X, y)
    for ours, expected in zip(model.discretiser_.cut_points_, alone.cut_points_, strict=True):
        np.testing.assert_array_equal(ours, expected)
    assert any(len(a) != len(b) or not np.array_equal(a, b) for a, b in
               zip(model.discretiser_.cut_points_, everything.cut_points_, strict=True))


def test_answering_without_the_back_sensor_ignores_it(uci_inputs):
    X, y = sensor_matrix(uci_inputs["uci_readings_4"])
    model = SensorModel(BayesNetClassifier(structure="hill_climb"),
                        discretiser=Discretiser(method="mdl"),
                        ignore_features=("SD_back",)).fit(X, y)
    assert "SD_back" not in model.estimator_.relevant_evidence_
    changed = X.copy()
    changed["SD_back"] = np.where(changed["SD_back"] > 1.0, 0.2, 4.9)
    np.testing.assert_array_equal(model.predict_proba(X), model.predict_proba(changed))


def test_blocked_out_of_fold_predictions_are_kept_for_every_sample(repo_graph, uci_inputs):
    params = repo_graph.params["validate"]
    small = dataclasses.replace(_small(params, n_jobs=1), protocols=["blocked_10fold"])
    result = validate.run(uci_inputs, small)["uci_validation"]
    oof = result["oof_predictions"]
    assert oof["protocol"] == "blocked_10fold"
    _, y = sensor_matrix(uci_inputs["uci_readings_4"])
    predicted = np.asarray(oof["predictions"]["4"]["kth_set_knn"])
    assert len(predicted) == len(y) and None not in predicted.tolist()
    # The pooled blocked accuracy is the agreement of these predictions with the labels.
    entry = result["uci"]["4"]["kth_set_knn"]["blocked_10fold"]
    assert np.mean(predicted == np.asarray(y, dtype=str)) == entry["accuracy"]
    assert "oof_predictions" not in entry  # kept apart from the metrics tree
