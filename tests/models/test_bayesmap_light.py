"""BM_light: the light behaviours' tables turn towards (or away from) the light, and the
bayes_light stage runs at a tiny size, deterministically, into the report fragment."""

from __future__ import annotations

import json

import numpy as np

from pipeline.io.artifacts import to_json
from pipeline.models.bayesmap.light_map import BMLight, fit_light_term
from pipeline.params import build
from pipeline.viz.bayesmap_report import bayesmap_fragment
from stages import bayes_light, bayes_maps


def test_light_tables_turn_towards_the_light_for_phototaxis_and_away_for_photophobia():
    rng = np.random.default_rng(0)
    lum = rng.integers(0, 8, 3000)
    rot = rng.integers(0, 3, 3000)
    # A left turn (Rot +1, index 2) moves the light clockwise in the robot's frame: Lum − 1.
    lum1 = (lum - (rot - 1) + rng.choice([-1, 0, 0, 0, 1], 3000)) % 8
    bm = BMLight(fit_light_term(lum, rot, lum1), dt=1.0)
    photo = bm.tables["phototaxis"]
    assert np.argmax(photo[5]) == 2 and np.argmax(photo[3]) == 0   # light left: turn left
    assert np.argmax(photo[4]) == 1                                # light ahead: go straight
    phobia = bm.tables["photophobia"]
    assert np.argmax(phobia[1]) == 2 and np.argmax(phobia[7]) == 0
    np.testing.assert_allclose(photo.sum(axis=1), 1.0)


def test_light_stage_tiny():
    prox = bayes_maps.run({}, build(bayes_maps.Params, {
        "placements_per_location": 4, "test_placements_per_location": 2, "random_minutes": 0.5,
        "max_lag": 8, "behaviour_runs": 1, "behaviour_steps": 5, "wall_steps": 5,
        "pgmpy_checks": 1}, "t"))
    params = build(bayes_light.Params, {"learn_minutes": 0.2, "runs": 1, "steps": 10}, "t")
    inputs = {"bayesmap_prox_model": prox["bayesmap_prox_model"]}
    out = bayes_light.run(inputs, params)["bayes_light"]
    assert set(out["behaviours"]) == {"phototaxis", "photophobia"}
    assert to_json(bayes_light.run(inputs, params)["bayes_light"]) == to_json(out)
    html, metrics = bayesmap_fragment(json.loads(to_json(prox["bayes_maps"])),
                                      light=json.loads(to_json(out)))
    assert "BM_light" in html and "bm_light.phototaxis.reached_rate" in metrics


def _tiny_models() -> tuple[dict, dict]:
    """A tiny learned BM_prox and the same map with another dt (another hold, so another
    number of action draws a run): two models that draw differently."""
    bm = bayes_maps._learn(build(bayes_maps.Params, {
        "placements_per_location": 4, "test_placements_per_location": 2, "random_minutes": 0.5,
        "max_lag": 8}, "t"), 0)[0]
    a = json.loads(bm.to_json())
    b = {**a, "dt": a["dt"] + 0.4}
    return a, b


def test_light_runs_start_from_the_same_poses_whatever_the_model():
    a, b = _tiny_models()
    params = build(bayes_light.Params, {"learn_minutes": 0.2, "runs": 3, "steps": 30}, "t")
    out = {k: bayes_light.run({"bayesmap_prox_model": m}, params)["bayes_light"]
           for k, m in (("a", a), ("b", b))}
    starts = {k: {beh: [r["start"] for r in o["behaviours"][beh]["runs"]]
                  for beh in ("phototaxis", "photophobia")} for k, o in out.items()}
    # Every model and both behaviours: the same three starts, each far enough from the lamp.
    assert starts["a"]["phototaxis"] == starts["a"]["photophobia"] == starts["b"]["phototaxis"]
    assert len({tuple(s) for s in starts["a"]["phototaxis"]}) == 3
    assert all(r["start_distance_m"] >= params.min_start_distance_m
               for r in out["b"]["behaviours"]["photophobia"]["runs"])
    # ... while the two models did drive differently.
    assert out["a"]["tables"] != out["b"]["tables"] or any(
        ra["end_distance_m"] != rb["end_distance_m"]
        for ra, rb in zip(out["a"]["behaviours"]["phototaxis"]["runs"],
                          out["b"]["behaviours"]["phototaxis"]["runs"], strict=True))
    pp = out["a"]["behaviours"]["photophobia"]
    steps = sum(r["light_behaviour_steps"] for r in pp["runs"])
    if steps:  # pooled over the steps photophobia drove, and within the whole-run fraction
        assert pp["light_behind_fraction_active"] == sum(
            r["light_behind_steps_active"] for r in pp["runs"]) / steps
        for r in pp["runs"]:
            assert r["light_behind_steps_active"] <= round(r["light_behind_fraction"] * 30)


def test_prox_behaviour_runs_start_from_the_same_poses_whatever_the_map():
    from pipeline.models.bayesmap.prox_map import BMProx
    from pipeline.sim.koala_runs import Drive

    a, b = _tiny_models()
    params = build(bayes_maps.Params, {"behaviour_runs": 2, "behaviour_steps": 12,
                                       "wall_steps": 12}, "t")
    seeds = np.random.SeedSequence(0).spawn(8 + len(bayes_maps.BEHAVIOURS))[8:]
    other = np.random.SeedSequence(5).spawn(8 + len(bayes_maps.BEHAVIOURS))[8:]
    drive = Drive()
    runs = [bayes_maps._behaviour_runs(params, BMProx.from_json(json.dumps(m)), drive, s,
                                       round(m["dt"] / drive.dt), seeds)
            for m, s in ((a, seeds), (b, seeds), (b, other))]
    for beh in bayes_maps.BEHAVIOURS:
        starts = [[r["start"] for r in out[beh]["runs"]] for out in runs]
        assert starts[0] == starts[1] == starts[2] and starts[0][0] != starts[0][1]
