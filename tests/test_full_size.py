"""Full-size runs: one place for the sizes (params.toml), outputs under build/full, nothing of
``make all``'s touched or re-run (the report's side: tests/viz/test_site_full_size.py)."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from pipeline import full_size
from pipeline.full_results import full_size_inputs, mirrored, run_records
from pipeline.graph import Graph
from pipeline.io import artifacts
from tests.test_graph import PARAMS
from tests.test_graph import built as built  # the fixtures
from tests.test_graph import project as project

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def graph() -> Graph:
    return Graph(PARAMS)


def test_every_full_table_is_sizes_of_its_own_stage(graph):
    tables = full_size.stages_with_full_sizes(graph)
    assert {"dagger", "replay_closed_loop", "replay_people", "boolnet_sweep", "bayes_maps",
            "wayfinding_closed_loop"} <= set(tables)
    for name, table in tables.items():
        params = graph.params[name]
        assert params.full == table
        full = dataclasses.replace(params, **params.full)  # __post_init__ checks the values
        assert all(getattr(full, k) == v or list(getattr(full, k)) == v
                   for k, v in table.items()), name


def test_every_stage_with_a_full_entry_point_has_a_full_table(graph):
    tables = full_size.stages_with_full_sizes(graph)
    for module in (REPO / "stages").glob("*.py"):
        text = module.read_text()
        assert "FULL = {" not in text or module.stem.startswith("boolnet"), module.name
        if "main(STAGE.name)" in text:
            assert module.stem in tables, f"{module.name} has --full but no [.full] table"


def test_editing_a_full_table_changes_no_stage_hash(graph, tmp_path):
    before = graph._params_hash("dagger"), graph._raw_hash("dagger")
    edited = tmp_path / "params.toml"
    text = PARAMS.read_text()
    assert text.count("[dagger.full]\n") == 1
    edited.write_text(text.replace("[dagger.full]\n", "[dagger.full]\nruns_per_room = 9\n"))
    after = Graph(edited, root=tmp_path)
    assert after.params["dagger"].full["runs_per_room"] == 9
    assert (after._params_hash("dagger"), after._raw_hash("dagger")) == before


def test_mirrored_paths_keep_the_tree_without_build():
    assert mirrored("build/closed_loop.json") == Path("closed_loop.json")
    assert mirrored("build/models/dagger") == Path("models/dagger")
    assert mirrored("reports/boolnet") == Path("reports/boolnet")
    assert mirrored("/p/build/x.json", "/p") == Path("x.json")
    with pytest.raises(ValueError, match="not inside the project"):
        mirrored("/abs/x.json", "/p")


def test_a_full_size_run_writes_under_build_full_only(project):
    tiny = ("[bayes_maps.full]\nplacements_per_location = 2\ntest_placements_per_location = 2\n"
            "random_minutes = 0.2\nbehaviour_runs = 1\nbehaviour_steps = 5\nwall_steps = 5\n"
            "pgmpy_checks = 1\n")
    text = project.params.read_text()
    # The table runs to the next line that opens a table (its values may hold arrays).
    text = re.sub(r"\[bayes_maps\.full\][^\n]*\n(?:(?!\[)[^\n]*\n)*", tiny + "\n", text)
    project.params.write_text(text)
    written = full_size.run_full(["bayes_maps"], str(project.params))
    full = project.root / "build" / "full"
    assert sorted(p.relative_to(full).as_posix() for p in written) == [
        "bayes_maps.json", "models/bayesmap_prox.json"]
    assert not (project.root / "build" / "bayes_maps.json").exists()  # make all's: untouched
    record = run_records(full)["bayes_maps"]
    assert record["sizes"]["behaviour_steps"] == 5 and record["inputs_from_full_size"] == []
    graph = project.graph()
    assert graph.status("bayes_maps") == "never run"
    paths = graph.paths
    found = full_size_inputs(full, paths, ("bayes_maps", "bayesmap_prox_model", "bayes_light"),
                             project.root)
    assert set(found) == {"bayes_maps", "bayesmap_prox_model"}
    assert found["bayes_maps"] == artifacts.read_json(full / "bayes_maps.json")


def test_a_stage_without_full_sizes_is_refused_by_name():
    with pytest.raises(SystemExit, match="no \\[STAGE.full\\] table for discretise"):
        full_size.run_full(["discretise"], str(PARAMS))


def test_an_optional_input_decides_up_to_date_by_its_presence_and_content(built):
    """The report reads build/full when it exists: a full-size run appearing, changing or
    going away re-runs it; absent throughout, nothing runs."""
    graph = built.graph()
    info = graph.by_name["discretise"]
    graph.by_name["discretise"] = dataclasses.replace(info, optional_inputs=("full_results",))
    assert graph.status("discretise") == "params changed"  # a new input: one more run
    graph.run_stage("discretise")
    assert graph.status("discretise") == "up to date"  # absent then and now
    folder = graph.path("full_results")
    (folder / "runs").mkdir(parents=True)
    artifacts.write_json(folder / "runs" / "x.json", {"seconds": 1})
    assert graph.status("discretise") == "optional input full_results changed"
    graph.run_stage("discretise")
    assert graph.status("discretise") == "up to date"
    (folder / "runs" / "x.json").unlink()
    assert graph.status("discretise") == "optional input full_results changed"  # a folder
    (folder / "runs").rmdir()
    folder.rmdir()
    assert graph.status("discretise") == "optional input full_results removed"
