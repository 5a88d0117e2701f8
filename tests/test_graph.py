"""Tests for pipeline.graph: wiring, order and incremental re-runs, on the real UCI logs.

Every test that runs stages works in its own temporary project root: a copy of the repo's
params.toml whose [artifacts] point at copies of the logs and at build/report folders under
``tmp_path``. Only the cheap stages (ingest_uci -> coarse_code -> discretise) are run.
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import pytest

from pipeline.graph import STATE_DIR, Graph, Stage
from pipeline.io.uci import UciFormatError
from pipeline.params import ParamsError

REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / "params.toml"
CHEAP = ["ingest_uci", "coarse_code", "discretise"]
ALL_STAGES = ["ingest_uci", "coarse_code", "discretise", "fit_bayesnet", "fit_knn", "validate",
              "import_logs", "ingest_mcap", "label_danger", "fit_danger", "replay_closed_loop",
              "replay_open_loop", "simulate_demos", "narmax_demos", "ingest_narmax_demos",
              "fit_narmax", "validate_narmax", "narmax_closed_loop", "boolnet_sweep", "dagger",
              "bayes_maps", "bayes_recognition", "bayes_light", "bayes_arena", "report",
              "replay_people",
              "wayfinding_classifiers", "wayfinding_live_test", "wayfinding_policies",
              "wayfinding_closed_loop", "record",
              "fit_narmax_colour", "narmax_colour_loop", "fit_narmax_bootstrap",
              "narmax_bootstrap_loop", "fit_narmax_doors", "narmax_doors_loop",
              "boolnet_follow", "boolnet_reeval"]
#: Inputs no stage produces: the bundled logs, and the report's committed files (baseline,
#: targets) and the params file itself (the gate's known failures, the provenance's hash).
#: The runner's caches in build/.state: they may change on any run, and hold no artifact.
CACHES = ("files.json", "stages.json", "seconds.json", "cpu_seconds.json")
RAW_LOGS = ("uci_log_24", "uci_log_4", "uci_log_2", "ros_bags", "carmen_logs", "mcap_logs",
            "baseline", "targets", "params_file")


class Project:
    """A temporary project root with its own params file, log copies and build folder."""

    def __init__(self, root: Path):
        self.root = root
        self.logs = root / "logs"
        self.logs.mkdir()
        for log in (REPO / "logs" / "uci").glob("*.data"):
            shutil.copyfile(log, self.logs / log.name)
        text = PARAMS.read_text()
        for old, new in (('"logs/uci/', f'"{self.logs.as_posix()}/'),
                         ('"build/', f'"{root.as_posix()}/build/'),
                         ('"reports/', f'"{root.as_posix()}/reports/')):
            assert old in text, old
            text = text.replace(old, new)
        self.params = root / "params.toml"
        self.params.write_text(text)

    def graph(self) -> Graph:
        graph = Graph(self.params, root=self.root)
        # Nothing a test does may touch the repo's own logs or build folder.
        for artifact in graph.paths:
            assert graph.path(artifact).is_relative_to(self.root), artifact
        return graph

    def edit(self, old: str, new: str) -> None:
        text = self.params.read_text()
        assert text.count(old) == 1, old
        self.params.write_text(text.replace(old, new))

    def path(self, artifact: str) -> Path:
        return self.graph().path(artifact)

    def build_files(self) -> dict[str, bytes]:
        """Every file under build/ (artifacts and stage state, not the runner's caches of
        file hashes and stage declarations), by relative path."""
        build = self.root / "build"
        return {str(p.relative_to(build)): p.read_bytes()
                for p in sorted(build.rglob("*")) if p.is_file() and p.name not in CACHES}

    def leftovers(self) -> list[Path]:
        return [*self.root.rglob(".*.tmp"), *self.root.rglob(".*.old")]


def run(graph: Graph, caplog: pytest.LogCaptureFixture, **kwargs) -> dict[str, str]:
    """Run up to discretise; return {stage: reason} of the stages that ran, in run order."""
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="pipeline"):
        count = graph.run(["discretise"], **kwargs)
    ran = {r.args[0]: r.args[1] for r in caplog.records if r.msg == "%s: running (%s)"}
    assert count == len(ran)
    return ran


@pytest.fixture
def project(tmp_path: Path) -> Project:
    return Project(tmp_path)


@pytest.fixture
def built(project: Project, caplog: pytest.LogCaptureFixture) -> Project:
    """A project whose cheap stages have run once."""
    assert list(run(project.graph(), caplog)) == CHEAP
    return project


def cheap_outputs(graph: Graph) -> list[str]:
    return [a for name in CHEAP for a in graph.by_name[name].outputs]


# --- incremental runs --------------------------------------------------------------------------


def test_first_run_runs_three_stages_and_second_run_none(project, caplog):
    graph = project.graph()
    assert [graph.status(n) for n in CHEAP] == ["never run"] * 3
    ran = run(graph, caplog)
    assert ran == {name: "never run" for name in CHEAP}
    assert list(ran) == CHEAP  # dependency order
    for artifact in cheap_outputs(graph):
        assert graph.path(artifact).is_file(), artifact
    for name in CHEAP:
        assert (project.root / STATE_DIR / f"{name}.json").is_file()
    # Stages not asked for were not run.
    assert not graph.path("bayesnet_models").exists()
    assert graph.status("fit_bayesnet") == "never run"

    before = project.build_files()
    again = project.graph()  # a fresh process would build a new graph
    assert [again.status(n) for n in CHEAP] == ["up to date"] * 3
    assert run(again, caplog) == {}
    assert project.build_files() == before
    assert project.leftovers() == []


def test_outputs_are_readable_tables(built):
    graph = built.graph()
    from pipeline.io import artifacts

    readings = artifacts.load(graph.path("uci_readings_24"))
    states = artifacts.load(graph.path("uci_states_4"))
    cuts = artifacts.load(graph.path("uci_cut_points"))
    assert len(readings) == 5456 and len(states) == 5456
    assert set(cuts) == {"24", "4", "2"}
    assert artifacts.load(graph.path("uci_ingest_report"))["24"]["rows"] == 5456


def test_param_change_reruns_only_that_stage(built, caplog):
    graph = built.graph()
    cut_points = graph.path("uci_cut_points")
    upstream = {a: graph.path(a).read_bytes() for a in graph.by_name["coarse_code"].outputs}
    old_cuts = cut_points.read_bytes()

    built.edit("max_bins = 8", "max_bins = 2")
    graph = built.graph()
    assert [graph.status(n) for n in CHEAP] == ["up to date", "up to date", "params changed"]
    assert run(graph, caplog) == {"discretise": "params changed"}
    assert cut_points.read_bytes() != old_cuts
    assert {a: graph.path(a).read_bytes() for a in upstream} == upstream
    assert run(built.graph(), caplog) == {}


def test_changed_log_reruns_ingest_and_downstream(built, caplog):
    log = built.logs / "sensor_readings_24.data"
    lines = log.read_text().split("\n")
    fields = lines[0].split(",")
    assert fields[12] != "0.150"
    fields[12] = "0.150"  # S13, in the front arc: its minimum changes
    lines[0] = ",".join(fields)
    log.write_text("\n".join(lines))

    graph = built.graph()
    assert graph.status("ingest_uci") == "input uci_log_24 changed"
    assert run(graph, caplog) == {
        "ingest_uci": "input uci_log_24 changed",
        "coarse_code": "input uci_readings_24 changed",
        "discretise": "input uci_coarse changed",
    }
    coarse = built.graph()
    from pipeline.io import artifacts

    assert artifacts.load(coarse.path("uci_coarse"))["SD_front"].iloc[0] == pytest.approx(0.150)
    assert run(built.graph(), caplog) == {}


def test_rewritten_log_with_same_readings_stops_at_ingest(built, caplog):
    """Content hashes, not timestamps: identical ingest outputs do not re-run what follows."""
    graph = built.graph()
    before = {a: graph.path(a).read_bytes() for a in cheap_outputs(graph)}
    log = built.logs / "sensor_readings_2.data"
    log.write_bytes(log.read_bytes().replace(b"\r\n", b"\n").replace(b"\n", b"\r\n") + b"\r\n")

    assert run(built.graph(), caplog) == {"ingest_uci": "input uci_log_2 changed"}
    assert {a: graph.path(a).read_bytes() for a in before} == before


@pytest.mark.parametrize(("artifact", "stage"), [("uci_cut_points", "discretise"),
                                                  ("uci_states_24", "discretise"),
                                                  ("uci_readings_2", "ingest_uci")])
def test_altered_output_reruns_its_stage(built, caplog, artifact, stage):
    path = built.path(artifact)
    original = path.read_bytes()
    path.write_bytes(original[: len(original) // 2])

    graph = built.graph()
    assert graph.status(stage) == f"output {artifact} altered"
    # Downstream stages see the same input content as before once it is rebuilt: only one runs.
    assert run(graph, caplog) == {stage: f"output {artifact} altered"}
    assert path.read_bytes() == original


@pytest.mark.parametrize(("artifact", "stage"), [("uci_states_4", "discretise"),
                                                  ("uci_coarse", "coarse_code"),
                                                  ("uci_ingest_report", "ingest_uci")])
def test_deleted_output_reruns_its_stage(built, caplog, artifact, stage):
    path = built.path(artifact)
    original = path.read_bytes()
    path.unlink()

    graph = built.graph()
    assert graph.status(stage) == f"output {artifact} missing"
    assert run(graph, caplog) == {stage: f"output {artifact} missing"}
    assert path.read_bytes() == original


def test_force_reruns_every_stage_with_identical_outputs(built, caplog):
    before = built.build_files()
    assert run(built.graph(), caplog, force=True) == {name: "forced" for name in CHEAP}
    assert built.build_files() == before


def test_changed_artifact_path_counts_as_params_change(built, caplog):
    built.edit("build/uci/cut_points.json", "build/uci/cuts.json")
    graph = built.graph()
    assert graph.status("discretise") == "params changed"
    assert run(graph, caplog) == {"discretise": "params changed"}
    assert (built.root / "build" / "uci" / "cuts.json").is_file()


# --- failures ----------------------------------------------------------------------------------


def test_failing_run_leaves_outputs_untouched_and_stage_stale(built, caplog):
    before = built.build_files()
    # max_bins = 1 passes the params check but the discretiser rejects it when the stage runs.
    built.edit("max_bins = 8", "max_bins = 1")
    graph = built.graph()
    with pytest.raises(ValueError, match="max_bins"):
        graph.run(["discretise"])
    assert built.build_files() == before
    assert built.leftovers() == []
    assert graph.status("discretise") == "params changed"  # it will run again

    built.edit("max_bins = 1", "max_bins = 8")
    assert run(built.graph(), caplog) == {}  # the old outputs still match the old state


def test_corrupt_log_fails_ingest_without_writing(built, caplog):
    before = built.build_files()
    log = built.logs / "sensor_readings_4.data"
    original = log.read_bytes()
    lines = original.split(b"\n")
    lines[99] = b"abc" + lines[99][lines[99].index(b","):]
    log.write_bytes(b"\n".join(lines))

    graph = built.graph()
    with pytest.raises(UciFormatError, match=r"sensor_readings_4\.data:100"):
        graph.run(["discretise"])
    assert built.build_files() == before
    assert built.leftovers() == []
    assert graph.status("ingest_uci") == "input uci_log_4 changed"

    log.write_bytes(original)
    assert run(built.graph(), caplog) == {}


def test_failure_on_first_run_creates_no_output(project):
    log = project.logs / "sensor_readings_2.data"
    log.write_bytes(log.read_bytes().replace(b"Move-Forward", b"Move-Sideways", 1))
    graph = project.graph()
    with pytest.raises(UciFormatError, match="Move-Sideways"):
        graph.run(["discretise"])
    assert project.build_files() == {}
    assert project.leftovers() == []
    assert graph.status("ingest_uci") == "never run"


def test_missing_input_log_is_reported(built):
    before = built.build_files()
    (built.logs / "sensor_readings_24.data").unlink()
    graph = built.graph()
    assert graph.status("ingest_uci") == "input uci_log_24 missing"
    with pytest.raises(FileNotFoundError, match="uci_log_24"):
        graph.run(["discretise"])
    assert built.build_files() == before


def test_save_stopping_half_way_clears_state(built, caplog):
    """An output that cannot be written: the earlier ones may be new, but the stage re-runs."""
    cut_points = built.path("uci_cut_points")
    cut_points.unlink()
    cut_points.mkdir()  # renaming the written temp file over a folder fails
    graph = built.graph()
    with pytest.raises(IsADirectoryError):
        graph.run(["discretise"])
    assert built.leftovers() == []
    assert graph.status("discretise") == "never run"
    assert graph.path("uci_states_24").is_file()

    cut_points.rmdir()
    assert run(built.graph(), caplog) == {"discretise": "never run"}
    assert cut_points.is_file()
    assert run(built.graph(), caplog) == {}


# --- wiring and order --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def real_graph() -> Graph:
    return Graph(PARAMS)


def test_real_graph_order(real_graph):
    order = real_graph.order
    # The first stage needs nothing another stage makes (ingest_uci, or a simulation stage).
    assert all(a in RAW_LOGS for a in real_graph.by_name[order[0]].inputs)
    assert order[-1] == "report"
    assert sorted(order) == sorted(ALL_STAGES)
    assert len(set(order)) == len(order)
    for name in order:
        for artifact in real_graph.by_name[name].inputs:
            if artifact in real_graph.producer:
                assert order.index(real_graph.producer[artifact]) < order.index(name)
            else:
                assert artifact in RAW_LOGS, artifact  # only raw logs are external


def test_real_params_paths_are_relative(real_graph):
    # The project can be moved, and Graph(params, root=...) relocates every artifact.
    assert all(not Path(p).is_absolute() for p in real_graph.paths.values())
    assert real_graph.path("uci_coarse") == REPO / "build" / "uci" / "coarse.parquet"


def test_upstream_orders_dependencies(real_graph):
    assert real_graph.upstream(["discretise"]) == CHEAP
    assert real_graph.upstream(["coarse_code"]) == ["ingest_uci", "coarse_code"]
    assert real_graph.upstream(["fit_knn"]) == ["ingest_uci", "coarse_code", "fit_knn"]
    assert real_graph.upstream(["validate", "ingest_uci"]) == ["ingest_uci", "coarse_code",
                                                               "validate"]
    assert real_graph.upstream(["report"]) == real_graph.order  # every stage feeds the report
    assert real_graph.upstream(["ingest_uci"]) == ["ingest_uci"]


def test_unknown_stage_gives_close_match(real_graph):
    with pytest.raises(KeyError, match="did you mean 'discretise'"):
        real_graph.upstream(["discretize"])
    with pytest.raises(KeyError, match="'fit_bayesnett'"):
        real_graph.run(["fit_bayesnett"])


def test_cycle_is_detected():
    """The order check itself, on two stages that feed each other."""
    graph = Graph(PARAMS)
    a = Stage("a", run=lambda i, p: {}, inputs=("x",), outputs=("y",), params_type=object)
    b = Stage("b", run=lambda i, p: {}, inputs=("y",), outputs=("x",), params_type=object)
    graph.stages = [a, b]
    graph.by_name = {"a": a, "b": b}
    graph.producer = {"y": "a", "x": "b"}
    with pytest.raises(ParamsError, match="cycle"):
        graph._topological_order()


def test_missing_artifact_entry_names_it(project):
    project.edit(f'uci_cut_points = "{project.root.as_posix()}/build/uci/cut_points.json"\n', "")
    with pytest.raises(ParamsError, match="discretise needs a path for 'uci_cut_points'"):
        Graph(project.params, root=project.root)


def test_unknown_artifact_entry_gets_hint(project):
    project.edit("[artifacts]\n", '[artifacts]\nuci_cut_point = "x.json"\n')
    with pytest.raises(ParamsError, match="did you mean 'uci_cut_points'"):
        Graph(project.params, root=project.root)


def test_two_artifacts_on_one_path_rejected(project):
    project.edit("build/uci/states_4.parquet", "build/uci/./states_24.parquet")
    with pytest.raises(ParamsError, match="'uci_states_24' and 'uci_states_4'"):
        Graph(project.params, root=project.root)


def test_artifacts_must_be_paths(project):
    project.edit("[artifacts]\n", "[artifacts]\nuci_log_24 = 24\n")
    project.edit(f'uci_log_24 = "{project.logs.as_posix()}/sensor_readings_24.data"\n', "")
    with pytest.raises(ParamsError, match=r"uci_log_24: expected a path"):
        Graph(project.params, root=project.root)
