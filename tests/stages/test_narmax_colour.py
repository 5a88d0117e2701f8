"""E4 colour turning at a tiny size: demonstrations with intensities -> MCAP -> ingest ->
colour index from the intensities -> 21-term fit on folds by run -> closed loop."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.features.narmax_inputs import colour_index, hold_colour
from pipeline.io.mcap_reader import read_scan_intensities
from stages import fit_narmax_colour, narmax_colour_loop


def test_colour_index_reads_the_nearest_coloured_return():
    ranges = np.array([[2.0, 1.0, 0.5, np.inf], [2.0, 1.0, 3.0, 0.4], [1.0, 1.0, 1.0, 1.0]])
    inten = np.array([[300.0, 710.0, 900.0, 0.0], [300.0, 690.0, 300.0, 880.0],
                      [900.0, 900.0, 200.0, 0.0]])
    bands = {"green": 300.0, "red": 700.0}
    # nearest coloured: red at 1.0 (white at 0.5 is no colour); red at 1.0; none.
    assert colour_index(ranges, inten, bands, 25.0).tolist() == [2, 2, 0]
    assert colour_index(ranges, inten, bands, 5.0).tolist() == [1, 1, 0]  # 710/690 out of band
    with pytest.raises(ValueError, match="blue"):
        colour_index(ranges, inten, {"blue": 400.0}, 25.0)
    held = hold_colour(np.array([0, 2, 0, 1, 0, 0, 0]), np.array([0, 0, 0, 0, 1, 1, 1]))
    assert held.tolist() == [0, 2, 2, 1, 0, 0, 0]  # not carried into the next run


def test_demonstrations_carry_intensities_and_the_room_colour(narmax_e4_chain):
    chain = narmax_e4_chain
    root, params, fitted = chain
    for path in sorted((root / "scans").glob("e4_*.parquet")):
        assert read_scan_intensities(path) is not None, path.name
    demos = json.loads((root / "logs" / "demos.json").read_text())["demos"]
    assert all(r["collisions"] == 0 for d in demos.values() for r in d["runs"].values())
    table = fit_narmax_colour.load_colour_demos(root / "scans", params.demos, params.bands,
                                                params.tolerance)
    by_room = table.groupby("demo")["c"].unique()
    assert by_room["e4_green"].tolist() == [1] and by_room["e4_red"].tolist() == [2]
    # The demonstrator turns left at green and right at red.
    assert fitted["demonstration_signs"] == {"green_omega_positive": 1.0,
                                             "red_omega_negative": 1.0}


def test_fit_has_21_terms_with_colour_and_folds_by_run(narmax_e4_chain):
    chain = narmax_e4_chain
    _, _, fitted = chain
    assert len(fitted["term_table"]) == 21
    variables = {f[0] for row in fitted["term_table"] for f in row["factors"]}
    assert "c" in variables
    folds = fitted["validation"]["omega"]["folds"]
    assert sorted(r for f in folds for r in f["test_runs"]) == list(range(6))
    # At this size (6 short runs) 21 degree-2 terms explain the training runs but do not
    # carry over to held-out runs; the make-all size is judged in the report.
    assert sum(row["err"] for row in fitted["term_table"]) > 0.9
    assert fitted["validation"]["omega"]["one_step"]["nrmse"] > 0


def test_closed_loop_turn_signs(narmax_e4_chain):
    chain = narmax_e4_chain
    root, _, fitted = chain
    out = narmax_colour_loop.run({"narmax_colour_models": fitted,
                                  "narmax_demo_logs": root / "logs"},
                                 narmax_colour_loop.Params(n_runs=2, n_steps=60))
    results = out["narmax_colour_closed_loop"]["results"]
    assert set(results) == {"narmax", "published", "published_mirrored", "demonstrator"}
    demo = results["demonstrator"]
    assert demo["green"]["turn_share"] == 1.0 and demo["red"]["turn_share"] == 1.0
    assert demo["cramers_v"] == pytest.approx(1.0)
    for result in results.values():
        assert 0.0 <= result["cramers_v"] <= 1.0
        assert result["green"]["n_runs"] == 2


def test_cramers_v():
    colour = np.array([0, 0, 1, 1])
    assert narmax_colour_loop.cramers_v(colour, np.array([False, False, True, True])) == 1.0
    assert narmax_colour_loop.cramers_v(colour, np.array([False, True, False, True])) == 0.0
