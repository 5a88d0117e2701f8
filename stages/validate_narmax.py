"""Stage validate_narmax: blocked cross-validation of the NARMAX models.

Never one run on both sides: E3's 16 runs are split by run; E1's single demonstration by
contiguous time blocks with a gap of ``gap`` scans each side. The real CARMEN Intel log (a person
driving) gets blocked folds too, with an ARX model of ω (output lags) so one-step and free-run
errors differ; static models (all lags 0) have one-step = free run.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.graph import Stage

log = logging.getLogger("pipeline")


@dataclass(frozen=True)
class Params:
    e1_folds: int = 5
    gap: int = 8  # scans (2 s at 4 Hz) left out of training each side of a test block
    e3_folds: int = 4  # 4 runs per fold of the 16
    real_log: str = "intel"  # a scan table of ingest_mcap; "" skips it
    real_fov_deg: float = 180.0  # the CARMEN SICK scanner covers 180°
    real_output_lags: tuple[int, ...] = (1, 2)
    real_criterion: str = "bic"
    real_folds: int = 5
    real_gap: int = 20


def _wall_folds(table: pd.DataFrame, fitted: dict, params, fit_params) -> dict:
    from pipeline.evaluation.regression_metrics import pooled, regression_metrics
    from pipeline.evaluation.splits import blocked_kfold
    from stages.fit_narmax import fit_wall, wall_frame

    out = {}
    for variant, model in fitted.items():
        folds: dict[str, list] = {"v": [], "omega": []}
        for train, test in blocked_kfold(len(table), params.e1_folds, params.gap):
            controller = fit_wall(table.iloc[train], fit_params.e1, model["inputs"],
                                  fit_params.seed)
            U, X = wall_frame(table.iloc[test], model["inputs"])
            pred = controller.predict(U, X)
            for k, name in enumerate(("v", "omega")):
                folds[name].append(regression_metrics(table[name].to_numpy()[test], pred[:, k]))
        out[variant] = {name: {"one_step": pooled(f), "free_run": "= one_step (static model)",
                               "folds": f} for name, f in folds.items()}
    return out


def _route_folds(table: pd.DataFrame, params, fit_params) -> dict:
    from pipeline.evaluation.regression_metrics import pooled, regression_metrics
    from pipeline.evaluation.splits import blocked_kfold
    from pipeline.features.narmax_inputs import SECTORS
    from stages.fit_narmax import fit_route

    out = {}
    for label, k in (("regions", fit_params.e2.n_regions), ("single", 1)):
        folds = []
        for train, test in blocked_kfold(len(table), params.e1_folds, params.gap):
            controller = fit_route(table.iloc[train], fit_params.e2, k, fit_params.seed)
            part = table.iloc[test]
            pred = controller.predict(part[SECTORS].to_numpy(), part[SECTORS])[:, 0]
            folds.append(regression_metrics(part["omega"].to_numpy(), pred))
        out[label] = {"omega": {"one_step": pooled(folds), "free_run": "= one_step",
                                "folds": folds}}
    return out


def _avoid_folds(table: pd.DataFrame, params, fit_params) -> dict:
    from pipeline.evaluation.regression_metrics import pooled, regression_metrics
    from pipeline.features.narmax_inputs import SECTORS
    from stages.fit_narmax import avoid_model

    runs = np.sort(table["run"].unique())
    folds = []
    for k in range(params.e3_folds):
        held = runs[k::params.e3_folds]
        test = table["run"].isin(held).to_numpy()
        model = avoid_model(fit_params.e3).fit(table.loc[~test, SECTORS],
                                               table.loc[~test, "omega"],
                                               groups=table.loc[~test, "run"])
        pred = model.predict(table.loc[test, SECTORS])
        folds.append({**regression_metrics(table.loc[test, "omega"], pred),
                      "test_runs": held.tolist(), "terms": [r["term"] for r in
                                                            model.term_table()]})
    return {"omega": {"one_step": pooled(folds), "free_run": "= one_step (static model)",
                      "folds": folds}}


def _real_log(folder: Path, params: Params) -> dict | None:
    from pipeline.evaluation.regression_metrics import pooled, regression_metrics
    from pipeline.evaluation.splits import blocked_kfold
    from pipeline.features.narmax_inputs import SECTORS, sector_frame
    from pipeline.io.mcap_reader import read_scan_table
    from pipeline.models.narmax import NarmaxRegressor

    path = folder / f"{params.real_log}.parquet"
    if not params.real_log or not path.exists():
        return None
    scalars, ranges = read_scan_table(path)
    U = sector_frame(scalars, ranges, params.real_fov_deg)
    omega = scalars["omega"].to_numpy()
    # Scans without a velocity (unpaired) are left out, and each gap they leave starts a new
    # run: no lag reaches across one.
    keep = np.flatnonzero(np.isfinite(omega) & np.isfinite(U.to_numpy()).all(axis=1))
    runs_all = _segments(keep)
    U, omega = U.iloc[keep].reset_index(drop=True), omega[keep]
    out = {"log": params.real_log, "n_scans": len(scalars), "n_used": len(omega),
           "fov_deg": params.real_fov_deg}
    for label, lags in (("static", ()), ("arx", tuple(params.real_output_lags))):
        one, free, equations = [], [], []
        for train, test in blocked_kfold(len(omega), params.real_folds, params.real_gap):
            model = NarmaxRegressor(degree=1, output_lags=lags, criterion=params.real_criterion,
                                    input_names=SECTORS, output_name="omega")
            breaks = (np.diff(train) > 1) | (np.diff(runs_all[train]) != 0)
            groups = np.concatenate([[0], np.cumsum(breaks)])
            model.fit(U.iloc[train], omega[train], groups=groups)
            test_groups = runs_all[test]
            one.append(regression_metrics(omega[test], model.predict(
                U.iloc[test], omega[test], groups=test_groups)))
            free.append(regression_metrics(omega[test], model.simulate(
                U.iloc[test], omega[test], groups=test_groups)))
            equations.append(model.equation(output_label="ω"))
        out[label] = {"one_step": pooled(one), "free_run": pooled(free), "folds_one_step": one,
                      "folds_free_run": free, "equation_fold0": equations[0]}
    return out


def _segments(index: np.ndarray) -> np.ndarray:
    """Run labels of an index set: a jump (the left-out block) starts a new run, so no lag
    reaches across it."""
    return np.concatenate([[0], np.cumsum(np.diff(index) > 1)])


def _run(inputs: dict, params: Params) -> dict:
    from pipeline.params import build
    from stages.fit_narmax import Params as FitParams
    from stages.fit_narmax import load_demo

    models = inputs["narmax_models"]
    folder = Path(inputs["narmax_demo_scans"])
    fit_params = build(FitParams, models["fit_params"], "narmax_models fit_params")
    wall = load_demo(folder, models["e1_demo"])
    avoid = load_demo(folder, models["e3"]["demo"])
    route = load_demo(folder, models["e2"]["demo"])
    result = {"e1": _wall_folds(wall, models["e1"], params, fit_params),
              "e2": _route_folds(route, params, fit_params),
              "e3": _avoid_folds(avoid, params, fit_params),
              "real": _real_log(Path(inputs["scan_tables"]), params)}
    for variant, res in result["e1"].items():
        log.info("validate_narmax: E1 %s: NRMSE v %.3f, ω %.3f", variant,
                 res["v"]["one_step"]["nrmse"], res["omega"]["one_step"]["nrmse"])
    for label, res in result["e2"].items():
        log.info("validate_narmax: E2 %s: NRMSE ω %.3f", label, res["omega"]["one_step"]["nrmse"])
    log.info("validate_narmax: E3 ω NRMSE %.3f (folds by run)",
             result["e3"]["omega"]["one_step"]["nrmse"])
    if result["real"]:
        for label in ("static", "arx"):
            r = result["real"][label]
            log.info("validate_narmax: %s %s ω NRMSE one-step %.3f, free run %.3f",
                     params.real_log, label, r["one_step"]["nrmse"], r["free_run"]["nrmse"])
    return {"narmax_validation": result}


def run(inputs: dict, params: Params) -> dict:
    import sklearn.cluster  # noqa: F401  (loads its OpenMP runtime, so the limit covers it)
    from threadpoolctl import threadpool_limits

    # Small matrices, 2 shared cores: BLAS/OpenMP threads only spin (k-means 5x slower).
    with threadpool_limits(1):
        return _run(inputs, params)


STAGE = Stage(
    name="validate_narmax",
    run=run,
    inputs=("narmax_models", "narmax_demo_scans", "scan_tables"),
    outputs=("narmax_validation",),
    params_type=Params,
    description="blocked folds (by run, by time block) for the NARMAX models and a real log",
)
