"""The site's parts: targets and statuses, the family registry, recordings, what changed."""

from __future__ import annotations

from pathlib import Path

import html_check
import pytest

from pipeline.evaluation import regression_gate as gate
from pipeline.params import ParamsError
from pipeline.viz.pages import FAMILIES, Family, FamilyPage
from pipeline.viz.site.build import build_site
from pipeline.viz.site.changes import changes_html, gate_changes
from pipeline.viz.site.recordings import Folder, build_index, recordings_html
from pipeline.viz.site.targets import (
    NOT_MEASURED,
    FamilyTargets,
    Target,
    format_value,
    load_targets,
    status,
    summary_rows,
)

ROOT = Path(__file__).resolve().parents[2]
PROVENANCE = {"commit": "abc123", "params_sha256": "f" * 64, "libraries": {"numpy": "2"},
              "machine": "test", "python": "3.11", "date": "2026-01-01 00:00 UTC"}


def test_status_against_goal_published_or_neither():
    t = Target(key="k", what="w", protocol="p", goal=0.9, published=0.8)
    assert status(None, t) == NOT_MEASURED
    assert status(0.95, t) == "meets" and status(0.0, t) == "below"
    assert status(0.2, Target("k", "w", "p", goal=1.0, better="lower", unit="ms")) == "meets"
    assert status(70.0, Target("k", "w", "p", goal=1.0, better="lower", unit="ms")) == "above"
    assert status(0.85, Target("k", "w", "p", published=0.933)) == "below published"
    assert status(1.0, Target("k", "w", "p", published=0.933)) == "matches published"
    assert status(0.5, Target("k", "w", "p")) == "no published figure"


def test_a_zero_is_a_number_and_a_missing_value_is_not():
    assert format_value(0.0, "%") == "0.0 %"
    assert format_value(None, "%") == NOT_MEASURED
    assert format_value(0.123, "pp") == "+12.3 pp" and format_value(3, "") == "3"


def test_targets_file_errors_name_the_file_family_and_row(tmp_path):
    path = tmp_path / "targets.toml"
    path.write_text('[uci]\ntitle = "UCI"\n[[uci.rows]]\nkey = "a"\nwhat = "w"\n'
                    'protocol = "p"\ngaol = 0.9\n')
    with pytest.raises(ParamsError, match=r"targets.toml \[uci\] rows\[0\].*'gaol'.*'goal'"):
        load_targets(path)
    path.write_text('[uci]\ntitle = "UCI"\n' + '[[uci.rows]]\nkey = "a"\nwhat = "w"\n'
                    'protocol = "p"\n' * 2)
    with pytest.raises(ParamsError, match=r"\[uci\]: key listed twice: a"):
        load_targets(path)


def test_committed_targets_cover_every_registered_family_in_one_screen():
    targets = load_targets(ROOT / "reports" / "targets.toml")
    for family in FAMILIES:
        assert targets[family.name].rows, family.name
    assert {"narmax", "bayesmap", "boolnet", "wayfinding"} <= set(targets)
    assert sum(r.summary for t in targets.values() for r in t.rows) <= 40


def test_a_family_added_by_registration_gets_its_page_row_and_nav(tmp_path):
    """What the lead does with a handed-over section: wrap it, register it, nothing else."""
    narmax = Family("narmax", "NARMAX and k-means regions", (), lambda inputs: FamilyPage(
        headline="<p>ERR table</p>", details={"Terms": "<table><tr><td>u4</td></tr></table>"},
        metrics={"e3/boxes/success_rate": 0.9, "e5/success_rate": None}))
    extra = Family("boolnet", "Boolean networks", (), lambda inputs: FamilyPage(
        headline="<p>box plots</p>", metrics={"sweep/runs": 250}))
    targets = {"narmax": FamilyTargets("NARMAX", (
        Target("e3/boxes/success_rate", "E3 boxes", "20 starts", goal=0.85, published=0.85),
        Target("e5/success_rate", "E5", "10 runs", goal=1.0)))}
    built = [(f, f.build({})) for f in (narmax, extra)]
    site = build_site("T", built, targets, 0, [], [], PROVENANCE)
    (tmp_path / "pages").mkdir()
    (tmp_path / "index.html").write_text(site.index)
    for name, data in site.pages.items():
        (tmp_path / "pages" / name).write_bytes(data)
    index = html_check.parse(tmp_path / "index.html")
    assert index.values["narmax/e3/boxes/success_rate"] == repr(0.9)
    assert index.cell_text["narmax/e3/boxes/success_rate"] == "90.0 %"
    assert index.cell_text["narmax/e5/success_rate"] == NOT_MEASURED
    assert index.values["boolnet/sweep/runs"] == repr(250.0)  # no targets rows: still a row
    for page in [tmp_path / "index.html", *(tmp_path / "pages").glob("*.html")]:
        parsed = html_check.parse(page)
        assert html_check.unresolved(tmp_path, page, parsed.links) == [], page
        assert "pages/narmax.html" in [link.removeprefix("../") for link in parsed.links]
    text = (tmp_path / "pages" / "narmax.html").read_text()
    assert text.index("ERR table") < text.index("<details><summary>Terms")


def test_a_row_kept_off_the_summary_is_still_on_its_family_page(tmp_path):
    family = Family("narmax", "NARMAX", (), lambda inputs: FamilyPage(
        headline="<p>h</p>", metrics={"e1/a": 0.5, "e1/b": 0.25}))
    targets = {"narmax": FamilyTargets("NARMAX", (
        Target("e1/a", "A", "p", goal=0.4),
        Target("e1/b", "B", "p", goal=0.4, summary=False)))}
    site = build_site("T", [(family, family.build({}))], targets, 0, [], [], PROVENANCE)
    (tmp_path / "pages").mkdir()
    (tmp_path / "index.html").write_text(site.index)
    (tmp_path / "pages" / "narmax.html").write_bytes(site.pages["narmax.html"])
    index = html_check.parse(tmp_path / "index.html")
    page = html_check.parse(tmp_path / "pages" / "narmax.html")
    assert "narmax/e1/a" in index.values and "narmax/e1/b" not in index.values
    assert "1 of 1" in site.index
    assert page.cell_text["narmax/e1/b"] == "25.0 %"


def test_two_families_cannot_write_the_same_figure():
    page = FamilyPage(headline="", figures={"a.png": b"x"})
    families = [(Family(n, n, (), lambda i: page), page) for n in ("one", "two")]
    with pytest.raises(ValueError, match="'a.png' is made by two family pages"):
        build_site("T", families, {}, 0, [], [], PROVENANCE)


@pytest.mark.parametrize("name", ["changes", "NARMAX", "../x", ""])
def test_family_names_are_plain_and_not_the_sites_own(name):
    page = FamilyPage(headline="")
    with pytest.raises(ValueError, match="family name"):
        build_site("T", [(Family(name, "t", (), lambda i: page), page)], {}, 0, [], [],
                   PROVENANCE)


def test_summary_rows_keep_target_order_and_add_untargeted_families():
    targets = {"uci": FamilyTargets("UCI", (Target("b", "B", "p"), Target("a", "A", "p")))}
    rows = summary_rows(targets, {"uci": {"a": 0.5}, "new": {"x": 1.0}}, {})
    assert [(r.family, r.target.key, r.value) for r in rows] == [
        ("uci", "b", None), ("uci", "a", 0.5), ("new", "x", 1.0)]


def test_recordings_index_lists_rrd_and_mcap_with_sizes_and_links_only_site_files(tmp_path):
    site = tmp_path / "reports" / "recordings"
    logs = tmp_path / "build" / "demos"
    site.mkdir(parents=True)
    logs.mkdir(parents=True)
    (site / "bn_room.rrd").write_bytes(bytes(1500))
    (site / "notes.txt").write_text("not a recording")
    (logs / "demo.mcap").write_bytes(bytes(10))
    entries = build_index([Folder(site, "sweep {stem}"),
                           Folder(logs, "demo {stem}", {"demo": "the rule in a room"}),
                           Folder(tmp_path / "absent", "nothing")], tmp_path)
    assert [(e["path"], e["bytes"], e["what"]) for e in entries] == [
        ("reports/recordings/bn_room.rrd", 1500, "sweep bn_room"),
        ("build/demos/demo.mcap", 10, "the rule in a room")]
    assert entries[0]["open"] == ".venv/bin/rerun reports/recordings/bn_room.rrd"
    html = recordings_html(entries, "reports/")
    assert '<a href="recordings/bn_room.rrd">' in html
    assert "<code>build/demos/demo.mcap</code>" in html and 'href="build' not in html
    assert "1.5 kB" in html


def test_what_changed_is_the_gates_comparison():
    def uci(accuracies: dict) -> dict:
        return {"uci": {"4": {m: {"blocked_10fold": {"accuracy": a, "n_test": 5000}}
                              for m, a in accuracies.items()}}}

    baseline = gate.make_baseline(uci({"bn": 0.99, "gone": 0.5, "same": 0.9}))
    metrics = uci({"bn": 0.97, "same": 0.9001, "leak": 0.95})
    n, changes = gate_changes(metrics, baseline)
    rows = gate.compare(metrics, baseline)
    assert n == len(rows) == 4
    assert {c.model: c.status for c in changes} == {"bn": "DROP", "gone": "MISSING",
                                                    "leak": "new"}
    assert {(c.model, c.delta, c.tolerance) for c in changes} <= {
        (r.model, r.delta, r.tolerance) for r in rows}  # the gate's own numbers


def test_known_failures_are_listed_apart_with_their_reason():
    metrics = {"danger": {"variants": {"fused": {"majority": {
        "accuracy": 0.6, "n_test": 100, "labels": ["safe", "terminal"],
        "confusion_matrix": [[60, 0], [40, 0]],
        "per_class_recall": {"safe": 1.0, "terminal": 0.0}}}}}}
    baseline = gate.make_baseline(metrics)
    n, changes = gate_changes(metrics, baseline, {"*/majority/*": "reference model"})
    assert [(c.key, c.status, c.reason) for c in changes] == [
        ("recall:terminal", "known failure", "reference model")]
    html = changes_html(n, changes)
    assert "Known failures" in html and "reference model" in html
    assert "are within tolerance" in html  # nothing else changed
