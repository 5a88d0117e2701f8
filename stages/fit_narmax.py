"""Stage fit_narmax: transparent polynomial controllers from the 4 Hz demonstrations.

E1 (right-wall following): k-means regions of u1..u11, and per region ARMAX models of v and ω
in û1 (min sector) and û2 (rightmost sector), or in all eleven sectors. E2 (route learning):
k = 5 regions with ω per region from u1..u11, and one polynomial for the whole route. E3
(obstacle avoidance): one ARMAX model of ω in u1..u11 with a fixed number of terms, v clamped
as the study did (and, beyond it, a learned v). Stored as JSON: centres,
terms (factors), coefficients and ERR — no pickle.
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


@dataclass(frozen=True)
class WallParams:
    demo: str = "e1_wall"
    n_regions: int = 3
    n_init: int = 10
    criterion: str = "bic"  # terms per region model chosen by this criterion (one FROLS pass)
    # variant -> model inputs: the published reduced pair, and all eleven sectors
    variants: dict[str, list[str]] = field(default_factory=lambda: {
        "published_inputs": ["uhat1", "uhat2"]})


@dataclass(frozen=True)
class AvoidParams:
    demo: str = "e3_avoid"
    n_terms: int = 6  # the published model has 6 terms
    v: float = 0.1  # m/s, clamped as in the study
    # Beyond the study: v learned too (the demonstrator slows near obstacles), by this criterion
    v_degree: int = 2
    v_criterion: str = "bic"
    v_max: float = 0.2  # the learned v is clipped to [0, v_max]


@dataclass(frozen=True)
class RouteParams:
    demo: str = "e2_route"
    n_regions: int = 5  # published k = 5
    n_init: int = 10
    criterion: str = "bic"
    v: float = 0.15  # m/s, clamped as in the study


@dataclass(frozen=True)
class Params:
    seed: int = 0
    e1: WallParams = field(default_factory=WallParams)
    e2: RouteParams = field(default_factory=RouteParams)
    e3: AvoidParams = field(default_factory=AvoidParams)


def load_demo(folder: Path, demo: str) -> pd.DataFrame:
    """All runs of one demonstration: run, t, v, omega, x, y, theta and u1..u11."""
    from pipeline.features.narmax_inputs import sector_frame
    from pipeline.io.mcap_reader import read_scan_table

    paths = sorted(folder.glob(f"{demo}_run*.parquet"))
    if not paths:
        raise FileNotFoundError(f"{folder}: no scan tables of demonstration {demo!r}")
    tables = []
    for k, path in enumerate(paths):
        scalars, ranges = read_scan_table(path)
        table = scalars[["t", "v", "omega", "x", "y", "theta"]].copy()
        table.insert(0, "run", k)
        tables.append(pd.concat([table, sector_frame(scalars, ranges)], axis=1))
    return pd.concat(tables, ignore_index=True)


def wall_controller(params: WallParams, inputs: list[str], seed: int):
    from pipeline.models.narmax import NarmaxRegressor
    from pipeline.models.regions import RegionController

    est = {out: NarmaxRegressor(degree=1, criterion=params.criterion, input_names=inputs,
                                output_name=out) for out in ("v", "omega")}
    return RegionController(est, n_regions=params.n_regions, seed=seed, n_init=params.n_init)


def wall_frame(table: pd.DataFrame, inputs: list[str]) -> tuple[np.ndarray, pd.DataFrame]:
    """(U, X): the sectors to cluster, and the models' inputs by name."""
    from pipeline.features.narmax_inputs import SECTORS, input_matrix

    U = table[SECTORS].to_numpy()
    return U, pd.DataFrame(input_matrix(U, inputs), columns=inputs, index=table.index)


def fit_wall(table: pd.DataFrame, params: WallParams, inputs: list[str], seed: int):
    U, X = wall_frame(table, inputs)
    return wall_controller(params, inputs, seed).fit(U, X, {"v": table["v"].to_numpy(),
                                                            "omega": table["omega"].to_numpy()})


def fit_route(table: pd.DataFrame, params: RouteParams, n_regions: int, seed: int):
    """ω per k-means region from all eleven sectors (``n_regions`` = 1: one polynomial for
    the whole route, the baseline the study says fails)."""
    from pipeline.features.narmax_inputs import SECTORS
    from pipeline.models.narmax import NarmaxRegressor
    from pipeline.models.regions import RegionController

    est = {"omega": NarmaxRegressor(degree=1, criterion=params.criterion, input_names=SECTORS,
                                    output_name="omega")}
    U = table[SECTORS].to_numpy()
    return RegionController(est, n_regions=n_regions, seed=seed, n_init=params.n_init).fit(
        U, table[SECTORS], {"omega": table["omega"].to_numpy()})


def describe_route(controller, table: pd.DataFrame) -> dict[str, Any]:
    from pipeline.features.narmax_inputs import SECTORS
    from pipeline.models.regions import centre_table, region_names

    names = region_names(controller.n_regions)
    return {"controller": controller.to_dict(),
            "centres": centre_table(controller.centres_, SECTORS),
            "equations": {names[r]: m["omega"].equation(output_label="ω")
                          for r, m in enumerate(controller.models_)},
            "term_tables": {names[r]: m["omega"].term_table()
                            for r, m in enumerate(controller.models_)},
            "trajectory": {"x": table["x"].to_numpy(), "y": table["y"].to_numpy(),
                           "region": controller.region(table[SECTORS].to_numpy())}}


def avoid_model(params: AvoidParams):
    from pipeline.features.narmax_inputs import SECTORS
    from pipeline.models.narmax import NarmaxRegressor

    return NarmaxRegressor(degree=1, n_terms=params.n_terms, prune=True, input_names=SECTORS,
                           output_name="omega")


def describe_wall(controller, table: pd.DataFrame, params_demo: str) -> dict[str, Any]:
    from pipeline.features.narmax_inputs import SECTORS
    from pipeline.models.regions import centre_table, region_names

    names = region_names(controller.n_regions)
    labels = controller.region(table[SECTORS].to_numpy())
    return {
        "controller": controller.to_dict(),
        "centres": centre_table(controller.centres_, SECTORS),
        "equations": {names[r]: {out: m.equation(output_label="v" if out == "v" else "ω")
                                 for out, m in models.items()}
                      for r, models in enumerate(controller.models_)},
        "term_tables": {names[r]: {out: m.term_table() for out, m in models.items()}
                        for r, models in enumerate(controller.models_)},
        "trajectory": {"x": table["x"].to_numpy(), "y": table["y"].to_numpy(),
                       "region": labels},
        "n_samples": len(table),
        "demo": params_demo,
    }


def _run(inputs: dict, params: Params) -> dict:
    from pipeline.features.narmax_inputs import SECTORS

    folder = Path(inputs["narmax_demo_scans"])
    wall = load_demo(folder, params.e1.demo)
    e1 = {}
    for variant, names in params.e1.variants.items():
        controller = fit_wall(wall, params.e1, list(names), params.seed)
        e1[variant] = describe_wall(controller, wall, params.e1.demo)
        e1[variant]["inputs"] = list(names)
        for region, eqs in e1[variant]["equations"].items():
            log.info("fit_narmax: E1 %s region %s (%d samples): %s; %s", variant, region,
                     controller.counts_["ABCDEFGH".index(region)], eqs["v"], eqs["omega"])
    route = load_demo(folder, params.e2.demo)
    e2 = {"demo": params.e2.demo, "v": params.e2.v, "n_samples": len(route)}
    for label, k in (("regions", params.e2.n_regions), ("single", 1)):
        e2[label] = describe_route(fit_route(route, params.e2, k, params.seed), route)
        log.info("fit_narmax: E2 %s (k = %d): %s", label, k,
                 "; ".join(f"{r}: {len(t)} terms" for r, t in e2[label]["term_tables"].items()))
    avoid = load_demo(folder, params.e3.demo)
    model = avoid_model(params.e3).fit(avoid[SECTORS], avoid["omega"], groups=avoid["run"])
    log.info("fit_narmax: E3 (%d samples, %d runs): %s", len(avoid), avoid["run"].nunique(),
             model.equation(output_label="ω"))
    from pipeline.features.narmax_inputs import SECTORS as _S
    from pipeline.models.narmax import NarmaxRegressor

    v_model = NarmaxRegressor(degree=params.e3.v_degree, criterion=params.e3.v_criterion,
                              input_names=_S, output_name="v").fit(
        avoid[_S], avoid["v"], groups=avoid["run"])
    log.info("fit_narmax: E3 learned v: %d terms", len(v_model.terms_))
    e3 = {"model": model.to_dict(), "equation": model.equation(output_label="ω"),
          "v_model": v_model.to_dict(), "v_equation": v_model.equation(),
          "v_max": params.e3.v_max,
          "term_table": model.term_table(), "v": params.e3.v, "n_samples": len(avoid),
          "n_runs": int(avoid["run"].nunique()), "demo": params.e3.demo}
    from pipeline.params import as_plain

    impostors = impostor_demo(seed=params.seed)
    log.info("fit_narmax: 21-term polynomial: greedy FROLS missed %s; with prune missed %s; "
             "iterative OFR missed %s", impostors["greedy"]["missed"],
             impostors["pruned"]["missed"], impostors["iofr"]["missed"])
    return {"narmax_models": {"e1": e1, "e1_demo": params.e1.demo, "e2": e2, "e3": e3,
                              "impostor_demo": impostors, "fit_params": as_plain(params)}}


def impostor_demo(n: int = 2000, seed: int = 0) -> dict[str, Any]:
    """Greedy FROLS vs FROLS + backward elimination vs the iterative OFR on noise-free data
    from the published 21-term colour-turning polynomial (12 inputs, 91 degree-2
    candidates)."""
    from pipeline.models.narmax import NarmaxRegressor
    from pipeline.models.narmax.published import (
        COLOUR_NAMES,
        COLOUR_TURNING,
        colour_turning_data,
    )

    def key(names) -> str:
        return " ".join(sorted(names))

    true = {key(f): c for f, c in COLOUR_TURNING}
    X, y = colour_turning_data(n=n, seed=seed)
    out: dict[str, Any] = {"n_samples": n, "n_true_terms": len(COLOUR_TURNING)}
    for label, refine in (("greedy", {}), ("pruned", {"prune": True}),
                          ("iofr", {"iofr": True})):
        model = NarmaxRegressor(degree=2, n_terms=21, input_names=COLOUR_NAMES,
                                output_name="omega", **refine).fit(X, y)
        got = {key(f[0] for f in model.factors(t) for _ in range(f[2])): float(c)
               for t, c in zip(model.terms_, model.coef_, strict=True)}
        exact = set(got) == set(true)
        out[label] = {"missed": sorted(set(true) - set(got)),
                      "impostors": sorted(set(got) - set(true)),
                      "max_coef_error": max(abs(got[k] - true[k]) for k in true) if exact
                      else None,
                      "dropped_dependent": model.dropped_dependent_,
                      "n_candidates": model.n_candidates_}
    return out


def run(inputs: dict, params: Params) -> dict:
    import sklearn.cluster  # noqa: F401  (loads its OpenMP runtime, so the limit covers it)
    from threadpoolctl import threadpool_limits

    # Small matrices, 2 shared cores: BLAS/OpenMP threads only spin (k-means 5x slower).
    with threadpool_limits(1):
        return _run(inputs, params)


STAGE = Stage(
    name="fit_narmax",
    run=run,
    inputs=("narmax_demo_scans",),
    outputs=("narmax_models",),
    params_type=Params,
    description="k-means regions + ARMAX (E1 wall, E2 route), ARMAX ω (E3 avoidance) by FROLS",
)
