"""The command line, run as a subprocess from the repository root, on the real logs."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LOGS = ROOT / "logs" / "uci"
BAD_LINE = 1234


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "pipeline", *map(str, args)],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )


def corrupted_copy(source: Path, target: Path, line: int = BAD_LINE) -> Path:
    """``source`` with the reading in field 2 of ``line`` (1-based) made negative."""
    raw = source.read_bytes()
    eol = b"\r\n" if b"\r\n" in raw else b"\n"
    lines = raw.split(eol)
    fields = lines[line - 1].split(b",")
    fields[1] = b"-" + fields[1]
    lines[line - 1] = b",".join(fields)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_bytes(eol.join(lines))
    return target


def test_help_lists_the_commands():
    result = cli("--help")
    assert result.returncode == 0, result.stderr
    for command in ("run", "list", "check", "baseline", "uci-coarse-code"):
        assert re.search(rf"^\s+{command}\b", result.stdout, re.MULTILINE), command
    assert "exit codes" in result.stdout


def test_unknown_command_is_a_usage_error():
    result = cli("frobnicate")
    assert result.returncode == 2
    assert "invalid choice: 'frobnicate'" in result.stderr


# --- uci-coarse-code ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "n, flags",
    [(4, ["--sensors", "4", "--crlf", "--no-final-newline"]),
     (2, ["--sensors", "2", "--no-final-newline"])],
)
def test_coarse_code_reproduces_the_published_file(tmp_path, n, flags):
    out = tmp_path / f"coarse_{n}.data"
    result = cli("uci-coarse-code", "logs/uci/sensor_readings_24.data", *flags, "-o", out)
    assert result.returncode == 0, result.stderr
    assert out.read_bytes() == (LOGS / f"sensor_readings_{n}.data").read_bytes()
    assert f"wrote 5456 rows of {n} simplified distances" in result.stderr


def test_coarse_code_on_a_corrupted_log_fails_and_writes_nothing(tmp_path):
    bad = corrupted_copy(LOGS / "sensor_readings_24.data", tmp_path / "bad_24.data")
    out = tmp_path / "out" / "coarse.data"
    result = cli("uci-coarse-code", bad, "--sensors", "4", "-o", out)
    assert result.returncode == 4
    assert f"{bad}:{BAD_LINE}: field 2 is a negative distance" in result.stderr
    assert "Traceback" not in result.stderr
    assert not out.exists() and not out.parent.exists()


def test_coarse_code_on_a_directory_fails_without_a_traceback(tmp_path):
    out = tmp_path / "coarse.data"
    result = cli("uci-coarse-code", tmp_path, "-o", out)
    assert result.returncode == 1
    assert str(tmp_path) in result.stderr and "Traceback" not in result.stderr
    assert not out.exists()


# --- params -------------------------------------------------------------------------------------


def test_misspelt_params_key_is_bad_input_with_a_hint(tmp_path):
    text = (ROOT / "params.toml").read_text()
    assert "skip_bad_rows = false" in text
    bad = tmp_path / "BAD.toml"
    bad.write_text(text.replace("skip_bad_rows = false", "skip_bad_row = true"))
    result = cli("--params", bad, "list")
    assert result.returncode == 4
    assert f"{bad} [ingest_uci]: unknown key 'skip_bad_row'" in result.stderr
    assert "did you mean 'skip_bad_rows'" in result.stderr
    assert result.stdout == ""


# --- baseline and check -------------------------------------------------------------------------


def metrics_doc(accuracy: float) -> dict:
    return {"uci": {"24": {"knn": {"blocked_10fold": {"accuracy": accuracy, "n_test": 5456,
                                                      "seconds": 1.5}},
                           "majority": {"blocked_10fold": {"accuracy": 0.404,
                                                           "n_test": 5456}}}}}


def baseline_doc(accuracy: float, floor: float = 0.005) -> dict:
    return {"tolerance_floor": floor, "rows": [
        {"group": "24", "model": "knn", "key": "blocked_10fold", "value": accuracy, "n": 5456},
        {"group": "24", "model": "majority", "key": "blocked_10fold", "value": 0.404,
         "n": 5456}]}


def write_json(path: Path, doc: dict) -> Path:
    path.write_text(json.dumps(doc))
    return path


def test_baseline_without_update_is_a_usage_error_and_writes_nothing(tmp_path):
    metrics = write_json(tmp_path / "metrics.json", metrics_doc(0.9))
    baseline = tmp_path / "baseline.json"
    result = cli("baseline", "--metrics", metrics, "--baseline", baseline)
    assert result.returncode == 2
    assert "--update" in result.stdout
    assert not baseline.exists()

    old = write_json(baseline, baseline_doc(0.8))
    before = old.read_bytes()
    assert cli("baseline", "--metrics", metrics, "--baseline", baseline).returncode == 2
    assert baseline.read_bytes() == before
    # a usage error before anything else, even with no metrics yet
    missing = tmp_path / "no_metrics.json"
    assert cli("baseline", "--metrics", missing, "--baseline", baseline).returncode == 2
    assert baseline.read_bytes() == before


def test_baseline_with_update_writes_the_numbers(tmp_path):
    metrics = write_json(tmp_path / "metrics.json", metrics_doc(0.91234567))
    baseline = tmp_path / "baseline.json"
    result = cli("baseline", "--update", "--skip-closed-loop", "--metrics", metrics,
                 "--baseline", baseline)
    assert result.returncode == 0, result.stderr
    expected = baseline_doc(0.912346)
    assert json.loads(baseline.read_text()) == expected


@pytest.mark.parametrize(
    "current, code, status",
    [(0.87, 3, "DROP"), (0.895, 0, None), (0.93, 3, "ROSE")],
    ids=["drop", "within-tolerance", "rise"],
)
def test_check_gates_both_ways(tmp_path, current, code, status):
    metrics = write_json(tmp_path / "metrics.json", metrics_doc(current))
    baseline = write_json(tmp_path / "baseline.json", baseline_doc(0.9))
    result = cli("check", "--metrics", metrics, "--baseline", baseline)
    knn_rows = [line for line in result.stdout.splitlines() if "/knn/" in line]
    if status is None:
        assert result.returncode == 0, result.stdout + result.stderr
        assert knn_rows == []  # unchanged rows are not printed without --all
    else:
        assert result.returncode == code, result.stdout + result.stderr
        assert len(knn_rows) == 1 and knn_rows[0].rstrip().endswith(status)
    assert "2 numbers compared" in result.stdout


def test_check_without_a_baseline_fails(tmp_path):
    metrics = write_json(tmp_path / "metrics.json", metrics_doc(0.9))
    result = cli("check", "--metrics", metrics, "--baseline", tmp_path / "none.json")
    assert result.returncode == 1
    assert "no baseline" in result.stderr


# --- a stage run on a corrupted log -------------------------------------------------------------


def test_ingest_stage_fails_cleanly_on_a_corrupted_log(tmp_path):
    from pipeline.graph import ROOT as GRAPH_ROOT
    from pipeline.graph import Graph
    from stages.ingest_uci import STAGE

    # Every artifact path made absolute under tmp_path (the graph joins ROOT / path, and
    # joining an absolute path gives that path).
    work = tmp_path / "work"
    assert GRAPH_ROOT / str(work / "x") == work / "x"
    lines = []
    in_artifacts = False
    for line in (ROOT / "params.toml").read_text().splitlines():
        if line.startswith("["):
            in_artifacts = line.strip() == "[artifacts]"
        match = re.fullmatch(r'(\w+) = "([^"]+)"', line)
        if in_artifacts and match:
            line = f"{match[1]} = {json.dumps(str(work / match[2]))}"
        lines.append(line)
    params = tmp_path / "params.toml"
    params.write_text("\n".join(lines) + "\n")

    graph = Graph(params)
    assert all(graph.path(name).is_relative_to(work) for name in graph.paths)
    for n in (24, 4):
        target = graph.path(f"uci_log_{n}")
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(LOGS / f"sensor_readings_{n}.data", target)
    # The last of the three logs read: the two good ones must not be written either.
    bad = corrupted_copy(LOGS / "sensor_readings_2.data", graph.path("uci_log_2"))
    outputs = [graph.path(name) for name in STAGE.outputs]

    result = cli("--params", params, "run", "ingest_uci")

    assert result.returncode == 4, result.stderr
    assert f"{bad}:{BAD_LINE}: field 2 is a negative distance" in result.stderr
    assert "Traceback" not in result.stderr
    assert [p for p in outputs if p.exists()] == []
    assert not (work / "build").exists()
