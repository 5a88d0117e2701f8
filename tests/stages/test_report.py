"""The report stage on small fixture artifacts in a temporary folder (no pipeline run): the
site's links resolve, the summary shows metrics.json's numbers, every family has a page and a
row, what is not measured says so, and every page parses."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

from pipeline.io import artifacts
from pipeline.params import read_toml
from stages import report

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "viz"))

import html_check  # noqa: E402
import site_fixtures  # noqa: E402

from pipeline.viz.pages import FAMILIES  # noqa: E402


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> tuple[Path, dict]:
    tmp = tmp_path_factory.mktemp("report")
    site = tmp / "reports"
    site.mkdir()
    shutil.copy(ROOT / "reports" / "targets.toml", site / "targets.toml")
    site_fixtures.other_stages_files(site)
    (tmp / "imported").mkdir()
    (tmp / "imported" / "intel.mcap").write_bytes(bytes(3000))
    inputs = {**site_fixtures.uci_inputs(tmp / "build"), **site_fixtures.danger_inputs(),
              **site_fixtures.closed_loop_inputs(tmp / "build"), **site_fixtures.narmax_inputs(),
              **site_fixtures.boolnet_inputs(), **site_fixtures.bayesmap_inputs(),
              **site_fixtures.wayfinding_inputs(),
              **site_fixtures.people_inputs(),
              "targets": site / "targets.toml", "imported_logs": tmp / "imported",
              "mcap_logs": ROOT / "logs" / "mcap",
              "recording_index": {"bayesnet_4_uci_room": {
                  "what": "every closed-loop run of bayesnet_4 in uci_room", "kind": "overview",
                  "notes": ["decimated: robot positions of one step in 9"]}},
              # the gated 4-sensor BN dropped 2 points since the baseline:
              "params_file": ROOT / "params.toml",
              "baseline": {"tolerance_floor": 0.005, "rows": [
                  {"group": "4", "model": "bn_hill_climb_bic", "key": "blocked_10fold",
                   "value": 0.9934, "n": 5000},
                  {"group": "danger/fused", "model": "majority", "key": "recall:terminal",
                   "value": 0.0, "n": 40, "per_class": True}]}}
    outputs = report.run(inputs, report.Params(title="Fixture report"))
    names = {"report_html": "index.html", "report_pages": "pages", "report_figures": "figures",
             "metrics": "metrics.json"}
    assert set(outputs) == set(report.STAGE.outputs) == set(names)
    for name, value in outputs.items():
        artifacts.save(site / names[name], value)
    return site, json.loads((site / "metrics.json").read_text())


def pages(site: Path) -> list[Path]:
    return [site / "index.html", *sorted((site / "pages").glob("*.html"))]


def test_every_page_parses_and_every_link_and_image_resolves(built):
    site, _ = built
    assert len(pages(site)) >= 6
    for page in pages(site):
        parsed = html_check.parse(page)
        assert parsed.links, page
        assert html_check.unresolved(site, page, parsed.links) == [], page
    # no script and no resource from the network: the folder opens offline
    for page in pages(site):
        text = page.read_text()
        assert "<script" not in text and "http://" not in text and "https://" not in text


def test_summary_numbers_are_the_metrics_json_values(built):
    site, metrics = built
    parsed = html_check.parse(site / "index.html")
    measured = {k: v for k, v in parsed.values.items() if v is not None}
    assert len(measured) >= 10
    for key, value in measured.items():
        family, name = key.split("/", 1)
        assert float(value) == metrics["families"][family][name], key
    bn = metrics["families"]["uci"]["4/bn_hill_climb_bic/blocked_10fold"]
    assert parsed.cell_text["uci/4/bn_hill_climb_bic/blocked_10fold"] == f"{100 * bn:.1f} %"
    assert metrics["targets"]["uci"]["rows"][0]["key"] == "24/bn_hill_climb_bic/blocked_10fold"


def test_every_family_has_a_page_and_a_summary_row(built):
    site, metrics = built
    parsed = html_check.parse(site / "index.html")
    families = {key.split("/", 1)[0] for key in parsed.values}
    assert set(metrics["families"]) == {family.name for family in FAMILIES}
    for family in metrics["families"]:
        assert family in families
        assert f"pages/{family}.html" in parsed.links
        page = html_check.parse(site / "pages" / f"{family}.html")
        assert "<details>" in (site / "pages" / f"{family}.html").read_text()
        assert "index.html" in [link.removeprefix("../") for link in page.links]


def test_missing_numbers_read_not_yet_measured_never_zero(built):
    site, metrics = built
    parsed = html_check.parse(site / "index.html")
    targets = read_toml(ROOT / "reports" / "targets.toml")
    missing = [f"{family}/{row['key']}" for family, table in targets.items()
               for row in table["rows"] if row.get("summary", True)
               and metrics["families"].get(family, {}).get(row["key"]) is None]
    # planned families (NARMAX, Bayesian Maps, ...) and the fixture's absent numbers
    assert "danger/fused/bayesnet/min_recall_present" in missing
    for key in missing:
        assert parsed.values[key] is None
        assert parsed.cell_text[key] == "not yet measured", key
    # a number that is truly 0 still shows as 0, not as missing
    assert metrics["families"]["closed_loop"]["scripted_rule/uci_room/collisions_median"] == 0


def test_what_changed_lists_the_gates_changed_rows(built):
    site, _ = built
    text = html_check.parse(site / "pages" / "changes.html").text
    # the baseline's BN row dropped; its majority row is gone; rows it lacks are "new"
    assert "bn_hill_climb_bic" in text and "0.9934" in text and "0.9694" in text
    assert "-0.0240" in text and "DROP" in text and "MISSING" in text and "new" in text
    assert "What changed" in html_check.parse(site / "index.html").text


def test_recordings_page_links_site_files_and_names_others_by_path(built):
    site, _ = built
    page = site / "pages" / "recordings.html"
    parsed = html_check.parse(page)
    assert "../recordings/bayesnet_4_uci_room.rrd" in parsed.links
    assert "rerun" in parsed.text and "bayesnet_4 in uci_room" in parsed.text
    assert "decimated: robot positions of one step in 9" in parsed.text  # the recording's notes
    assert "logs/mcap/leg_tracker_demo_stationary.mcap" in parsed.text  # bundled log, by path
    assert not any(link.endswith(".mcap") for link in parsed.links)  # outside the site folder
    assert "simulated demonstration: uci_rule in uci_room" in parsed.text


def test_provenance_footer(built):
    site, metrics = built
    text = html_check.parse(site / "index.html").text
    prov = metrics["provenance"]
    assert prov["commit"][:12] in text and prov["params_sha256"][:16] in text
    sklearn = prov["libraries"]["scikit-learn"]
    assert f"scikit-learn {sklearn}" in text


def test_params_recordings_folder_is_the_record_stages_artifact():
    raw = read_toml(ROOT / "params.toml")
    paths = raw["artifacts"]
    assert (Path(paths["targets"]).parent / raw["report"]["recordings"]
            == Path(paths["recordings"]))
    assert "recordings" not in report.STAGE.inputs  # .rrd bytes are never hashed
    assert "recording_index" in report.STAGE.inputs  # what each shows: the stage's index
