"""Stage fit_narmax_bootstrap: E5, a route to a blue pillar as a polynomial over controllers
already learned (bootstrapping, the study's Exp. 5).

From each logged scan (ranges and intensities, through the real ingest) come the flags d
(target reached), o (obstacle close), c (0 other, 1 green, 2 red) and the seeking rate ω_w
(``features.narmax_bootstrap``), and the two learned sub-controllers evaluated on it: ω_o, the
E3 obstacle-avoidance polynomial (``fit_narmax``), and ω_t, the E4 colour-turning polynomial
(``fit_narmax_colour``, with its own held colour index). v_r and ω_r are then NARMAX models of
those six inputs (FROLS with an information criterion and the refinement pass), validated on
blocked folds by run. Fixing the flags in the fitted ω_r gives the sub-controllers it
contains (``NarmaxRegressor.fix``); the report prints them.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipeline.stage import Stage

log = logging.getLogger("pipeline")
INPUTS = ["omega_o", "omega_t", "omega_w", "d", "o", "c"]
#: Flag settings whose sub-controller the report prints: (label, fixed values).
SWITCHES = (("free: seek (d=0, o=0)", {"d": 0, "o": 0, "c": 0}),
            ("obstacle, not coloured (o=1, c=0)", {"d": 0, "o": 1, "c": 0}),
            ("green obstacle (o=1, c=1)", {"d": 0, "o": 1, "c": 1}),
            ("red obstacle (o=1, c=2)", {"d": 0, "o": 1, "c": 2}),
            ("target reached (d=1)", {"d": 1, "o": 0, "c": 0}))


@dataclass(frozen=True)
class FlagParams:
    intensities: dict[str, float] = field(default_factory=lambda: {
        "green": 300.0, "red": 700.0, "target": 400.0, "wall": 900.0})
    tolerance: float = 25.0
    reach_distance: float = 0.75
    obstacle_distance: float = 0.7
    corridor_half_width: float = 0.4
    colour_distance: float = 1.0
    front_half_angle_deg: float = 60.0
    seek_half_angle_deg: float = 45.0
    seek_gain: float = 1.0
    omega_max: float = 0.6
    seek_objects: bool = False

    @classmethod
    def stored(cls, fitted: dict[str, Any]):
        """The learner's flag settings stored with a fitted E5 model, as ``BootstrapInputs``."""
        return cls(**{k: (dict(v) if isinstance(v, dict) else v)
                      for k, v in fitted["flags"].items()}).inputs()

    def inputs(self):
        from pipeline.features.narmax_bootstrap import BootstrapInputs

        return BootstrapInputs(
            intensities=dict(self.intensities), tolerance=self.tolerance,
            reach_distance=self.reach_distance, obstacle_distance=self.obstacle_distance,
            corridor_half_width=self.corridor_half_width, colour_distance=self.colour_distance,
            front_half_angle=math.radians(self.front_half_angle_deg),
            seek_half_angle=math.radians(self.seek_half_angle_deg), seek_gain=self.seek_gain,
            omega_max=self.omega_max, seek_objects=self.seek_objects)


@dataclass(frozen=True)
class Params:
    demo: str = "e5_target"
    degree: int = 3  # products such as o·c·ω_t, as published
    criterion: str = "bic"
    refine: str = "prune"  # "prune", "iofr" or "none"
    folds: int = 5  # by run
    flags: FlagParams = field(default_factory=FlagParams)


def sub_controllers(models: dict[str, Any]):
    """(ω_o, ω_t) as functions of (U (n, 11), c_held (n,)), from the stored E3/E4 models."""
    from pipeline.models.narmax import NarmaxRegressor

    avoid = NarmaxRegressor.from_dict(models["narmax_models"]["e3"]["model"])
    colour = NarmaxRegressor.from_dict(models["narmax_colour_models"]["model"])

    def omega_t(U: np.ndarray, c: np.ndarray) -> np.ndarray:
        return np.where(c > 0, colour.predict_array(np.column_stack([U, c])), 0.0)

    return (lambda U: avoid.predict_array(U)), omega_t


def bootstrap_table(folder: Path, demo: str, flags: Any, omega_o, omega_t,
                    colour_bands: dict[str, float], colour_tol: float) -> pd.DataFrame:
    """run, t, v, omega, x, y, the six inputs, target_seen and u1..u11, per scan of every
    run of ``demo``."""
    from pipeline.features.narmax_inputs import colour_index, hold_colour, sector_matrix
    from pipeline.io.mcap_reader import read_scan_intensities, read_scan_table

    paths = sorted(folder.glob(f"{demo}_run*.parquet"))
    if not paths:
        raise FileNotFoundError(f"{folder}: no scan tables of demonstration {demo!r}")
    tables = []
    for k, path in enumerate(paths):
        scalars, ranges = read_scan_table(path)
        inten = read_scan_intensities(path)
        if inten is None:
            raise ValueError(f"{path}: the scans carry no intensities (needed for d, o, c)")
        g = scalars.iloc[0]
        U = sector_matrix(ranges, float(g["angle_min"]), float(g["angle_increment"]),
                          float(g["range_min"]), float(g["range_max"]))
        angles = float(g["angle_min"]) + float(g["angle_increment"]) * np.arange(
            ranges.shape[1])
        table = scalars[["t", "v", "omega", "x", "y"]].copy()
        table.insert(0, "run", k)
        for name, values in flags.flags(ranges, inten, angles, U).items():
            table[name] = values
        held = hold_colour(colour_index(ranges, inten, colour_bands, colour_tol))
        table["omega_o"], table["omega_t"] = omega_o(U), omega_t(U, held)
        for j in range(U.shape[1]):  # (the sectors too: E6 takes them as inputs)
            table[f"u{j + 1}"] = U[:, j]
        tables.append(table)
    return pd.concat(tables, ignore_index=True)


def bootstrap_model(params: Params, output: str):
    from pipeline.models.narmax import NarmaxRegressor

    return NarmaxRegressor(degree=params.degree, criterion=params.criterion,
                           prune=params.refine == "prune", iofr=params.refine == "iofr",
                           input_names=INPUTS, output_name=output)


def blocked_folds(table: pd.DataFrame, params: Params) -> dict[str, Any]:
    from pipeline.evaluation.regression_metrics import folds_by_run

    return {out: folds_by_run(table, INPUTS, out, lambda o=out: bootstrap_model(params, o),
                              params.folds) for out in ("v", "omega")}


def _run(inputs: dict, params: Params) -> dict:
    colour = inputs["narmax_colour_models"]
    omega_o, omega_t = sub_controllers(inputs)
    table = bootstrap_table(Path(inputs["narmax_demo_scans"]), params.demo,
                            params.flags.inputs(), omega_o, omega_t, colour["bands"],
                            colour["tolerance"])
    fitted = {out: bootstrap_model(params, out).fit(table[INPUTS], table[out])
              for out in ("v", "omega")}
    labels = {"v": "v_r", "omega": "ω_r"}
    subs = [{"switch": label, "fixed": fixed,
             "v": fitted["v"].fix(fixed).equation(output_label="v_r"),
             "omega": fitted["omega"].fix(fixed).equation(output_label="ω_r")}
            for label, fixed in SWITCHES]
    validation = blocked_folds(table, params)
    for out, model in fitted.items():
        log.info("fit_narmax_bootstrap: %s (%d terms): %s; folds by run nRMSE %.3f", out,
                 len(model.terms_), model.equation(output_label=labels[out]),
                 validation[out]["one_step"]["nrmse"])
    share = {f: float(table[f].mean()) for f in ("d", "o")}
    share["c>0"] = float((table["c"] > 0).mean())
    return {"narmax_bootstrap_models": {
        "models": {out: m.to_dict() for out, m in fitted.items()},
        "equations": {out: m.equation(output_label=labels[out]) for out, m in fitted.items()},
        "term_tables": {out: m.term_table() for out, m in fitted.items()},
        "sub_controllers": subs, "validation": validation, "n_samples": len(table),
        "n_runs": int(table["run"].nunique()), "demo": params.demo, "flag_share": share,
        "flags": {"intensities": dict(params.flags.intensities),
                  **{k: getattr(params.flags, k) for k in (
                      "tolerance", "reach_distance", "obstacle_distance",
                      "corridor_half_width", "colour_distance",
                      "front_half_angle_deg", "seek_half_angle_deg", "seek_gain",
                      "omega_max", "seek_objects")}}}}


def run(inputs: dict, params: Params) -> dict:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):  # small matrices, 2 shared cores: BLAS threads only spin
        return _run(inputs, params)


STAGE = Stage(
    name="fit_narmax_bootstrap",
    run=run,
    inputs=("narmax_demo_scans", "narmax_models", "narmax_colour_models"),
    outputs=("narmax_bootstrap_models",),
    params_type=Params,
    description="E5 bootstrapping: v_r, ω_r as polynomials over learned ω_o, ω_t, ω_w, d, o, c",
)
