"""Stage discretise: the final models' discrete states and cut points, learned on the whole log.

The 24-sensor configuration is discretised through its coarse-coded arcs (a table over 24
discretised sonars would be far too large for a Bayesian network to learn from 5456 samples).
Cross-validation does not use these cut points: it learns its own in every training fold.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pipeline.features.discretise import METHODS, Discretiser
from pipeline.io.uci import sensor_matrix
from pipeline.params import ParamsError
from pipeline.stage import Stage

#: Configuration -> the input artifact whose sensor columns it discretises.
SOURCES = {"24": "uci_coarse", "4": "uci_readings_4", "2": "uci_readings_2"}


@dataclass(frozen=True)
class Params:
    method: str = "mdl"
    max_bins: int = 8
    n_bins: int = 4  # for method = "quantile"
    thresholds: dict[str, list[float]] = field(default_factory=dict)  # for method = "fixed"

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ParamsError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")


def run(inputs: dict, params: Params) -> dict:
    outputs: dict = {}
    cut_points: dict = {}
    for config, source in SOURCES.items():
        table = inputs[source]
        X, y = sensor_matrix(table)
        discretiser = Discretiser(
            method=params.method, max_bins=params.max_bins, n_bins=params.n_bins,
            thresholds=dict(params.thresholds) or None,
        ).fit(X, y)
        states = table[["sample", "t"]].copy()
        codes = discretiser.transform(X)
        for j, name in enumerate(X.columns):
            states[name] = codes[:, j]
        states["action"] = table["action"]
        outputs[f"uci_states_{config}"] = states
        cut_points[config] = {
            "discretiser": discretiser.to_dict(),
            "state_labels": {name: discretiser.state_labels(j) for j, name in enumerate(X.columns)},
        }
    outputs["uci_cut_points"] = cut_points
    return outputs


STAGE = Stage(
    name="discretise",
    run=run,
    inputs=tuple(dict.fromkeys(SOURCES.values())),
    outputs=(*(f"uci_states_{c}" for c in SOURCES), "uci_cut_points"),
    params_type=Params,
    description="cut points (supervised MDL by default) and discrete states per configuration",
)
