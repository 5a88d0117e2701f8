"""Fixtures shared by the NARMAX E4/E5 stage tests: the E4 chain at a tiny size, once per
session (the E5 chain builds on its colour model)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.io.artifacts import save
from stages import fit_narmax_colour, ingest_narmax_demos, narmax_demos

SETTINGS = {"v_max": 0.2, "omega_min": 0.15, "omega_max": 1.0, "slow_distance": 1.2,
            "stop_distance": 0.5}


@pytest.fixture(scope="session")
def narmax_e4_chain(tmp_path_factory):
    """(root with logs/ and scans/, fit params, the stored colour model)."""
    root = tmp_path_factory.mktemp("narmax_colour")
    demos = narmax_demos.Params(demos={
        f"e4_{colour}": narmax_demos.Demo(scenario=f"{colour}_boxes", controller="colour_turn",
                                          runs=3, n_steps=120, settings=SETTINGS)
        for colour in ("green", "red")})
    save(root / "logs", narmax_demos.run({}, demos)["narmax_demo_logs"])
    save(root / "scans", ingest_narmax_demos.run(
        {"narmax_demo_logs": root / "logs"}, ingest_narmax_demos.Params())["narmax_demo_scans"])
    params = fit_narmax_colour.Params(folds=3, compare_refinements=False)
    fitted = fit_narmax_colour.run({"narmax_demo_scans": root / "scans"}, params)
    fitted = json.loads(json.dumps(fitted["narmax_colour_models"],
                                   default=lambda o: np.asarray(o).tolist()))
    return root, params, fitted


