"""Stage fit_knn: the final k-th-set k-NN models, one per configuration.

Stored without pickle: per configuration an ``.npz`` of the training set the vote runs over,
plus ``models.json`` with the feature steps (cut points, scaler) needed to reproduce inputs.
"""

from __future__ import annotations

import logging
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.io.artifacts import to_json
from pipeline.io.uci import sensor_matrix
from pipeline.models.zoo import build_model, validate_spec
from pipeline.params import ParamsError
from pipeline.stage import Stage

log = logging.getLogger("pipeline")
CONFIGS = ("24", "4", "2")


@dataclass(frozen=True)
class Params:
    seed: int = 0
    model: dict[str, Any] = field(default_factory=lambda: {"kind": "kth_set_knn"})

    def __post_init__(self) -> None:
        spec = validate_spec("model", self.model, "fit_knn")
        if spec["kind"] != "kth_set_knn":
            raise ParamsError(f"fit_knn.model.kind must be 'kth_set_knn', got {spec['kind']!r}")
        self.model.clear()
        self.model.update(spec)


def _npz_bytes(estimator) -> bytes:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "model.npz"
        estimator.to_npz(path)
        return path.read_bytes()


def run(inputs: dict, params: Params) -> dict:
    arcs = inputs["uci_coarse_check"]["arcs"]
    files: dict[str, bytes] = {}
    meta: dict = {"spec": params.model, "configs": {}}
    for config in CONFIGS:
        X, y = sensor_matrix(inputs[f"uci_readings_{config}"])
        model = build_model(params.model, X.shape[1], arcs, params.seed).fit(X, y)
        accuracy = float(np.mean(model.predict(X) == y))
        name = f"knn_{config}.npz"
        files[name] = _npz_bytes(model.estimator_)
        meta["configs"][config] = {
            "file": name,
            "features_in": [str(c) for c in X.columns],
            "model_features": model.model_feature_names_,
            "coarse_arcs": model.coder_.arcs_ if model.coder_ is not None else None,
            "scaler": None if model.scaler_ is None else {
                "mean": model.scaler_.mean_, "scale": model.scaler_.scale_},
            "discretiser": None if model.discretiser_ is None else model.discretiser_.to_dict(),
            "n_training_samples": int(model.estimator_.n_samples_fit_),
            "class_counts": {str(k): int(v) for k, v in zip(
                model.estimator_.classes_, model.estimator_.class_counts_, strict=True)},
            "training_accuracy": accuracy,
        }
        log.info("fit_knn: %s sensors, %d training samples, training accuracy %.4f",
                 config, meta["configs"][config]["n_training_samples"], accuracy)
    files["models.json"] = to_json(meta).encode()
    return {"knn_models": files}


STAGE = Stage(
    name="fit_knn",
    run=run,
    inputs=("uci_readings_24", "uci_readings_4", "uci_readings_2", "uci_coarse_check"),
    outputs=("knn_models",),
    params_type=Params,
    description="k-th-set k-NN per configuration, stored as npz + JSON",
)
