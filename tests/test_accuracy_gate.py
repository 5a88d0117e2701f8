"""The accuracy regression gate: recompute every UCI accuracy and compare with the baseline.

This is what makes CI catch a drop in accuracy: any (configuration, model, protocol) whose
accuracy falls more than the baseline's tolerance below reports/baseline.json fails the build.
Raising the baseline is a deliberate `python -m pipeline baseline --update`.
"""

from __future__ import annotations

from pathlib import Path

from pipeline.evaluation import regression_gate as gate
from pipeline.io.artifacts import read_json
from stages import validate

BASELINE = Path(__file__).resolve().parents[1] / "reports" / "baseline.json"


def test_no_accuracy_below_baseline(repo_graph, uci_inputs):
    baseline = read_json(BASELINE)
    result = validate.run(uci_inputs, repo_graph.params["validate"])["uci_validation"]
    tolerance = float(baseline["tolerance"])
    rows = [r for r in gate.compare(result, baseline) if not r.config.startswith("danger/")]
    assert len(rows) >= 100, "the baseline should cover every model x configuration x protocol"
    bad = gate.failures(rows, tolerance)
    assert not bad, "accuracy regression:\n" + gate.format_rows(bad, tolerance)


def test_gate_flags_a_drop_and_a_missing_entry():
    baseline = {"tolerance": 0.005, "uci": {"4": {"m": {"blocked_10fold": 0.99},
                                                 "gone": {"blocked_10fold": 0.5}}}}
    metrics = {"uci": {"4": {"m": {"blocked_10fold": {"accuracy": 0.98}}}}}
    statuses = {r.model: r.status(0.005) for r in gate.compare(metrics, baseline)}
    assert statuses == {"m": "DROP", "gone": "MISSING"}
    metrics["uci"]["4"]["m"]["blocked_10fold"]["accuracy"] = 0.986
    assert [r.status(0.005) for r in gate.compare(metrics, baseline)][1] == "ok"


def test_no_danger_recall_below_baseline(danger_graph):
    """Danger classifiers: accuracy and the minimum per-class recall over the states present,
    per variant and model, recomputed from the real laser logs."""
    baseline = read_json(BASELINE)
    validation = read_json(danger_graph.path("danger_validation"))
    tolerance = float(baseline["tolerance"])
    rows = [r for r in gate.compare({"danger": validation}, baseline)
            if r.config.startswith("danger/")]
    assert len(rows) >= 20
    bad = gate.failures(rows, tolerance)
    assert not bad, "danger classifier regression:\n" + gate.format_rows(bad, tolerance)
