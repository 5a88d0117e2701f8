"""The dagger stage: a few iterations in training rooms, each logged; never held-out rooms."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.io import artifacts
from pipeline.params import ParamsError
from stages import dagger


def test_dagger_aggregates_the_rule_labels_and_logs_each_iteration(repo_graph, uci_inputs,
                                                                   tmp_path):
    params = repo_graph.params["dagger"]
    small = dataclasses.replace(params, iterations=1, training_rooms=["rooms:1000:1"],
                                runs_per_room=3, n_steps=450, n_workers=1,
                                models={"bayesnet_4": params.models["bayesnet_4"]})
    out = dagger.run(uci_inputs, small)["dagger_models"]
    folder = tmp_path / "dagger"
    artifacts.save(folder, out)
    meta = artifacts.read_json(folder / "dagger.json")
    history = meta["models"]["bayesnet_4"]["history"]
    assert [h["iteration"] for h in history] == [0, 1]
    real = len(uci_inputs["uci_readings_4"])
    assert history[0]["training_samples"] == real
    assert history[0]["visited_states"] == 3 * 50  # every 9th of 450 steps, 3 robots
    assert history[1]["training_samples"] == real + history[0]["visited_states"]
    with np.load(folder / "bayesnet_4.npz", allow_pickle=False) as data:
        assert data["X"].shape == (history[1]["training_samples"], 4)
    model = dagger.load_dagger_model(folder, "bayesnet_4")
    assert set(model.predict(uci_inputs["uci_readings_4"][
        ["SD_front", "SD_left", "SD_right", "SD_back"]].head(50))) <= {
        "Move-Forward", "Slight-Right-Turn", "Sharp-Right-Turn", "Slight-Left-Turn"}


def test_training_rooms_never_reach_the_held_out_seeds(repo_graph):
    params = repo_graph.params["dagger"]
    with pytest.raises(ParamsError, match="held-out"):
        dagger.Params(training_rooms=["rooms:8998:4"], models=dict(params.models))
