"""The NARMAX stage chain at a tiny size: demonstrations -> MCAP -> ingest -> fit -> validate
-> closed loop -> report fragment."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.io.artifacts import save
from stages import (
    fit_narmax,
    ingest_narmax_demos,
    narmax_closed_loop,
    narmax_demos,
    validate_narmax,
)


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    root = tmp_path_factory.mktemp("narmax")
    demos = narmax_demos.Params(demos={
        "e1_wall": narmax_demos.Demo(scenario="corners", controller="laser_right_wall",
                                     n_steps=400, start_poses=((3.0, 0.6, 0.0),),
                                     settings={"target": 0.7, "stop_distance": 0.45,
                                               "slow_distance": 1.0}),
        "e2_route": narmax_demos.Demo(
            scenario="uci_room", controller="route", n_steps=600,
            start_poses=((0.75, 0.75, 0.0),), drift_omega=0.3,
            route=((0.75, 0.75), (4.3, 0.75), (4.3, 1.55), (5.2, 1.55), (5.2, 2.45),
                   (0.75, 2.45))),
        "e3_avoid": narmax_demos.Demo(scenario="avoid_boxes", controller="freer_side", runs=4,
                                      n_steps=200, finish_x=6.2, settings={"v_max": 0.2})})
    save(root / "logs", narmax_demos.run({}, demos)["narmax_demo_logs"])
    save(root / "scans", ingest_narmax_demos.run(
        {"narmax_demo_logs": root / "logs"}, ingest_narmax_demos.Params())["narmax_demo_scans"])
    params = fit_narmax.Params(e1=fit_narmax.WallParams(variants={
        "published_inputs": ["uhat1", "uhat2"], "sectors": [f"u{k}" for k in range(1, 12)]}))
    models = fit_narmax.run({"narmax_demo_scans": root / "scans"}, params)["narmax_models"]
    models = json.loads(json.dumps(models, default=lambda o: o.tolist()))  # as stored
    return root, models


@pytest.fixture(scope="module")
def validation(chain, tmp_path_factory):
    root, models = chain
    result = validate_narmax.run({"narmax_models": models, "narmax_demo_scans": root / "scans",
                                  "scan_tables": tmp_path_factory.mktemp("no_real_logs")},
                                 validate_narmax.Params(e3_folds=2))["narmax_validation"]
    return json.loads(json.dumps(result, default=lambda o: np.asarray(o).tolist()))


def test_demonstrations_go_through_mcap_and_ingest(chain):
    root, _ = chain
    logs = sorted(p.name for p in (root / "logs").glob("*.mcap"))
    assert logs == ["e1_wall_run00.mcap", "e2_route_run00.mcap",
                    *[f"e3_avoid_run{i:02d}.mcap" for i in range(4)]]
    report = json.loads((root / "scans" / "ingest_report.json").read_text())
    assert report["e1_wall_run00"]["n_scans"] == 400
    assert all(r["n_paired_cmd_vel"] == r["n_scans"] for r in report.values())


def test_fit_stores_regions_terms_and_err_as_json(chain):
    _, models = chain
    e1 = models["e1"]["sectors"]
    assert len(e1["centres"]) == 3 and set(e1["equations"]) == {"A", "B", "C"}
    for region in e1["term_tables"].values():
        for table in region.values():
            assert 0 < sum(r["err"] for r in table) <= 1 + 1e-9
    assert len(models["e3"]["term_table"]) == 6
    assert models["e3"]["equation"].startswith("ω(n) = ")
    assert models["impostor_demo"]["pruned"]["missed"] == []
    assert models["impostor_demo"]["iofr"]["missed"] == []
    assert len(models["impostor_demo"]["greedy"]["missed"]) >= 2


def test_validation_never_shares_a_run_and_closed_loop_counts(chain, validation):
    root, models = chain
    result = validation
    folds = result["e3"]["omega"]["folds"]
    assert sorted(r for f in folds for r in f["test_runs"]) == [0, 1, 2, 3]
    assert result["real"] is None  # no real log in this folder
    assert 0 < result["e1"]["sectors"]["omega"]["one_step"]["nrmse"] < 1.0
    closed = narmax_closed_loop.run(
        {"narmax_models": models, "narmax_demo_logs": root / "logs"},
        narmax_closed_loop.Params(
            e1=narmax_closed_loop.WallTest(n_starts=2, n_steps=80),
            e2=narmax_closed_loop.RouteTest(n_starts=2, n_steps=80),
            e3_boxes=narmax_closed_loop.BoxesTest(n_starts=3, n_steps=60),
            e3_corners=narmax_closed_loop.CornerTest(n_starts=2, n_steps=60)))
    closed = closed["narmax_closed_loop"]
    assert set(closed["e1"]) == {"narmax_published_inputs", "narmax_sectors", "demonstrator"}
    assert set(closed["e2"]) == {"narmax_regions", "narmax_single"}
    assert len(models["e2"]["regions"]["centres"]) == 5
    for result_ in closed["e3_boxes"].values():
        assert result_["n_runs"] == 3 and 0 <= result_["n_success"] <= 3
        lo, hi = result_["success_ci"]
        assert 0 <= lo <= result_["n_success"] / 3 <= hi <= 1


def test_report_fragment(chain, validation):
    from pipeline.viz.narmax_report import narmax_section

    _, models = chain
    closed = {"e1": {"demonstrator": {"n_success": 1, "n_runs": 2, "success_ci": [0.1, 0.9]}},
              "e2": {"narmax_regions": {"n_success": 2, "n_runs": 2, "success_ci": [0.3, 1]}},
              "e3_boxes": {"narmax": {"n_success": 2, "n_runs": 3, "success_ci": [0.2, 0.9]}},
              "e3_corners": {side: {"narmax": {"n_success": 1, "n_runs": 1,
                                               "success_ci": [0.2, 1.0]}}
                             for side in ("left", "right")}}
    html, figures, metrics = narmax_section(models, validation, closed)
    assert "17/20" in html and "0.183" in html and "figures/narmax_regions.png" in html
    assert "E2 route learning" in html and "narmax_route_regions.png" in figures
    assert figures["narmax_regions.png"][:4] == b"\x89PNG"
    assert metrics["closed_loop"]["e3_boxes/narmax"] == {"n_success": 2, "n_runs": 3}
