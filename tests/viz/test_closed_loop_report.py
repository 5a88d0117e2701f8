"""Closed-loop report fragments render the verdict, held-out rooms and DAgger from the
closed_loop document."""

from __future__ import annotations

from pipeline.evaluation.closed_loop import run_metrics, summarise_runs
from pipeline.viz.closed_loop_report import closed_loop_section
from stages.replay_closed_loop import gate_entry


def _entry(successes: list[bool]) -> dict:
    runs = []
    for ok in successes:
        r = run_metrics([0.0, 0.1], [[0, 0, 0], [0.1, 0, 0]], [[0.3, 0], [0.3, 0]],
                        [False, not ok], min_laps=0)
        r["in_band_fraction"] = 0.9 if ok else 0.2
        r["stuck"] = not ok
        runs.append(r)
    return {**gate_entry(runs), "summary": summarise_runs(runs), "runs": runs}


def test_section_lists_every_result_with_its_interval():
    held = {**_entry([True, False]), "successes_per_room": [1], "room_seeds": [9000],
            "starts_per_room": 2}
    closed = {
        "order": {"controllers": ["scripted_rule", "bayesnet_4", "bayesnet_4_dagger"],
                  "scenarios": ["uci_room"]},
        "results": {"scripted_rule": {"uci_room": _entry([True, True]),
                                      "held_out_rooms": held},
                    "bayesnet_4": {"uci_room": _entry([True, False]), "held_out_rooms": held},
                    "bayesnet_4_dagger": {"uci_room": _entry([True, True])}},
        "n_steps": 10, "min_laps": 3, "wall_band": [0.4, 1.0], "stuck_s": 30.0,
        "min_in_band": 0.8,
        "held_out": {"n_rooms": 1, "first_seed": 9000, "starts": 2, "n_steps": 10},
        "dagger": {"training_rooms": ["uci_room"], "iterations": 1, "models": {"bayesnet_4": [
            {"iteration": 0, "training_samples": 10, "visited_states": 5,
             "training_rooms_success_rate": 0.5, "training_rooms_median_in_band": 0.6,
             "disagreement_with_demonstrator": 0.1}]}},
    }
    html, metrics = closed_loop_section(closed)
    assert "along the followed wall" in html and "held-out success" in html
    assert "1/2" in html and "DAgger" in html and "(the rule itself)" in html
    assert metrics["scenarios"]["bayesnet_4"]["uci_room"]["success_rate"] == 0.5
    assert metrics["held_out_rooms"]["bayesnet_4"]["success_ci"][0] > 0
    assert metrics["dagger"]["bayesnet_4_dagger"]["uci_room"]["median_in_band"] == 0.9
    # No figure for a scenario a controller did not run in.
    assert "bayesnet_4_dagger_second_room" not in html
