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
