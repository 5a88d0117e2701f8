"""Stage fit_bayesnet: the final Bayesian networks, one per configuration and structure.

Each model is stored as JSON with its cut points, structure, CPTs and compiled posterior table,
so it can be inspected and loaded without pgmpy having to re-learn anything.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from pipeline.io.uci import sensor_matrix
from pipeline.models.bayesnet import BayesNetClassifier
from pipeline.params import ParamsError
from pipeline.stage import Stage

log = logging.getLogger("pipeline")
CONFIGS = ("24", "4", "2")
STRUCTURES = ("hill_climb", "naive_bayes", "tan")


@dataclass(frozen=True)
class Params:
    variants: list[str] = field(default_factory=lambda: list(STRUCTURES))
    score: str = "bic"
    cpt_estimator: str = "bdeu"
    equivalent_sample_size: float = 10.0

    def __post_init__(self) -> None:
        bad = [v for v in self.variants if v not in STRUCTURES]
        if bad:
            raise ParamsError(f"variants {bad}: structures are {', '.join(STRUCTURES)}")


def run(inputs: dict, params: Params) -> dict:
    models: dict = {}
    for config in CONFIGS:
        states = inputs[f"uci_states_{config}"]
        X, y = sensor_matrix(states)
        cuts = inputs["uci_cut_points"][config]
        n_states = [len(c) + 1 for c in cuts["discretiser"]["cut_points"]]
        for variant in params.variants:
            model = BayesNetClassifier(
                structure=variant, score=params.score, cpt_estimator=params.cpt_estimator,
                equivalent_sample_size=params.equivalent_sample_size, n_states=n_states,
            ).fit(X.astype(np.int64), y)
            accuracy = float(np.mean(model.predict(X.astype(np.int64)) == y))
            log.info("fit_bayesnet: %s sensors, %s: %d edges, training accuracy %.4f",
                     config, variant, len(model.edges_), accuracy)
            models.setdefault(config, {})[variant] = {
                "training_accuracy": accuracy,
                "cpt_sizes": model.cpt_sizes(),
                "discretiser": cuts["discretiser"],
                "state_labels": cuts["state_labels"],
                "model": model.to_dict(),
            }
    return {"bayesnet_models": models}


STAGE = Stage(
    name="fit_bayesnet",
    run=run,
    inputs=(*(f"uci_states_{c}" for c in CONFIGS), "uci_cut_points"),
    outputs=("bayesnet_models",),
    params_type=Params,
    description="Bayesian networks (pgmpy) on the discrete states, posterior tables compiled",
)
