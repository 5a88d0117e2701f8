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


# --- CARMEN line kinds, empty imports, unreadable bags (issue 13) --------------------------------

def robotlaser_log(path: Path, n: int = 8) -> Path:
    """ROBOTLASER1 lines (CARMEN's format) from the first Intel FLASER records, laser 0.1 m
    ahead of the robot: a log like Freiburg's, which has no FLASER or ODOM line."""
    from itertools import islice

    from pipeline.io.carmen import LaserRecord, iter_carmen

    lines = ["# CARMEN Logfile", "PARAM robot_frontlaser_offset 0.1 nohost 0"]
    records = (r for r in iter_carmen(ROOT / "logs/carmen/intel.clf.bz2")
               if isinstance(r, LaserRecord))
    for r in islice(records, n):
        c, s = np.cos(r.odom_theta), np.sin(r.odom_theta)
        ranges = " ".join(f"{v:.3f}" for v in r.ranges)
        lines.append(f"ROBOTLASER1 0 -1.570796 3.141593 0.017453 81.830000 0.010000 0 "
                     f"{len(r.ranges)} {ranges} 0 {r.odom_x + 0.1 * c:f} {r.odom_y + 0.1 * s:f} "
                     f"{r.odom_theta:f} {r.odom_x:f} {r.odom_y:f} {r.odom_theta:f} 0.3 0.0 0.3 "
                     f"0.2 0.0 {r.ts:.6f} nohost {r.logger_ts:.6f}")
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_robotlaser1_log_imports_ingests_and_says_what_it_skipped(tmp_path):
    src = robotlaser_log(tmp_path / "clinic.clf")
    mcap = tmp_path / "clinic.mcap"
    done = cli("import", str(src), "-o", str(mcap))
    assert done.returncode == 0, done.stderr
    assert "/scan: 8, /odom: 8, /tf_static: 1" in done.stderr
    assert "skipped 1 PARAM lines: configuration parameter, not a measurement" in done.stderr
    assert "skipped 1 # lines: comment" in done.stderr
    table = tmp_path / "clinic.parquet"
    done = cli("ingest", str(mcap), "-o", str(table))
    assert done.returncode == 0, done.stderr
    scalars, ranges = read_scan_table(table)
    assert ranges.shape == (8, 180) and (scalars["cmd_source"] == "odom").all()
    assert np.allclose(scalars["laser_x"], 0.1, atol=1e-5) and (scalars["laser_yaw"] == 0).all()


def carmen_without_scans(path: Path) -> Path:
    lines = ["PARAM robot_use_laser on nohost 0", "ODOM 0 0 0 0 0 0 99.0 nohost 0"]
    lines += [f"LASER3 3 1.0 2.0 3.0 {100 + i}.0 nohost {i}.0" for i in range(5)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_an_import_that_would_lose_every_scan_is_bad_input_and_writes_nothing(tmp_path):
    src = carmen_without_scans(tmp_path / "old.clf")
    out = tmp_path / "old.mcap"
    done = cli("import", str(src), "-o", str(out))
    assert done.returncode == 4, done.stderr
    assert f"{src}: no laser scans imported: 5 LASER3 lines skipped" in done.stderr
    assert "0 FLASER, 0 ROBOTLASER1, 0 RAWLASER1, 0 RLASER, 1 ODOM lines read" in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.clf"]


def test_inspect_reports_the_same_facts_exits_0_and_writes_nothing(tmp_path):
    src = carmen_without_scans(tmp_path / "old.clf")
    done = cli("inspect", str(src), "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    facts = summary["import"]
    assert facts["problem"].startswith(f"{src}: no laser scans imported: 5 LASER3 lines")
    assert facts["lines"] == {"PARAM": 1, "ODOM": 1, "LASER3": 5}
    assert facts["skipped"]["LASER3"] == {"count": 5, "reason": "sensor data this importer "
                                                                "does not convert"}
    assert summary["channels"]["/odom"]["count"] == 1 and summary["danger_states"] == "no scans"
    done = cli("inspect", str(src))
    assert done.returncode == 0 and "LASER3:" in done.stdout and "problem:" in done.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.clf"]


def test_an_old_bag_format_is_bad_input_for_import_and_inspect(tmp_path):
    old = tmp_path / "old.bag"
    old.write_bytes(b"#ROSRECORD V1.2\n" + bytes(100))
    for args in (("import", str(old), "-o", str(tmp_path / "old.mcap")),
                 ("inspect", str(old), "--json")):
        done = cli(*args)
        assert done.returncode == 4, done.stderr
        assert f"{old}: a ROS 1 bag in the '#ROSRECORD V1.2' format" in done.stderr
        assert "V2.0" in done.stderr and "rosbag fix" in done.stderr and done.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.bag"]


def test_ingest_of_a_log_without_scans_is_bad_input(tmp_path):
    from pipeline.io.mcap_writer import RosMcapWriter

    log = tmp_path / "odd.mcap"
    with RosMcapWriter(log) as writer:  # ranges that do not fit their angles: every scan skipped
        for i in range(3):
            writer.write_scan("/scan", 10**9 + i, stamp_ns=10**9 + i, frame_id="laser",
                              angle_min=-1.0, angle_max=1.0, angle_increment=0.5,
                              time_increment=0.0, scan_time=0.0, range_min=0.0, range_max=5.0,
                              ranges=[1.0, 2.0])
    out = tmp_path / "odd.parquet"
    done = cli("ingest", str(log), "-o", str(out))
    assert done.returncode == 4
    assert f"{log}: no scans to ingest: topic /scan has 3 messages, all 3 skipped" in done.stderr
    assert not out.exists()
