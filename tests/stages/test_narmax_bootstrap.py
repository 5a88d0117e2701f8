"""E5 bootstrapping at a tiny size: demonstrations (E3, E4, E5) -> MCAP -> ingest -> learned
sub-controllers -> v_r, ω_r over them -> sub-controllers by fixing the flags -> closed loop."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.features.narmax_bootstrap import BootstrapInputs
from pipeline.io.artifacts import save
from stages import (
    fit_narmax,
    fit_narmax_bootstrap,
    fit_narmax_colour,
    ingest_narmax_demos,
    narmax_bootstrap_loop,
    narmax_demos,
)


def _plain(obj):
    return json.loads(json.dumps(obj, default=lambda o: np.asarray(o).tolist()))


@pytest.fixture(scope="module")
def chain(narmax_e4_chain, tmp_path_factory):
    e4_root, _, colour = narmax_e4_chain
    root = tmp_path_factory.mktemp("narmax_boot")
    demos = {"e3_avoid": narmax_demos.Demo(scenario="avoid_boxes", controller="freer_side",
                                           runs=2, n_steps=120, finish_x=6.2,
                                           settings={"v_max": 0.2}),
             "e5_target": narmax_demos.Demo(scenario="pillar_route", controller="target_route",
                                            runs=3, n_steps=200, settings={"v": 0.1})}
    save(root / "logs", narmax_demos.run({}, narmax_demos.Params(demos=demos))[
        "narmax_demo_logs"])
    save(root / "scans", ingest_narmax_demos.run(
        {"narmax_demo_logs": root / "logs"}, ingest_narmax_demos.Params())["narmax_demo_scans"])
    avoid = fit_narmax.load_demo(root / "scans", "e3_avoid")
    e3 = fit_narmax.avoid_model(fit_narmax.AvoidParams()).fit(
        avoid[fit_narmax_colour.INPUTS[:11]], avoid["omega"], groups=avoid["run"])
    inputs = {"narmax_demo_scans": root / "scans", "narmax_demo_logs": root / "logs",
              "narmax_models": {"e3": {"model": e3.to_dict()}},
              "narmax_colour_models": colour}
    params = fit_narmax_bootstrap.Params(folds=3)
    inputs["narmax_bootstrap_models"] = _plain(fit_narmax_bootstrap.run(inputs, params)[
        "narmax_bootstrap_models"])
    return inputs


def test_flags_from_one_scan():
    flags = BootstrapInputs()
    angles = np.radians([-90.0, -30.0, 0.0, 50.0, 90.0])
    U = np.full((3, 11), 1.5)
    ranges = np.array([[3.0, 3.0, 0.6, 3.0, 3.0],     # red box ahead, in the corridor
                       [3.0, 2.0, 3.0, 0.6, 3.0],     # the pillar 50° left, within reach
                       [0.5, 3.0, 3.0, 3.0, 0.5]])    # walls beside, outside the corridor
    inten = np.array([[900.0, 900.0, 700.0, 900.0, 900.0],
                      [900.0, 900.0, 900.0, 400.0, 900.0],
                      [900.0, 900.0, 900.0, 900.0, 900.0]])
    out = flags.flags(ranges, inten, angles, U)
    assert out["o"].tolist() == [1, 0, 0]  # the pillar is 0.46 m aside: out of the corridor
    assert out["d"].tolist() == [0, 1, 0]
    assert out["c"].tolist() == [2, 0, 0]
    # seek the pillar (its bearing, clipped to omega_max); nothing to seek otherwise
    assert out["omega_w"].tolist() == pytest.approx([0.0, flags.omega_max, 0.0])


def test_v_is_the_published_switch_and_sub_controllers_are_printed(chain):
    boot = chain["narmax_bootstrap_models"]
    assert boot["equations"]["v"] == "v_r(n) = +0.100 − 0.100·d(n)"
    assert {s["switch"] for s in boot["sub_controllers"]} == {
        label for label, _ in fit_narmax_bootstrap.SWITCHES}
    reached = next(s for s in boot["sub_controllers"] if s["fixed"]["d"] == 1)
    assert reached["v"] in ("v_r(n) = 0", "v_r(n) = +0.000")  # stops at the target
    free = next(s for s in boot["sub_controllers"] if s["fixed"] == {"d": 0, "o": 0, "c": 0})
    assert "omega_w" in free["omega"]  # seeking is what the free-space controller does
    folds = boot["validation"]["omega"]["folds"]
    assert sorted(r for f in folds for r in f["test_runs"]) == [0, 1, 2]


def test_closed_loop_reports_both_controllers(chain):
    out = narmax_bootstrap_loop.run(chain, narmax_bootstrap_loop.Params(n_runs=3, n_steps=80))
    results = out["narmax_bootstrap_closed_loop"]["results"]
    assert set(results) == {"narmax", "demonstrator"}
    for r in results.values():
        assert r["n_runs"] == 3 and 0 <= r["n_success"] <= 3
        assert len(r["final_distance_m"]) == 3


def test_removed_flag_turns_on_after_reaching_once_the_target_is_gone():
    from pipeline.features.narmax_bootstrap import removed_flag

    d = np.array([0, 1, 1, 0, 0, 0, 0, 0, 0])
    seen = np.array([1, 1, 1, 1, 0, 1, 0, 0, 0])  # out of view at 4 (taken away)
    runs = np.array([0, 0, 0, 0, 0, 0, 0, 1, 1])
    assert removed_flag(d, seen, runs).tolist() == [0, 0, 0, 0, 1, 1, 1, 0, 0]


def test_a_held_mover_stays_then_leaves():
    from pipeline.sim.movers import PathMover

    pillar = PathMover(np.array([[4.5, 2.5], [4.5, -500.0]]), speed=2.0, radius=0.15,
                       loop=False, hold_s=110.0)
    np.testing.assert_allclose(pillar.position(0.0), [4.5, 2.5])
    np.testing.assert_allclose(pillar.position(109.9), [4.5, 2.5])
    np.testing.assert_allclose(pillar.position(115.0), [4.5, -7.5])
    with pytest.raises(ValueError, match="hold_s"):
        PathMover(np.array([[0.0, 0.0], [1.0, 0.0]]), 1.0, 0.1, hold_s=-1.0)


def test_e6_chain_waits_for_the_pillar_then_fits_the_state_flag(chain, tmp_path):
    """E6 at a tiny size, in a copy of its room where the pillar goes after 12 s: the
    demonstrator waits (v = ω = 0) until then; the fit sees s switch on; the loop runs."""
    from pipeline.sim.scenario import SCENARIO_DIR
    from stages import fit_narmax_doors, narmax_doors_loop

    room = (SCENARIO_DIR / "pillar_doors.toml").read_text()
    room = room.replace("hold_s = 110.0", "hold_s = 12.0").replace(
        "regions = [[0.6, 1.6, 1.0, 3.4]]", "regions = [[3.6, 2.7, 3.8, 2.9]]")
    scenario = tmp_path / "quick_doors.toml"
    scenario.write_text(room)
    demos = {"e6_doors": narmax_demos.Demo(scenario=str(scenario), controller="door_route",
                                           runs=3, n_steps=100, settings={"v": 0.1})}
    save(tmp_path / "logs", narmax_demos.run({}, narmax_demos.Params(demos=demos))[
        "narmax_demo_logs"])
    save(tmp_path / "scans", ingest_narmax_demos.run(
        {"narmax_demo_logs": tmp_path / "logs"}, ingest_narmax_demos.Params())[
        "narmax_demo_scans"])
    inputs = {**chain, "narmax_demo_scans": tmp_path / "scans",
              "narmax_demo_logs": tmp_path / "logs"}
    table = fit_narmax_doors.door_table(inputs, "e6_doors")
    waiting = table[(table["d"] == 1) & (table["s"] == 0)]
    assert len(waiting) and (waiting[["v", "omega"]].to_numpy() == 0).all()
    assert table.groupby("run")["s"].max().tolist() == [1, 1, 1]  # the pillar went
    assert (table.loc[table["s"] == 1, "v"] > 0).any()  # and then it drove on
    fitted = _plain(fit_narmax_doors.run(inputs, fit_narmax_doors.Params(
        folds=3, criterion="bic", published_n_terms={"v": 2, "omega": 5}))[
        "narmax_doors_models"])
    assert set(fitted["sub_controllers"]) == {"s=0", "s=1"}
    for sub in fitted["sub_controllers"].values():  # s folded into the coefficients
        assert "s(n)" not in sub["v"] + sub["omega"]
    out = narmax_doors_loop.run({**inputs, "narmax_doors_models": fitted},
                                narmax_doors_loop.Params(scenario=str(scenario), n_runs=2,
                                                         n_steps=60, removed_s=12.0))
    results = out["narmax_doors_closed_loop"]["results"]
    assert set(results) == {"narmax", "narmax_published_size", "demonstrator"}
    assert all(r["n_runs"] == 2 for r in results.values())
