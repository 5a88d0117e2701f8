"""Stage fit_narmax_colour: E4 colour-dependent turning (red -> right, green -> left).

The demonstrations' scan tables carry the laser intensities; the colour index c (1 green,
2 red) of the nearest obstacle is read from them by intensity bands (params) and held while
nothing coloured is in view. ω is fitted as a degree-2 NARMAX of u1..u11 and c with the
published model's 21 terms (FROLS, then the refinement pass), and validated on blocked folds
by run (never one run on both sides; static model: one step = free run). The published
21-term polynomial is scored on the same data, and plain greedy FROLS is kept for comparison.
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
INPUTS = [f"u{k}" for k in range(1, 12)] + ["c"]


@dataclass(frozen=True)
class Params:
    demos: tuple[str, ...] = ("e4_green", "e4_red")
    bands: dict[str, float] = field(default_factory=lambda: {"green": 300.0, "red": 700.0})
    tolerance: float = 25.0  # intensity units either side of a band
    degree: int = 2
    n_terms: int = 21  # the published model's size
    refine: str = "prune"  # "prune" (backward elimination), "iofr" (iterative OFR), "none"
    folds: int = 5  # by run
    v: float = 0.1  # m/s in the closed loop, clamped (the study clamps v in Exp. 3)
    compare_refinements: bool = True  # the other two selections on the same folds too


def load_colour_demos(folder: Path, demos: tuple[str, ...], bands: dict[str, float],
                      tolerance: float) -> pd.DataFrame:
    """All runs of the E4 demonstrations: run, t, v, omega, x, y, u1..u11, c (held), with the
    scans before the first coloured return left out (c unknown there)."""
    from pipeline.features.narmax_inputs import colour_index, hold_colour, sector_frame
    from pipeline.io.mcap_reader import read_scan_intensities, read_scan_table

    tables, run = [], 0
    for demo in demos:
        paths = sorted(folder.glob(f"{demo}_run*.parquet"))
        if not paths:
            raise FileNotFoundError(f"{folder}: no scan tables of demonstration {demo!r}")
        for path in paths:
            scalars, ranges = read_scan_table(path)
            intensities = read_scan_intensities(path)
            if intensities is None:
                raise ValueError(f"{path}: the scans carry no intensities, so the colour "
                                 "index c cannot be read")
            table = scalars[["t", "v", "omega", "x", "y", "theta"]].copy()
            table.insert(0, "run", run)
            table.insert(1, "demo", demo)
            table = pd.concat([table, sector_frame(scalars, ranges)], axis=1)
            table["c"] = hold_colour(colour_index(ranges, intensities, bands, tolerance))
            tables.append(table[table["c"] > 0])
            run += 1
    return pd.concat(tables, ignore_index=True)


def colour_model(params: Params):
    from pipeline.models.narmax import NarmaxRegressor

    return NarmaxRegressor(degree=params.degree, n_terms=params.n_terms,
                           prune=params.refine == "prune", iofr=params.refine == "iofr",
                           input_names=INPUTS,
                           output_name="omega")


def published_omega(table: pd.DataFrame) -> np.ndarray:
    from pipeline.models.narmax.published import COLOUR_NAMES, COLOUR_TURNING, evaluate

    return evaluate(COLOUR_TURNING, COLOUR_NAMES, table[COLOUR_NAMES].to_numpy())


def blocked_folds(table: pd.DataFrame, params: Params) -> dict[str, Any]:
    """Folds by run: every ``folds``-th run held out; the published polynomial scored on the
    same test runs."""
    from pipeline.evaluation.regression_metrics import pooled, regression_metrics

    runs = np.sort(table["run"].unique())
    ours, published = [], []
    for k in range(params.folds):
        held = runs[k::params.folds]
        test = table["run"].isin(held).to_numpy()
        model = colour_model(params).fit(table.loc[~test, INPUTS], table.loc[~test, "omega"])
        truth = table.loc[test, "omega"].to_numpy()
        ours.append({**regression_metrics(truth, model.predict(table.loc[test, INPUTS])),
                     "test_runs": held.tolist()})
        published.append(regression_metrics(truth, published_omega(table[test])))
    return {"omega": {"one_step": pooled(ours), "free_run": "= one_step (static model)",
                      "folds": ours},
            "published_polynomial": {"one_step": pooled(published), "folds": published}}


def sign_agreement(c: np.ndarray, omega: np.ndarray) -> dict[str, float]:
    """Share of steps with ω > 0 at green (c = 1) and ω < 0 at red (c = 2)."""
    green, red = c == 1, c == 2
    return {"green_omega_positive": float(np.mean(omega[green] > 0)) if green.any() else None,
            "red_omega_negative": float(np.mean(omega[red] < 0)) if red.any() else None}


def _run(inputs: dict, params: Params) -> dict:
    from dataclasses import replace

    from pipeline.models.narmax import NarmaxRegressor

    if params.refine not in ("prune", "iofr", "none"):
        raise ValueError(f"fit_narmax_colour.refine must be 'prune', 'iofr' or 'none', got "
                         f"{params.refine!r}")
    table = load_colour_demos(Path(inputs["narmax_demo_scans"]), params.demos, params.bands,
                              params.tolerance)
    model = colour_model(params).fit(table[INPUTS], table["omega"])
    greedy = NarmaxRegressor(**{**model.get_params(), "prune": False, "iofr": False}).fit(
        table[INPUTS], table["omega"])
    validation = blocked_folds(table, params)
    # The three selections side by side on the same folds (the stage's model is ``refine``).
    comparison = {r: blocked_folds(table, replace(params, refine=r))["omega"]["one_step"]
                  for r in ("none", "prune", "iofr")
                  if r != params.refine and params.compare_refinements}
    comparison[params.refine] = validation["omega"]["one_step"]
    log.info("fit_narmax_colour: %d samples, %d runs: %s", len(table), table["run"].nunique(),
             model.equation(output_label="ω"))
    log.info("fit_narmax_colour: blocked folds by run: nRMSE %.3f (published polynomial %.3f)",
             validation["omega"]["one_step"]["nrmse"],
             validation["published_polynomial"]["one_step"]["nrmse"])
    c, omega = table["c"].to_numpy(), table["omega"].to_numpy()
    return {"narmax_colour_models": {
        "model": model.to_dict(), "equation": model.equation(output_label="ω"),
        "term_table": model.term_table(), "greedy_model": greedy.to_dict(),
        "greedy_equation": greedy.equation(output_label="ω"),
        "validation": validation, "refinement_folds": comparison, "n_samples": len(table),
        "n_runs": int(table["run"].nunique()),
        "demos": list(params.demos), "bands": dict(params.bands), "tolerance": params.tolerance,
        "v": params.v, "demonstration_signs": sign_agreement(c, omega),
        "samples_per_colour": {"green": int(np.sum(c == 1)), "red": int(np.sum(c == 2))}}}


def run(inputs: dict, params: Params) -> dict:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):  # small matrices, 2 shared cores: BLAS threads only spin
        return _run(inputs, params)


STAGE = Stage(
    name="fit_narmax_colour",
    run=run,
    inputs=("narmax_demo_scans",),
    outputs=("narmax_colour_models",),
    params_type=Params,
    description="E4 colour turning: degree-2 NARMAX of u1..u11 and the colour index c",
)
