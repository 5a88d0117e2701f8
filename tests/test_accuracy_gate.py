"""The regression gate on real numbers: recompute every UCI and danger number and compare.

This is what makes CI catch a change in accuracy, in either direction: a number that falls
below its baseline by more than its tolerance is a regression, one that rises above it is an
unexplained change (the usual cause is a leak) until the baseline is updated on purpose.
"""

from __future__ import annotations

import copy
from pathlib import Path

import pytest

from pipeline.evaluation import regression_gate as gate
from pipeline.io.artifacts import read_json
from pipeline.params import read_toml
from stages import validate

ROOT = Path(__file__).resolve().parents[1]
BASELINE = ROOT / "reports" / "baseline.json"
UCI_GROUPS = ("24", "4", "2")


@pytest.fixture(scope="module")
def known_failures() -> dict[str, str]:
    return gate.known_failures_from(read_toml(ROOT / "params.toml"))


@pytest.fixture(scope="module")
def uci_result(repo_graph, uci_inputs) -> dict:
    return validate.run(uci_inputs, repo_graph.params["validate"])["uci_validation"]


def test_uci_numbers_match_baseline(uci_result, known_failures):
    rows = gate.compare(uci_result, read_json(BASELINE), known_failures, groups=UCI_GROUPS)
    measured = [r for r in rows if r.current is not None]
    # Counted from what was recomputed, not from the baseline: 3 configs x 13+ models x
    # 4 protocols of accuracy, and per-class recall beside each.
    assert sum(r.key in validate.PROTOCOLS for r in measured) >= 140
    assert sum("/recall:" in r.key for r in measured) >= 500
    bad = gate.failures(rows)
    assert not bad, "UCI numbers changed:\n" + gate.format_rows(bad)


def test_shuffled_folds_in_place_of_blocked_ones_fail_the_gate(uci_result, known_failures):
    """The leak the gate exists for: blocked folds replaced by shuffled ones raise the 24-sensor
    raw k-NN from about 79 % to 89 %, and the gate names that row as risen."""
    leaked = copy.deepcopy(uci_result)
    for models in leaked["uci"].values():
        for protocols in models.values():
            protocols["blocked_10fold"] = protocols["stratified_10fold"]
    rows = gate.compare(leaked, read_json(BASELINE), known_failures, groups=UCI_GROUPS)
    risen = {r.name for r in gate.failures(rows) if r.status == "ROSE"}
    assert "24/kth_set_knn/blocked_10fold" in risen
    assert all(r.status != "DROP" for r in rows if r.key == "blocked_10fold")


def test_danger_numbers_match_baseline(danger_graph, known_failures):
    """Danger classifiers: accuracy and the recall of every state present, per variant and
    model, recomputed from the real laser logs."""
    validation = read_json(danger_graph.path("danger_validation"))
    rows = gate.compare({"danger": validation}, read_json(BASELINE), known_failures,
                        groups=("danger/",))
    measured = [r for r in rows if r.current is not None]
    assert sum(r.key.startswith("recall:") for r in measured) >= 50
    bad = gate.failures(rows)
    assert not bad, "danger classifier numbers changed:\n" + gate.format_rows(bad)


def test_every_known_failure_still_fails(repo_graph, uci_result, danger_graph, known_failures):
    """An entry of [gate.known_failures] that no longer matches a failing row is stale."""
    validation = read_json(danger_graph.path("danger_validation"))
    rows = gate.compare({**uci_result, "danger": validation}, read_json(BASELINE),
                        known_failures, groups=(*UCI_GROUPS, "danger/"))
    assert gate.unused_known_failures(rows, known_failures) == []


def test_check_command_on_real_numbers(uci_result, danger_graph, tmp_path):
    """`python -m pipeline check` on a metrics.json of real recomputed numbers: passes against
    the committed baseline, and names the row when one of them is moved."""
    from pipeline import cli
    from pipeline.io.artifacts import write_json

    validation = read_json(danger_graph.path("danger_validation"))
    metrics = {"uci": uci_result["uci"], "danger": validation}
    path = tmp_path / "metrics.json"
    write_json(path, metrics)
    args = ["check", "--metrics", str(path), "--baseline", str(BASELINE), "--json"]
    assert cli.main(args) == 0
    validation["variants"]["fused"]["decision_tree"]["per_class_recall"]["dangerous"] -= 0.2
    write_json(path, metrics)
    assert cli.main(args) == cli.EXIT_REGRESSION
