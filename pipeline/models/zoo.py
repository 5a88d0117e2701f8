"""Build models from the plain specs in ``params.toml``.

A spec is a table with a ``kind`` and that kind's options, e.g.
``{kind = "bayesnet", structure = "hill_climb", score = "bic", features = "coarse"}``.
Specs are checked when the params file is read, so a typo fails before any work is done.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from sklearn.base import BaseEstimator
from sklearn.dummy import DummyClassifier
from sklearn.ensemble import RandomForestClassifier
from sklearn.neighbors import KNeighborsClassifier
from sklearn.tree import DecisionTreeClassifier

from pipeline.features.discretise import Discretiser
from pipeline.models.bayesnet import BayesNetClassifier
from pipeline.models.kth_set_knn import KthSetKNN
from pipeline.models.sensor_model import SensorModel
from pipeline.params import ParamsError, reject_unknown

# Options every kind accepts: which configurations it runs on and how readings become features.
COMMON = {
    "kind": None,
    "label": "",  # human-readable name for the report
    "configs": ("24", "4", "2"),
    "features": "raw",  # "raw" readings, or "coarse": 24 sonars -> arc minima (24-sensor only)
    "ignore_features": (),
}
DISCRETISER = {"discretiser": None, "max_bins": 8, "n_bins": 4, "thresholds": None}
KINDS: dict[str, dict[str, Any]] = {
    "bayesnet": {
        **DISCRETISER,
        "discretiser": "mdl",
        "structure": "hill_climb",
        "score": "bic",
        "cpt_estimator": "bdeu",
        "equivalent_sample_size": 10.0,
        "max_indegree": None,
    },
    "kth_set_knn": {**DISCRETISER, "n_sets": 1, "tie_step": 1, "balance": False,
                    "scale": False},
    "knn": {"n_neighbors": 5, "scale": False, "weights": "uniform"},
    "decision_tree": {"max_depth": None, "min_samples_leaf": 1, "class_weight": None},
    "random_forest": {"n_estimators": 100, "max_depth": None, "min_samples_leaf": 1,
                      "class_weight": None},
    "majority": {},
}


def validate_spec(name: str, spec: Mapping[str, Any], where: str) -> dict[str, Any]:
    """The spec with defaults filled in; unknown kinds and keys raise ParamsError."""
    kind = spec.get("kind")
    if kind not in KINDS:
        raise ParamsError(f"{where}.{name}: kind must be one of {', '.join(KINDS)}, got {kind!r}")
    allowed = {**COMMON, **KINDS[kind]}
    reject_unknown(spec, allowed, f"{where}.{name}")
    full = {**allowed, **spec}
    if full["features"] not in ("raw", "coarse"):
        raise ParamsError(f"{where}.{name}.features: 'raw' or 'coarse', got {full['features']!r}")
    bad = [c for c in full["configs"] if c not in COMMON["configs"]]
    if bad:
        raise ParamsError(f"{where}.{name}.configs: unknown configurations {bad}")
    return full


def _discretiser(spec: Mapping[str, Any], seed: int) -> Discretiser | None:
    if spec.get("discretiser") is None:
        return None
    thresholds = spec.get("thresholds")
    return Discretiser(
        method=spec["discretiser"],
        max_bins=spec["max_bins"],
        n_bins=spec["n_bins"],
        thresholds=dict(thresholds) if thresholds else None,
        random_state=seed,
    )


def _classifier(spec: Mapping[str, Any], seed: int) -> BaseEstimator:
    kind = spec["kind"]
    if kind == "bayesnet":
        return BayesNetClassifier(
            structure=spec["structure"],
            score=spec["score"],
            cpt_estimator=spec["cpt_estimator"],
            equivalent_sample_size=spec["equivalent_sample_size"],
            max_indegree=spec["max_indegree"],
        )
    if kind == "kth_set_knn":
        return KthSetKNN(n_sets=spec["n_sets"], tie_step=spec["tie_step"],
                         balance=spec["balance"], random_state=seed)
    if kind == "knn":
        return KNeighborsClassifier(n_neighbors=spec["n_neighbors"], weights=spec["weights"])
    if kind == "decision_tree":
        return DecisionTreeClassifier(max_depth=spec["max_depth"],
                                      min_samples_leaf=spec["min_samples_leaf"],
                                      class_weight=spec["class_weight"], random_state=seed)
    if kind == "random_forest":
        # n_jobs=1: the stages already run one job per core.
        return RandomForestClassifier(n_estimators=spec["n_estimators"],
                                      max_depth=spec["max_depth"],
                                      min_samples_leaf=spec["min_samples_leaf"],
                                      class_weight=spec["class_weight"], random_state=seed,
                                      n_jobs=1)
    return DummyClassifier(strategy="most_frequent")


def build_model(
    spec: Mapping[str, Any], n_sensors: int, arcs: Mapping[str, Sequence[int]], seed: int
) -> SensorModel:
    """A fresh, unfitted model for a configuration with ``n_sensors`` readings per sample."""
    coarse = spec["features"] == "coarse" and n_sensors == 24
    return SensorModel(
        estimator=_classifier(spec, seed),
        coarse_arcs=dict(arcs) if coarse else None,
        scale=bool(spec.get("scale", False)),
        discretiser=_discretiser(spec, seed),
        ignore_features=tuple(spec["ignore_features"]),
    )
