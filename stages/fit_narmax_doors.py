"""Stage fit_narmax_doors: E6, extended bootstrapping (the study's Exp. 6).

The route of E5, a wait at the pillar until it is taken away, then two door-like openings.
Inputs per logged scan: v_r and ω_r, the learned E5 polynomials (``fit_narmax_bootstrap``)
evaluated on the scan; the sectors u1..u11; and the state flag s (1 once the pillar, having
been reached, is no longer in view: ``features.narmax_bootstrap.removed_flag``). v_c and ω_c
are NARMAX models of those 13 inputs; fixing s = 0 gives back the route follower and s = 1
the door-traversal controller the polynomial contains (published: v_c = v_r + 0.1 s).
Validated on blocked folds by run.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipeline.stage import Stage

log = logging.getLogger("pipeline")
SECTORS = [f"u{k}" for k in range(1, 12)]
INPUTS = ["v_r", "omega_r", *SECTORS, "s"]


@dataclass(frozen=True)
class Params:
    demo: str = "e6_doors"
    degree: int = 2  # as published (ω_r², s·ω_r, s·u4, ...)
    criterion: str = "bic"  # the model's size (one FROLS pass scores every size)
    refine: str = "none"
    # Beside it, a model of the published sizes (superset + backward elimination), driven too
    published_n_terms: dict[str, int] = field(default_factory=lambda: {"v": 2, "omega": 17})
    folds: int = 5  # by run


def door_table(inputs: dict, demo: str) -> pd.DataFrame:
    """The E5 inputs of every scan of ``demo``, v_r and ω_r from the E5 models, and s."""
    from pipeline.features.narmax_bootstrap import removed_flag
    from pipeline.models.narmax import NarmaxRegressor
    from stages.fit_narmax_bootstrap import INPUTS as E5_INPUTS
    from stages.fit_narmax_bootstrap import FlagParams, bootstrap_table, sub_controllers

    boot, colour = inputs["narmax_bootstrap_models"], inputs["narmax_colour_models"]
    flags = FlagParams.stored(boot)
    omega_o, omega_t = sub_controllers(inputs)
    table = bootstrap_table(Path(inputs["narmax_demo_scans"]), demo, flags, omega_o, omega_t,
                            colour["bands"], colour["tolerance"])
    X = table[E5_INPUTS].to_numpy(dtype=np.float64)
    for out, name in (("v", "v_r"), ("omega", "omega_r")):
        table[name] = NarmaxRegressor.from_dict(boot["models"][out]).predict_array(X)
    table["s"] = removed_flag(table["d"], table["target_seen"], table["run"])
    return table


def door_model(params: Params, output: str, published_size: bool = False):
    from pipeline.models.narmax import NarmaxRegressor

    if published_size:
        return NarmaxRegressor(degree=params.degree, n_terms=params.published_n_terms[output],
                               prune=True, input_names=INPUTS, output_name=output)
    return NarmaxRegressor(degree=params.degree, criterion=params.criterion,
                           prune=params.refine == "prune", iofr=params.refine == "iofr",
                           input_names=INPUTS, output_name=output)


def blocked_folds(table: pd.DataFrame, params: Params) -> dict[str, Any]:
    from pipeline.evaluation.regression_metrics import folds_by_run

    return {out: folds_by_run(table, INPUTS, out, lambda o=out: door_model(params, o), params.folds)
            for out in ("v", "omega")}


def _run(inputs: dict, params: Params) -> dict:
    table = door_table(inputs, params.demo)
    fitted = {out: door_model(params, out).fit(table[INPUTS], table[out])
              for out in ("v", "omega")}
    small = {out: door_model(params, out, published_size=True).fit(table[INPUTS], table[out])
             for out in ("v", "omega")}
    labels = {"v": "v_c", "omega": "ω_c"}
    subs = {f"s={s}": {out: m.fix({"s": s}).equation(output_label=labels[out])
                       for out, m in fitted.items()} for s in (0, 1)}
    validation = blocked_folds(table, params)
    for out, model in fitted.items():
        log.info("fit_narmax_doors: %s (%d terms): %s; folds by run nRMSE %.3f", out,
                 len(model.terms_), model.equation(output_label=labels[out]),
                 validation[out]["one_step"]["nrmse"])
    return {"narmax_doors_models": {
        "models": {out: m.to_dict() for out, m in fitted.items()},
        "equations": {out: m.equation(output_label=labels[out]) for out, m in fitted.items()},
        "term_tables": {out: m.term_table() for out, m in fitted.items()},
        "sub_controllers": subs, "validation": validation, "n_samples": len(table),
        "published_size": {
            "models": {out: m.to_dict() for out, m in small.items()},
            "equations": {out: m.equation(output_label=labels[out]) for out, m in small.items()},
            "sub_controllers": {f"s={s}": {out: m.fix({"s": s}).equation(
                output_label=labels[out]) for out, m in small.items()} for s in (0, 1)}},
        "n_runs": int(table["run"].nunique()), "demo": params.demo,
        "s_share": float(table["s"].mean())}}


def run(inputs: dict, params: Params) -> dict:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):  # small matrices, 2 shared cores: BLAS threads only spin
        return _run(inputs, params)


STAGE = Stage(
    name="fit_narmax_doors",
    run=run,
    inputs=("narmax_demo_scans", "narmax_models", "narmax_colour_models",
            "narmax_bootstrap_models"),
    outputs=("narmax_doors_models",),
    params_type=Params,
    description="E6 extended bootstrapping: v_c, ω_c over v_r, ω_r, u1..u11 and the state s",
)
