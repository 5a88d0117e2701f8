"""fit_danger keeps its fused models' out-of-fold side states (the danger_predictions table
stage record shows beside the labeller's): one row per scan, fused = the worse side, and the
same predictions its validation scored."""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.features.danger import danger_features, danger_labels
from pipeline.params import build
from stages import fit_danger


def _table(name: str, seed: int, n: int = 150) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    ranges = np.full((n, 181), 4.0) + rng.normal(0, 0.02, (n, 181))
    near = 2.2 - 2.0 * np.abs(np.sin(np.linspace(0, 4 * np.pi, n)))
    angles = np.radians(np.arange(-90.0, 91.0))
    side = np.where(np.arange(n) % 50 < 25, 1.0, -1.0)[:, None]
    beams = (side * angles > 0.2) & (side * angles < 0.9)
    ranges = np.where(beams, near[:, None], ranges)
    geometry = (-np.pi / 2, np.pi / 180, 0.05, 10.0)
    labels = danger_labels(ranges, *geometry)
    features = danger_features(ranges, *geometry)
    return pd.concat([pd.DataFrame({"log": name, "t": np.arange(n) * 0.1}), labels, features],
                     axis=1).loc[:, lambda d: ~d.columns.duplicated()]


def test_out_of_fold_side_states_are_kept_per_scan(tmp_path):
    folder = tmp_path / "danger"
    folder.mkdir()
    tables = {"a": _table("a", 0), "b": _table("b", 1, 120)}
    for name, table in tables.items():
        table.to_parquet(folder / f"{name}.parquet")
    params = build(fit_danger.Params, {
        "n_jobs": 1, "n_folds": 3, "gap_scans": 2,
        "models": {"tree": {"kind": "decision_tree", "max_depth": 2}},
        "variants": {"fused": ["tree"], "joint": ["tree"]}}, "fit_danger")
    out = fit_danger.run({"danger_tables": folder}, params)
    predictions = out["danger_predictions"]
    assert len(predictions) == 270 and list(predictions["scan"][:3]) == [0, 1, 2]
    assert predictions.groupby("log")["scan"].max().to_dict() == {"a": 149, "b": 119}
    np.testing.assert_array_equal(predictions["tree_fused"],
                                  predictions[["tree_left", "tree_right"]].max(axis=1))
    truth = pd.concat(tables.values(), ignore_index=True)["state"].to_numpy()
    scored = out["danger_validation"]["variants"]["fused"]["tree"]
    assert "out_of_fold_sides" not in scored  # the arrays stay out of the JSON
    np.testing.assert_allclose(np.mean(predictions["tree_fused"].to_numpy() == truth),
                               scored["accuracy"])


def test_max_fusion_from_the_stacked_fits_equals_its_own(tmp_path):
    """A model in both fused and stacked runs once (its stacked fusion's side models are the
    max fusion's): the same results and side states as each variant fitted on its own."""
    folder = tmp_path / "danger"
    folder.mkdir()
    for name, seed, n in (("a", 0, 150), ("b", 1, 120)):
        _table(name, seed, n).to_parquet(folder / f"{name}.parquet")
    models = {"tree": {"kind": "decision_tree", "max_depth": 3},
              "forest": {"kind": "random_forest", "n_estimators": 5, "max_depth": 3}}

    def run(variants: dict) -> dict:
        params = build(fit_danger.Params, {"n_jobs": 1, "n_folds": 3, "gap_scans": 2,
                                           "models": models, "variants": variants},
                       "fit_danger")
        return fit_danger.run({"danger_tables": folder}, params)

    both = run({"fused": ["tree", "forest"], "stacked": ["tree"]})
    alone = {v: run({v: names}) for v, names in (("fused", ["tree", "forest"]),
                                                 ("stacked", ["tree"]))}
    for variant in ("fused", "stacked"):
        assert both["danger_validation"]["variants"][variant] == \
            alone[variant]["danger_validation"]["variants"][variant]
    pd.testing.assert_frame_equal(both["danger_predictions"],
                                  alone["fused"]["danger_predictions"])
    assert list(both["danger_predictions"].columns[2:5]) == [
        "forest_left", "forest_right", "forest_fused"]  # by name, whichever job ends first
