"""The log commands: import, ingest and inspect, run as a user would."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from pipeline.io.mcap_reader import read_scan_table

ROOT = Path(__file__).resolve().parents[1]
STATIONARY = ROOT / "logs" / "mcap" / "leg_tracker_demo_stationary.mcap"


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pipeline", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)


def test_inspect_json_reports_what_a_user_checks_first():
    done = cli("inspect", str(STATIONARY), "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["channels"]["/scan"]["count"] == 1265
    assert summary["scan"]["n_beams"] == 512
    assert abs(summary["invalid_readings"]["frac_pos_inf"] - 0.658) < 0.001
    assert summary["pairing"]["n_unpaired"] == 1265  # a stationary robot: no commands logged
    scan_states = summary["danger_states"]["scan"]
    assert scan_states["avoidance_needed"].startswith("66 ")
    assert scan_states["dangerous"].startswith("0 ")


def test_import_then_ingest_a_carmen_log(tmp_path):
    mcap = tmp_path / "aces.mcap"
    done = cli("import", str(ROOT / "logs" / "carmen" / "aces.clf.bz2"), "-o", str(mcap))
    assert done.returncode == 0, done.stderr
    table = tmp_path / "aces.parquet"
    done = cli("ingest", str(mcap), "-o", str(table))
    assert done.returncode == 0, done.stderr
    assert str(table) in done.stderr  # says what it wrote where
    scalars, ranges = read_scan_table(table)
    assert ranges.shape == (7374, 180)
    assert (scalars["cmd_source"] == "odom").mean() > 0.95  # velocities from the poses
    assert np.nanmax(np.abs(scalars["v"])) < 2.0


def test_a_text_file_named_mcap_is_bad_input_and_writes_nothing(tmp_path):
    fake = tmp_path / "notes.mcap"
    fake.write_text("this is not a log\n")
    out = tmp_path / "out.parquet"
    done = cli("ingest", str(fake), "-o", str(out))
    assert done.returncode == 4
    assert "notes.mcap" in done.stderr and "not an MCAP" in done.stderr
    assert not out.exists()


def test_import_rejects_an_unknown_kind(tmp_path):
    src = tmp_path / "log.txt"
    src.write_text("x")
    done = cli("import", str(src), "-o", str(tmp_path / "x.mcap"))
    assert done.returncode == 1
    assert "unknown log type" in done.stderr and "log.txt" in done.stderr
