"""Precise re-runs, a fast no-op and one run at a time.

A stage's code is exactly the project files it imports (transitively, imports inside functions
included) and the data files they declare; deciding that nothing needs to run imports no heavy
library; a second run started while one holds the build lock stops with the holder named.
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from pipeline import build_lock as lock_module
from pipeline.build_lock import BuildLockedError, build_lock
from pipeline.code_deps import CodeIndex
from pipeline.file_cache import FileCache
from pipeline.graph import LOCK_FILE, STATE_DIR, Graph
from pipeline.params import ParamsError
from tests.test_graph import CHEAP, PARAMS, Project, run

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("pandas", "pyarrow", "sklearn", "pgmpy", "numba", "rerun", "matplotlib", "dask",
         "scipy", "mcap", "rosbags", "joblib")


@pytest.fixture(scope="module")
def real_graph() -> Graph:
    return Graph(PARAMS)


# --- which stages a code change re-runs ------------------------------------------------------


def stages_using(graph: Graph, file: str) -> set[str]:
    return {name for name in graph.order if file in graph.code_files(name)}


def test_a_module_only_the_report_imports_reruns_the_report_alone(real_graph):
    assert stages_using(real_graph, "pipeline/viz/report.py") == {"report"}
    assert stages_using(real_graph, "stages/report.py") == {"report"}


def test_simulator_changes_rerun_the_replays_not_validation(real_graph):
    users = stages_using(real_graph, "pipeline/sim/world.py")
    assert {"replay_closed_loop", "replay_open_loop", "simulate_demos"} <= users
    assert not users & {"validate", "fit_bayesnet", "ingest_uci", "fit_danger", "report"}
    # The scenario files are data the simulator declares: they count as its code.
    assert stages_using(real_graph, "pipeline/sim/scenarios/uci_room.toml") == users


def test_a_stage_module_imported_by_another_reruns_both(real_graph):
    assert stages_using(real_graph, "stages/replay_closed_loop.py") >= {
        "replay_closed_loop", "replay_open_loop"}


def test_every_stage_hashes_its_own_module_and_the_packages_on_the_way(real_graph):
    for name in real_graph.order:
        files = real_graph.code_files(name)
        assert f"stages/{Path(real_graph.by_name[name].module).name}" in files
        assert "pipeline/__init__.py" in files and "stages/__init__.py" in files
        assert "pipeline/graph.py" not in files  # the runner is not the stage's code


def write(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))


def test_import_graph_sees_lazy_relative_and_submodule_imports(tmp_path):
    write(tmp_path, {
        "pipeline/__init__.py": "",
        "pipeline/io/__init__.py": "",
        "pipeline/io/lazy.py": "X = 1\n",
        "pipeline/io/rel.py": "from . import sibling\n",
        "pipeline/io/sibling.py": "import os\n",
        "pipeline/sim/__init__.py": "from pipeline.sim.world import W\n",
        "pipeline/sim/world.py": 'W = 1\nDATA_FILES = ("maps/*.toml",)\n',
        "pipeline/sim/maps/a.toml": "",
        "pipeline/viz/__init__.py": "",
        "pipeline/viz/figures.py": "",
        "pipeline/unused.py": "",
        "stages/__init__.py": "",
        "stages/s.py": """\
            import numpy as np
            from pipeline.io import rel
            from pipeline.viz import figures
            from pipeline.sim import W

            def run():
                from pipeline.io.lazy import X
                return X

            if __name__ == "__main__":  # the command line, not the stage's code
                from pipeline.unused import main
            """,
    })
    index = CodeIndex(tmp_path)
    found = {p.relative_to(tmp_path).as_posix() for p in index.closure(tmp_path / "stages/s.py")}
    assert found == {
        "stages/__init__.py", "stages/s.py", "pipeline/__init__.py", "pipeline/io/__init__.py",
        "pipeline/io/rel.py", "pipeline/io/sibling.py", "pipeline/io/lazy.py",
        "pipeline/viz/__init__.py", "pipeline/viz/figures.py", "pipeline/sim/__init__.py",
        "pipeline/sim/world.py", "pipeline/sim/maps/a.toml"}
    # A scenario file added later is picked up by the pattern, not by an edit of world.py.
    (tmp_path / "pipeline/sim/maps/b.toml").write_text("")
    again = CodeIndex(tmp_path).closure(tmp_path / "stages/s.py")
    assert tmp_path / "pipeline/sim/maps/b.toml" in again


def test_data_files_must_be_literal(tmp_path):
    write(tmp_path, {"pipeline/__init__.py": "", "stages/__init__.py": "",
                     "stages/s.py": "DATA_FILES = tuple(['*.toml'])\n"})
    with pytest.raises(ValueError, match="DATA_FILES must be a literal"):
        CodeIndex(tmp_path).closure(tmp_path / "stages/s.py")


def test_status_names_the_code_file_that_changed(project, caplog):
    assert list(run(project.graph(), caplog)) == CHEAP
    state_path = project.root / STATE_DIR / "coarse_code.json"
    state = json.loads(state_path.read_text())
    assert "pipeline/features/coarse_coding.py" in state["code"]
    state["code"]["pipeline/features/coarse_coding.py"] = "0" * 64  # as if edited since
    state_path.write_text(json.dumps(state))
    graph = project.graph()
    assert graph.status("coarse_code") == "code changed: pipeline/features/coarse_coding.py"
    assert graph.code_changes("coarse_code") == ["pipeline/features/coarse_coding.py"]
    assert graph.status("ingest_uci") == "up to date"
    # Re-running it gives the same outputs, so what follows is not re-run.
    assert run(graph, caplog) == {"coarse_code": "code changed: pipeline/features/coarse_coding.py"}


@pytest.fixture
def project(tmp_path: Path) -> Project:
    return Project(tmp_path)


# --- the no-op ---------------------------------------------------------------------------------


def test_deciding_nothing_to_do_imports_no_heavy_library(project, caplog):
    graph = project.graph()
    assert list(run(graph, caplog)) == CHEAP
    # The other stages as if run too: their state records their parameters and code.
    for name in graph.order:
        if name not in CHEAP:
            state = {**graph.fingerprint(name), "outputs": {}}
            (project.root / STATE_DIR / f"{name}.json").write_text(json.dumps(state))
    script = textwrap.dedent(f"""
        import json, sys
        from pipeline.graph import Graph
        graph = Graph({str(project.params)!r}, root={str(project.root)!r})
        statuses = {{n: graph.status(n) for n in {CHEAP!r}}}
        print(json.dumps([statuses, sorted(m for m in {HEAVY!r} if m in sys.modules)]))
    """)
    out = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True,
                         text=True, check=True).stdout
    statuses, heavy = json.loads(out)
    assert statuses == dict.fromkeys(CHEAP, "up to date")
    assert heavy == []


def test_unchanged_files_are_not_read_again(tmp_path, monkeypatch):
    data = tmp_path / "data.bin"
    data.write_bytes(b"x" * 1000)
    old = os.stat(data).st_mtime_ns - 10**10  # written 10 s ago: its time stamp can be trusted
    os.utime(data, ns=(old, old))
    cache = FileCache(tmp_path / "cache.json")
    first = cache.hash(data)
    cache.save()
    reads = []
    monkeypatch.setattr("pipeline.io.artifacts.file_hash", lambda p: reads.append(p) or "new")
    again = FileCache(tmp_path / "cache.json")
    assert again.hash(data) == first and reads == []
    data.write_bytes(b"y" * 1000)  # same size, new time stamp: hashed again
    assert again.hash(data) == "new" and reads == [data]


def test_a_freshly_written_file_is_not_remembered(tmp_path):
    data = tmp_path / "data.bin"
    data.write_bytes(b"x")
    cache = FileCache(tmp_path / "cache.json")
    cache.hash(data)
    cache.save()
    assert not (tmp_path / "cache.json").exists()  # nothing trustworthy to remember yet


def test_nothing_to_do_is_said(built_project, caplog):
    with caplog.at_level(logging.INFO, logger="pipeline"):
        assert built_project.graph().run(["discretise"]) == 0
    assert "nothing to do: every stage is up to date" in caplog.text


@pytest.fixture
def built_project(project, caplog) -> Project:
    assert list(run(project.graph(), caplog)) == CHEAP
    return project


# --- one run at a time -------------------------------------------------------------------------


def dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_a_second_run_stops_naming_the_holder(tmp_path):
    lock = tmp_path / "build" / ".lock"
    with build_lock(lock, command="run all"):
        holder = json.loads(lock.read_text())
        assert holder["pid"] == os.getpid()
        with (pytest.raises(BuildLockedError, match=rf"pid {os.getpid()} .*started .*run all"),
              build_lock(lock)):
            pass
    assert not lock.exists()  # released


def test_a_stale_lock_of_a_dead_process_is_cleared(tmp_path):
    lock = tmp_path / ".lock"
    lock.write_text(json.dumps({"pid": dead_pid(), "host": lock_module.socket.gethostname(),
                                "started": "yesterday"}))
    with build_lock(lock):
        assert json.loads(lock.read_text())["pid"] == os.getpid()
    assert not lock.exists()


def test_graph_run_holds_the_lock(built_project, caplog):
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        lock = built_project.root / LOCK_FILE
        lock.write_text(json.dumps({"pid": sleeper.pid, "host": lock_module.socket.gethostname(),
                                    "started": "now", "command": "run all"}))
        with pytest.raises(BuildLockedError, match=f"pid {sleeper.pid}"):
            built_project.graph().run(["discretise"], force=True)
        result = subprocess.run(
            [sys.executable, "-m", "pipeline", "--params", str(built_project.params), "run",
             "discretise", "--force"], cwd=REPO, capture_output=True, text=True, timeout=120)
        assert result.returncode == 1, result.stderr
        assert f"another run holds the build lock: pid {sleeper.pid}" in result.stderr
        assert "Traceback" not in result.stderr
    finally:
        sleeper.kill()
        sleeper.wait()
    assert built_project.graph().run(["discretise"], force=True) == len(CHEAP)


# --- independent stages side by side -----------------------------------------------------------


def test_parallel_run_gives_the_sequential_outputs(tmp_path, caplog):
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
    sequential, parallel = Project(tmp_path / "a"), Project(tmp_path / "b")
    assert sequential.graph().run(["discretise", "fit_knn"]) == 4
    with caplog.at_level(logging.INFO, logger="pipeline"):
        assert parallel.graph().run(["discretise", "fit_knn"], jobs=2) == 4
    assert "discretise: running (never run)" in caplog.text
    names = [a for s in (*CHEAP, "fit_knn") for a in parallel.graph().by_name[s].outputs]
    for artifact in names:
        a, b = sequential.path(artifact), parallel.path(artifact)
        if a.is_dir():
            assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in b.iterdir())
        else:
            assert a.read_bytes() == b.read_bytes(), artifact
    assert parallel.graph().run(["discretise", "fit_knn"], jobs=2) == 0


def test_remaining_path_is_the_longest_chain_of_work_behind_a_stage():
    from pipeline.scheduler import remaining_paths

    # a -> b -> d, a -> c -> d, e alone
    upstream = {"a": set(), "b": {"a"}, "c": {"a"}, "d": {"b", "c"}, "e": set()}
    seconds = {"a": 1.0, "b": 10.0, "c": 2.0, "d": 3.0, "e": 12.0}
    assert remaining_paths(upstream, list(upstream), seconds) == {
        "a": 14.0, "b": 13.0, "c": 5.0, "d": 3.0, "e": 12.0}


def started_order(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.args[0] for r in caplog.records if r.msg == "%s: running (%s)"]


def test_parallel_run_starts_the_longest_remaining_path_first(project, caplog):
    """After coarse_code, discretise (first in run order) and fit_knn are both ready: a worker
    takes the one with more work behind it, then the last run times take over."""
    targets = ["discretise", "fit_knn"]
    with caplog.at_level(logging.INFO, logger="pipeline"):
        project.graph().run(targets, jobs=2)
    assert started_order(caplog) == ["ingest_uci", "coarse_code", "discretise", "fit_knn"]
    project.edit("seconds = { ", "seconds = { fit_knn = 50, ")
    graph = project.graph()
    recorded = json.loads((project.root / STATE_DIR / "seconds.json").read_text())
    assert set(recorded) == {"ingest_uci", "coarse_code", "discretise", "fit_knn"}
    assert graph.expected_seconds("fit_knn") == recorded["fit_knn"]  # the last run counts
    (project.root / STATE_DIR / "seconds.json").unlink()
    assert graph.expected_seconds("fit_knn") == 50.0
    assert graph.expected_seconds("discretise") == 1.0  # not listed
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="pipeline"):
        assert graph.run(targets, force=True, jobs=1) == 4
    assert started_order(caplog) == ["ingest_uci", "coarse_code", "discretise", "fit_knn"]
    (project.root / STATE_DIR / "seconds.json").unlink()
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="pipeline"):
        assert project.graph().run(targets, force=True, jobs=2) == 4
    assert started_order(caplog) == ["ingest_uci", "coarse_code", "fit_knn", "discretise"]


def test_a_stage_gets_the_free_workers_it_starts_on():
    from pipeline.scheduler import stage_budget

    assert [stage_budget(2, 1), stage_budget(2, 2), stage_budget(1, 1)] == [2, 1, 1]
    assert [stage_budget(4, 1), stage_budget(4, 2), stage_budget(4, 3), stage_budget(3, 0)] == \
        [4, 2, 1, 3]


def test_parallel_run_hands_out_worker_budgets_and_records_cpu(project, caplog):
    """Alone, a stage may use both workers; started beside another, one each: two cores never
    carry the runner's two stages and their pools of two. The CPU time of each stage (its own
    processes included) is recorded beside its wall time."""
    from pipeline.parallel import ENV_WORKERS

    with caplog.at_level(logging.INFO, logger="pipeline"):
        project.graph().run(["discretise", "fit_knn"], jobs=2)
    budgets = {r.args[0]: r.args[1] for r in caplog.records if r.msg == "%s: worker budget %d"}
    assert budgets == {"ingest_uci": 2, "coarse_code": 2, "discretise": 1, "fit_knn": 1}
    assert ENV_WORKERS not in os.environ  # set in the runner's workers only
    cpu = json.loads((project.root / STATE_DIR / "cpu_seconds.json").read_text())
    assert set(cpu) == set(budgets) and all(v >= 0 for v in cpu.values())
    assert cpu["ingest_uci"] > 0


def test_scheduler_seconds_must_name_stages(project):
    project.edit("seconds = { ", "seconds = { fit_kn = 50, ")
    with pytest.raises(ParamsError, match=r"\[scheduler\]\.seconds: unknown key 'fit_kn'.*fit_knn"):
        project.graph()


def test_parallel_run_raises_the_stage_error_and_writes_nothing(project):
    from pipeline.io.uci import UciFormatError

    log = project.logs / "sensor_readings_2.data"
    log.write_bytes(log.read_bytes().replace(b"Move-Forward", b"Move-Sideways", 1))
    with pytest.raises(UciFormatError, match="Move-Sideways"):
        project.graph().run(["discretise"], jobs=2)
    assert project.build_files() == {}
    assert project.leftovers() == []


def test_parallel_run_of_joblib_stages_finishes(tmp_path):
    """import_logs converts the logs with joblib (loky) workers: left idle inside a run's
    worker process, they once kept the run from ever returning."""
    text = PARAMS.read_text()
    for old, new in (('"logs/', f'"{REPO.as_posix()}/logs/'),
                     ('"build/', f'"{tmp_path.as_posix()}/build/'),
                     ('"reports/', f'"{tmp_path.as_posix()}/reports/')):
        text = text.replace(old, new)
    params = tmp_path / "params.toml"
    params.write_text(text)
    result = subprocess.run(
        [sys.executable, "-m", "pipeline", "--params", str(params), "run", "import_logs",
         "coarse_code", "--jobs", "2"], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "import_logs: done" in result.stderr and "coarse_code: done" in result.stderr
