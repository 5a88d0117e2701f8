"""The stored camera danger models: a fitted laser + camera fusion written as JSON tables and
read back without scikit-learn predicts what the fitted one predicts, for every fusion."""

from __future__ import annotations

import json

import numpy as np
import pytest
from sklearn.ensemble import RandomForestClassifier
from sklearn.tree import DecisionTreeClassifier

from pipeline.models.camera_danger import CameraDanger, fusion_to_dict
from pipeline.models.source_fusion import SourceFusionClassifier


def fitted(seed: int = 0):
    rng = np.random.default_rng(seed)
    n = 400
    y = rng.integers(1, 5, n)                       # danger states 1..4
    laser = y[:, None] + rng.normal(0, 0.6, (n, 3))  # a noisy laser
    image = y[:, None] * 0.5 + rng.normal(0, 1.0, (n, 5))  # a noisier camera
    X = np.hstack([laser, image])
    groups = np.repeat(np.arange(40), 10)
    fusion = SourceFusionClassifier(
        [("laser", DecisionTreeClassifier(max_depth=4, random_state=0), range(3)),
         ("camera", RandomForestClassifier(8, min_samples_leaf=3, random_state=0),
          range(3, 8))], inner_folds=3).fit(X, y, groups=groups)
    return fusion, X, y


def test_round_trip_through_json_predicts_as_the_fitted_models():
    fusion, X, _ = fitted()
    table = fusion_to_dict(fusion, [f"f{i}" for i in range(3)], [f"i{i}" for i in range(5)])
    stored = {"fusion": "stacked", "sides": {"left": table, "right": table}}
    loaded = CameraDanger(json.loads(json.dumps(stored)))
    expected = fusion.proba_by_fusion(X)
    for name in ("average", "weighted", "stacked"):
        got = loaded.fused_proba("left", X[:, :3], X[:, 3:], name)
        # leaf probabilities are stored to 6 decimals
        assert np.allclose(got, expected[name], atol=1e-5), name
        states = loaded.predict("left", X[:, :3], X[:, 3:], name)
        assert np.mean(states == fusion.set_params(fusion=name).predict(X)) > 0.99, name
    camera_only = fusion.source_proba(X)["camera"]
    assert np.allclose(loaded.camera_proba("right", X[:, 3:]), camera_only, atol=1e-5)


def test_the_stored_fusion_is_checked_and_json_holds_no_pickle():
    fusion, _, _ = fitted(1)
    table = fusion_to_dict(fusion, ["a", "b", "c"], list("vwxyz"))
    text = json.dumps(table)
    assert "pickle" not in text and isinstance(json.loads(text)["stacker"]["coef"], list)
    with pytest.raises(ValueError):
        CameraDanger({"fusion": "vote", "sides": {"left": table, "right": table}})
