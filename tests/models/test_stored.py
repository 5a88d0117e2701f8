"""Models stored by the fit stages load back and predict exactly as when fitted."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from pipeline.features.coarse_coding import UCI_ARCS, arc_minima
from pipeline.io.uci import sensor_matrix
from pipeline.models.stored import MemoisedSensorModel, StoredBayesNet, StoredKnn, memoised
from stages import discretise, fit_bayesnet, fit_knn


def test_stored_bayesnet_and_knn_predict_like_the_fitted_models(repo_graph, uci_inputs, tmp_path):
    states = discretise.run(uci_inputs, repo_graph.params["discretise"])
    networks = fit_bayesnet.run(states, repo_graph.params["fit_bayesnet"])["bayesnet_models"]
    networks = json.loads(json.dumps(networks))  # exactly what the JSON artifact holds
    knn_files = fit_knn.run(uci_inputs, repo_graph.params["fit_knn"])["knn_models"]
    for name, data in knn_files.items():
        (tmp_path / name).write_bytes(data)
    meta = json.loads((tmp_path / "models.json").read_text())
    for config in ("24", "4", "2"):
        X, y = sensor_matrix(uci_inputs[f"uci_readings_{config}"])
        arcs = pd.DataFrame(arc_minima(X.to_numpy(), UCI_ARCS), columns=list(UCI_ARCS)) \
            if config == "24" else X
        for variant, entry in networks[config].items():
            predicted = StoredBayesNet(entry).predict(arcs)
            assert np.mean(predicted == y) == entry["training_accuracy"], (config, variant)
        knn = StoredKnn(meta["configs"][config], tmp_path / f"knn_{config}.npz")
        assert np.mean(knn.predict(X) == y) == meta["configs"][config]["training_accuracy"]
        assert meta["configs"][config]["training_accuracy"] > 0.99


def test_fast_array_path_equals_predict(repo_graph, uci_inputs, tmp_path):
    states = discretise.run(uci_inputs, repo_graph.params["discretise"])
    networks = fit_bayesnet.run(states, repo_graph.params["fit_bayesnet"])["bayesnet_models"]
    for name, data in fit_knn.run(uci_inputs, repo_graph.params["fit_knn"])["knn_models"].items():
        (tmp_path / name).write_bytes(data)
    meta = json.loads((tmp_path / "models.json").read_text())
    X, _ = sensor_matrix(uci_inputs["uci_readings_4"])
    bn = StoredBayesNet(json.loads(json.dumps(networks["4"]["hill_climb"])))
    knn = StoredKnn(meta["configs"]["4"], tmp_path / "knn_4.npz")
    for model in (bn, knn):
        expected = model.predict(X)
        for chunk in np.array_split(np.arange(len(X)), 7):  # the memo fills up chunk by chunk
            got = model.predict_array(X.to_numpy()[chunk], list(X.columns))
            np.testing.assert_array_equal(got.astype(str), np.asarray(expected)[chunk])


def test_memoised_dagger_model_answers_like_the_model_and_asks_each_state_once(
        repo_graph, uci_inputs):
    from stages.dagger import fit_spec

    X, y = sensor_matrix(uci_inputs["uci_readings_4"])
    model = fit_spec(repo_graph.params["dagger"].models["kth_set_knn_4"], X, y, seed=0)
    assert isinstance(model, MemoisedSensorModel)
    expected = np.asarray(model.model.predict(X), dtype=str)
    calls = []
    inner = model._memo.predict_codes
    model._memo.predict_codes = lambda codes: calls.append(len(codes)) or inner(codes)
    for chunk in np.array_split(np.arange(len(X)), 40):  # a controller's batches, one a step
        got = model.predict_array(X.to_numpy()[chunk], list(X.columns))
        np.testing.assert_array_equal(got.astype(str), expected[chunk])
    n_states = len({row.tobytes() for row in model.model.transform_features(X).to_numpy()})
    assert sum(calls) == n_states  # every distinct state computed once
    model.predict_array(X.to_numpy()[:100], list(X.columns))
    assert sum(calls) == n_states
    # ModelController takes the array path and gives the same actions
    from pipeline.sim.controllers import ModelController

    ring = uci_inputs["uci_readings_24"].filter(regex=r"^S\d+$").to_numpy()[:300]
    controller = ModelController(model, features="4")
    np.testing.assert_array_equal(controller.actions(ring),
                                  np.asarray(model.predict(controller.feature_frame(ring)),
                                             dtype=str))


def test_memoised_leaves_a_model_without_discrete_inputs_alone(repo_graph, uci_inputs):
    from stages.dagger import fit_spec

    X, y = sensor_matrix(uci_inputs["uci_readings_4"])
    spec = {**repo_graph.params["dagger"].models["kth_set_knn_4"], "discretiser": None}
    model = fit_spec(spec, X, y, seed=0)
    assert memoised(model) is model
    assert memoised(model.estimator_) is model.estimator_


def test_unchecked_knn_prediction_equals_predict(uci_inputs):
    from pipeline.models.kth_set_knn import KthSetKNN

    X, y = sensor_matrix(uci_inputs["uci_readings_24"])
    knn = KthSetKNN().fit(X.to_numpy()[::3], y[::3])
    queries = X.to_numpy()[1::7]
    np.testing.assert_array_equal(knn.predict_unchecked(queries), knn.predict(queries))
