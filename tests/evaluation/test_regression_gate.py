"""The gate's rules on small documents: both directions, per-row tolerance, rows at zero."""

from __future__ import annotations

import json

import pytest

from pipeline import cli
from pipeline.evaluation import regression_gate as gate


def entry(accuracy: float, n: int, recalls: dict[str, tuple[float, int]] | None = None) -> dict:
    """A classifier's metrics entry: accuracy over n, and per class (recall, support)."""
    recalls = recalls or {}
    labels = list(recalls)
    matrix = [[support if i == j else 0 for j in range(len(labels))]
              for i, (_, support) in enumerate(recalls.values())]
    return {"accuracy": accuracy, "n_test": n, "labels": labels, "confusion_matrix": matrix,
            "per_class_recall": {k: r for k, (r, _) in recalls.items()}}


def metrics(knn: float = 0.79, static: float = 1.0, rare: float = 0.5) -> dict:
    return {"uci": {"24": {"knn": {
        "blocked_10fold": entry(knn, 5456, {"a": (0.8, 5000), "b": (rare, 456)}),
        "static": entry(static, 15)}}}}


def statuses(current: dict, baseline: dict, known: dict | None = None) -> dict[str, str]:
    return {r.name: r.status for r in gate.compare(current, baseline, known)}


def test_tolerance_follows_sample_size():
    small = gate.tolerance(1.0, 15, None, 0.005)
    large = gate.tolerance(0.79, 5456, None, 0.005)
    assert 1 / 15 < small < 3 / 15  # one sample of 15, even two, is within tolerance
    assert 0.005 < large < 0.02  # about a percentage point on 5,456 samples
    assert gate.tolerance(0.9999, 100_000, None, 0.005) == 0.005  # the floor
    assert gate.tolerance(0.5, None, 0.01, 0.005) == pytest.approx(0.02)  # an own SE


def test_unchanged_numbers_pass():
    base = gate.make_baseline(metrics())
    rows = gate.compare(metrics(), base)
    assert {r.status for r in rows} == {"ok"}
    assert gate.failures(rows) == [] and gate.changed(rows) == []


def test_a_drop_and_a_rise_both_fail():
    base = gate.make_baseline(metrics())
    got = statuses(metrics(knn=0.76), base)
    assert got["24/knn/blocked_10fold"] == "DROP"
    got = statuses(metrics(knn=0.89), base)  # what shuffled folds do to this row
    assert got["24/knn/blocked_10fold"] == "ROSE"
    assert all(r.status == "ROSE" for r in gate.failures(gate.compare(metrics(knn=0.89), base)))
    # Within about one percentage point on 5,456 samples, either way: unchanged.
    assert statuses(metrics(knn=0.785), base)["24/knn/blocked_10fold"] == "ok"
    assert statuses(metrics(knn=0.795), base)["24/knn/blocked_10fold"] == "ok"


def test_fifteen_sample_rows_tolerate_one_sample():
    base = gate.make_baseline(metrics())
    assert statuses(metrics(static=14 / 15), base)["24/knn/static"] == "ok"
    assert statuses(metrics(static=10 / 15), base)["24/knn/static"] == "DROP"


def test_missing_and_new_rows_fail():
    base = gate.make_baseline(metrics())
    current = metrics()
    del current["uci"]["24"]["knn"]["static"]
    current["uci"]["24"]["tree"] = {"static": entry(0.9, 15)}
    got = statuses(current, base)
    assert got["24/knn/static"] == "MISSING"
    assert got["24/tree/static"] == "new"
    assert {r.name for r in gate.failures(gate.compare(current, base))} == {
        "24/knn/static", "24/tree/static"}


def test_a_present_class_never_recalled_fails_unless_listed():
    base = gate.make_baseline(metrics(rare=0.0))
    row = "24/knn/blocked_10fold/recall:b"
    assert statuses(metrics(rare=0.0), base)[row] == "ZERO"
    known = {"24/*/blocked_10fold/recall:b": "class b is never in the training folds"}
    rows = gate.compare(metrics(rare=0.0), base, known)
    listed = next(r for r in rows if r.name == row)
    assert listed.status == "known failure" and "never in the training" in listed.reason
    assert gate.failures(rows) == [] and listed in gate.changed(rows)
    assert gate.unused_known_failures(rows, known) == []
    # Fixed: the row rises, fails as a change, and the entry is reported as stale.
    rows = gate.compare(metrics(rare=0.6), base, known)
    assert next(r for r in rows if r.name == row).status == "ROSE"
    assert gate.unused_known_failures(rows, known) == list(known)


def test_absent_classes_are_not_gated():
    current = metrics()
    current["uci"]["24"]["knn"]["blocked_10fold"]["per_class_recall"]["c"] = 0.0  # support 0
    names = {r.name for r in gate.compare(current, gate.make_baseline(current))}
    assert "24/knn/blocked_10fold/recall:b" in names
    assert "24/knn/blocked_10fold/recall:c" not in names


def test_closed_loop_rows_carry_their_own_spread():
    current = {"closed_loop_ci": {"uci_room": {"bn": {
        "success_rate": {"value": 0.95, "n": 20},
        "median_in_band": {"value": 0.9, "se": 0.01}}}}}
    base = gate.make_baseline(current)
    current["closed_loop_ci"]["uci_room"]["bn"]["median_in_band"]["value"] = 0.85
    got = statuses(current, base)
    assert got["closed_loop_ci/uci_room/bn/median_in_band"] == "DROP"  # 5 points > 2 SE of 1
    assert got["closed_loop_ci/uci_room/bn/success_rate"] == "ok"


def test_closed_loop_section_from_runs():
    runs = {"bn": {"uci_room": {"n_runs": 4, "success_rate": 0.75, "median_in_band": 0.9,
                                "in_band_fractions": [0.9, 0.9, 0.9, 0.9]},
                   "held_out_rooms": {"n_runs": 4, "success_rate": 0.5, "median_in_band": 0.8,
                                      "in_band_fractions": [0.6, 0.8, 0.8, 1.0]}}}
    section = gate.closed_loop_section(runs)["closed_loop_ci"]
    assert section["uci_room"]["bn"]["success_rate"] == {"value": 0.75, "n": 4}
    assert section["uci_room"]["bn"]["median_in_band"]["se"] == 0.0  # the floor applies
    spread = section["held_out_rooms"]["bn"]["median_in_band"]["se"]
    assert spread == pytest.approx(1.2533 * 0.163299 / 2, rel=1e-4)
    rows = gate.compare(gate.closed_loop_section(runs), gate.make_baseline(
        gate.closed_loop_section(runs)), exclude=gate.TEST_ONLY_GROUPS)
    assert rows == []  # check on metrics.json leaves the make-test-only rows out


def test_old_baseline_format_is_refused_with_the_fix():
    with pytest.raises(ValueError, match="baseline --update"):
        gate.compare(metrics(), {"tolerance": 0.005, "uci": {}})


def test_known_failures_need_reasons():
    with pytest.raises(ValueError, match="reason"):
        gate.known_failures_from({"gate": {"known_failures": {"a/b/c": ""}}})
    with pytest.raises(ValueError, match="unknown key"):
        gate.known_failures_from({"gate": {"tolerance": 0.1}})


# --- the command line, on metrics.json files ---------------------------------------------


@pytest.fixture
def files(tmp_path):
    params = tmp_path / "params.toml"
    params.write_text('[gate.known_failures]\n"24/*/recall:b" = "b is rare"\n')
    metrics_path, baseline_path = tmp_path / "metrics.json", tmp_path / "baseline.json"
    metrics_path.write_text(json.dumps(metrics()))
    return params, metrics_path, baseline_path


def check(files, *extra: str) -> int:
    params, metrics_path, baseline_path = files
    return cli.main(["--params", str(params), "check", "--metrics", str(metrics_path),
                     "--baseline", str(baseline_path), *extra])


def test_check_cli_both_ways(files, capsys):
    params, metrics_path, baseline_path = files
    assert cli.main(["--params", str(params), "baseline", "--metrics", str(metrics_path),
                     "--baseline", str(baseline_path), "--update", "--skip-closed-loop"]) == 0
    assert json.loads(baseline_path.read_text())["tolerance_floor"] == gate.DEFAULT_FLOOR
    capsys.readouterr()
    assert check(files) == 0
    assert "0 DROP" not in capsys.readouterr().out

    metrics_path.write_text(json.dumps(metrics(knn=0.89)))
    assert check(files) == cli.EXIT_REGRESSION
    out = capsys.readouterr().out
    assert "24/knn/blocked_10fold" in out and "ROSE" in out and "leakage" in out
    assert "0.7900" in out and "0.8900" in out and "+0.1000" in out  # old, new, delta

    assert check(files, "--json") == cli.EXIT_REGRESSION
    report = json.loads(capsys.readouterr().out)
    assert report["failed"] == ["24/knn/blocked_10fold"]
    row = report["rows"][0]
    assert (row["baseline"], row["current"], row["status"]) == (0.79, 0.89, "ROSE")
    assert row["delta"] == pytest.approx(0.1)


def test_baseline_floor_is_kept_unless_given(files):
    params, metrics_path, baseline_path = files
    base = ["--params", str(params), "baseline", "--metrics", str(metrics_path),
            "--baseline", str(baseline_path), "--update", "--skip-closed-loop"]
    assert cli.main([*base, "--tolerance", "0.02"]) == 0
    assert cli.main(base) == 0
    assert json.loads(baseline_path.read_text())["tolerance_floor"] == 0.02


def test_check_without_baseline_says_how_to_make_one(files, caplog):
    assert check(files) == cli.EXIT_FAILED
    assert "baseline --update" in caplog.text
