"""The danger page's early-warning section: each forecast beside its persistence reference,
recall and precision per state, per log, the chosen rule, and why "terminal" is unmeasured."""

from __future__ import annotations

from pipeline.viz.pages import danger
from tests.viz.site_fixtures import STATES, danger_inputs


def _entry(recall: dict, precision: float = 0.8) -> dict:
    full = {s: recall.get(s) for s in STATES}
    present = [v for v in full.values() if v is not None]
    return {"accuracy": 0.9, "min_recall_present": min(present), "n_test": 200,
            "per_class_recall": full, "per_class_precision": dict.fromkeys(full, precision),
            "labels": STATES, "confusion_matrix": [[1] * 5 for _ in range(5)],
            "per_log": {"intel": {"n_test": 120, "per_class_recall": full,
                                  "per_class_precision": dict.fromkeys(full, precision)}}}


def _inputs_with(variant: str, ordinal: dict) -> dict:
    """The page's inputs with one ordinal-warning variant beside the persistence forecast."""
    inputs = danger_inputs()
    validation = inputs["danger_validation"]
    validation["variants"] = {
        variant: {"ordinal": ordinal},
        "persistence": {"persistence": _entry(
            {"in_view_safe": 0.95, "avoidance_needed": 0.86, "dangerous": 0.75}, 0.75)}}
    validation["labels"].update(ordinal="ordinal warning", persistence="persistence")
    return inputs


def test_forecasts_stand_beside_persistence():
    ordinal = _entry({"in_view_safe": 0.94, "avoidance_needed": 0.89, "dangerous": 0.82}, 0.68)
    ordinal["folds"] = [{"thresholds": [0.35, 0.2], "inner": {"worst_margin": -0.012}}]
    inputs = _inputs_with("early_warning_ordinal", ordinal)
    inputs["danger_validation"]["terminal_ahead"] = {"n_targets": 0, "n_targets_worst": 0, "logs": {
        "leg_tracker_positive": {"n_terminal_scans": 38, "duration_s": 0.48,
                                 "n_forecast_rows": 0}}}
    page = danger.build(inputs)
    html = page.headline
    assert "ordinal warning" in html and "68.0 %" in html  # precision beside the recall
    assert 'class="bad">94.0 %' in html  # safe: below persistence's 95 %
    assert 'class="good">82.0 %' in html  # dangerous: above persistence's 75 %
    assert "0 forecast rows" in html and "38 terminal scans in 0.48 s" in html
    assert page.metrics["early_warning_ordinal/ordinal/precision/dangerous"] == 0.68
    assert page.metrics["persistence/persistence/recall/dangerous"] == 0.75
    details = "".join(page.details.values())
    assert "intel" in details and "0.35, 0.2" in details and "-0.012" in details


def test_the_floor_rule_stands_beside_persistence_with_its_stay_thresholds():
    floor = _entry({"in_view_safe": 0.96, "avoidance_needed": 0.87, "dangerous": 0.77}, 0.7)
    floor["folds"] = [{"thresholds": [0.5, 0.25], "stay": [0.15, 0.25],
                       "inner": {"worst_margin": -0.03, "floor_margin": 0.004}}]
    inputs = _inputs_with("early_warning_ordinal_floor", floor)
    page = danger.build(inputs)
    assert 'class="good">96.0 %' in page.headline  # safe: above persistence's 95 %
    assert page.metrics["early_warning_ordinal_floor/ordinal/recall/in_view_safe"] == 0.96
    details = "".join(page.details.values())
    assert "0.15, 0.25" in details and "+0.004" in details and "-0.030" in details


def test_the_rule_in_hindsight_is_shown_as_a_bound_and_never_as_a_metric():
    ordinal = _entry({"in_view_safe": 0.94, "avoidance_needed": 0.89, "dangerous": 0.82}, 0.68)
    ordinal["rule_bound"] = {"thresholds": [0.35, 0.3], "stay": [0.4, 0.3],
                             "recall": {"in_view_safe": 0.95, "avoidance_needed": 0.898,
                                        "dangerous": 0.798},
                             "floor_margin": -0.0025, "goal_margin": -0.002,
                             "worst_margin": -0.0025}
    inputs = _inputs_with("early_warning_ordinal", ordinal)
    page = danger.build(inputs)
    shown = next(html for title, html in page.details.items() if "hindsight" in title)
    assert "Not forecasts" in shown and "89.8 %" in shown and "0.4, 0.3" in shown
    assert "-0.002" in shown and "-0.003" in shown  # goal margin, floor margin (rounded)
    assert "89.8 %" not in page.headline
    assert not any("bound" in key for key in page.metrics)
    del ordinal["rule_bound"]  # results without it (older runs): no table
    page = danger.build(inputs)
    assert not next(html for title, html in page.details.items() if "hindsight" in title)
