"""Stage validate: every model x sensor configuration x protocol, on the real UCI logs.

Each (configuration, model, protocol) is an independent job, run in parallel; results are the
same whatever the number of jobs, because every job draws its randomness from the one seed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import joblib
from tqdm import tqdm

from pipeline.evaluation.cross_validation import cross_validate
from pipeline.evaluation.splits import PROTOCOLS, make_splits
from pipeline.io.uci import ACTIONS, sensor_matrix
from pipeline.models.zoo import build_model, validate_spec
from pipeline.parallel import budgeted
from pipeline.params import ParamsError
from pipeline.stage import Stage

CONFIGS = ("24", "4", "2")
#: Protocols whose few test samples are listed one by one, as in the original study's tables.
SAMPLE_TABLE_PROTOCOLS = ("static", "dynamic")
#: The protocol whose out-of-fold predictions are kept (every sample answered once, by a model
#: that saw neither it nor its neighbours): the open-loop replay on the real log uses them.
OOF_PROTOCOL = "blocked_10fold"


@dataclass(frozen=True)
class Params:
    seed: int = 0
    protocols: list[str] = field(default_factory=lambda: list(PROTOCOLS))
    blocked_gap: int = 9  # samples (1 s) dropped from training on each side of a test block
    n_jobs: int = 2
    models: dict[str, dict[str, Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        unknown = [p for p in self.protocols if p not in PROTOCOLS]
        if unknown:
            raise ParamsError(f"unknown protocols {unknown}; known: {', '.join(PROTOCOLS)}")
        if not self.models:
            raise ParamsError("no models to validate ([validate.models] is empty)")
        for name, spec in self.models.items():
            self.models[name] = validate_spec(name, spec, "models")


def _job(config: str, models: list[tuple[str, dict]], protocol: str, table, arcs: dict,
         params: Params) -> list[tuple[str, str, str, dict]]:
    """One protocol on one configuration, for models that share their fits (see
    :func:`_fit_group`): run in one process, the later ones reuse the Bayesian network the first
    learned on each fold (``pipeline/models/bayesnet.py``)."""
    X, y = sensor_matrix(table)
    splits = make_splits(protocol, y, params.seed, params.blocked_gap)
    out = []
    for model, spec in models:
        result = cross_validate(
            lambda spec=spec: build_model(spec, X.shape[1], arcs, params.seed),
            X, y, splits, ACTIONS,
            keep_samples=protocol in SAMPLE_TABLE_PROTOCOLS,
            sample_ids=table["sample"].to_numpy(),
            keep_predictions=protocol == OOF_PROTOCOL,
        )
        out.append((config, model, protocol, result))
    return out


def _fit_group(name: str, spec: dict) -> str:
    """Bayesian networks that differ only in the evidence they answer from (and their label)
    learn the same network on each fold: one group, one job. Any other model is its own."""
    if spec["kind"] != "bayesnet":
        return name
    return repr(sorted((k, v) for k, v in spec.items()
                       if k not in ("label", "ignore_features", "configs")))


def run(inputs: dict, params: Params) -> dict:
    arcs = inputs["uci_coarse_check"]["arcs"]
    jobs = []
    for config in CONFIGS:
        groups: dict[str, list[tuple[str, dict]]] = {}
        for name, spec in params.models.items():
            if config in spec["configs"]:
                groups.setdefault(_fit_group(name, spec), []).append((name, spec))
        for models in groups.values():
            for protocol in params.protocols:
                jobs.append((config, models, protocol, inputs[f"uci_readings_{config}"], arcs,
                             params))
    # Slow jobs first so the last worker is not left alone with the longest one.
    jobs.sort(key=lambda job: (job[1][0][1]["kind"] != "bayesnet", -len(job[1]),
                               job[2] == "static"))
    parallel = joblib.Parallel(n_jobs=budgeted(params.n_jobs), return_as="generator_unordered")
    results: dict = {}
    oof: dict = {}
    progress = tqdm(parallel(joblib.delayed(_job)(*job) for job in jobs), total=len(jobs),
                    desc="validate", unit="job", disable=None)
    for outcome in progress:
        for config, model, protocol, result in outcome:
            if "oof_predictions" in result:  # kept apart: metrics documents copy "uci"
                oof.setdefault(config, {})[model] = result.pop("oof_predictions")
            results.setdefault(config, {}).setdefault(model, {})[protocol] = result
    ordered = {
        c: {m: {p: results[c][m][p] for p in params.protocols} for m in params.models
            if m in results[c]}
        for c in CONFIGS if c in results
    }
    models = {name: {k: (list(v) if isinstance(v, tuple) else v) for k, v in spec.items()}
              for name, spec in params.models.items()}
    # JSON artifacts are written with sorted keys; these lists keep the params file's order.
    return {"uci_validation": {"uci": ordered, "models": models, "seed": params.seed,
                               "blocked_gap": params.blocked_gap,
                               "order": {"configs": list(ordered), "models": list(params.models),
                                         "protocols": list(params.protocols)},
                               "oof_predictions": {"protocol": OOF_PROTOCOL, "predictions": {
                                   c: {m: oof[c][m] for m in params.models if m in oof[c]}
                                   for c in CONFIGS if c in oof}}}}


STAGE = Stage(
    name="validate",
    run=run,
    inputs=("uci_readings_24", "uci_readings_4", "uci_readings_2", "uci_coarse_check"),
    outputs=("uci_validation",),
    params_type=Params,
    description="k-fold validation: static, dynamic, stratified and blocked protocols",
)
