"""The CARMEN line kinds beyond FLASER/ODOM, built from Intel FLASER records in CARMEN's own
formats (``carmen_logwrite_write_*`` in writelog.c), converted, and decoded generically."""

from __future__ import annotations

import bz2
import gzip
import math
from itertools import islice
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from pipeline.io.carmen import convert_carmen, iter_carmen
from pipeline.io.carmen_lines import CarmenFormatError, LaserRecord
from pipeline.io.convert import import_log, log_kind
from pipeline.io.errors import EmptyImportError
from pipeline.io.mcap_reader import ingest_scans, read_scan_table

ROOT = Path(__file__).resolve().parents[2]
INTEL = ROOT / "logs/carmen/intel.clf.bz2"
N = 12
#: A mounting as on a Pioneer with a SICK in front: 0.12 m ahead, 0.03 m left, turned 0.05 rad.
MOUNT = (0.12, 0.03, 0.05)


@pytest.fixture(scope="module")
def intel() -> list[LaserRecord]:
    """The first FLASER records of the Intel log: real ranges (81.83 = no return) and poses."""
    return list(islice((r for r in iter_carmen(INTEL) if isinstance(r, LaserRecord)), N))


def mounted(rec: LaserRecord, mount: tuple[float, float, float] = MOUNT
            ) -> tuple[float, float, float]:
    """The laser's pose in the world for the robot pose of ``rec`` and a mounting."""
    c, s = math.cos(rec.odom_theta), math.sin(rec.odom_theta)
    return (rec.odom_x + c * mount[0] - s * mount[1], rec.odom_y + s * mount[0] + c * mount[1],
            rec.odom_theta + mount[2])


def config(n: int, max_range: float = 81.83) -> str:
    # laser_type start_angle field_of_view angular_resolution maximum_range accuracy mode
    return f"0 {-math.pi / 2:f} {math.pi:f} {math.pi / (n - 1):f} {max_range:f} 0.010000 0"


def ranges_text(rec: LaserRecord, remissions: bool = True) -> str:
    text = f"{len(rec.ranges)} " + " ".join(f"{r:.3f}" for r in rec.ranges)
    if not remissions:
        return text + " 0"
    return text + f" {len(rec.ranges)} " + " ".join(f"{0.5 + i / 1000:f}"
                                                     for i in range(len(rec.ranges)))


def tail(rec: LaserRecord, dt: float = 0.0) -> str:
    return f"{rec.ts + dt:.6f} nohost {rec.logger_ts + dt:.6f}"


def robotlaser(rec: LaserRecord, k: int = 1, mount=MOUNT) -> str:
    lx, ly, lt = mounted(rec, mount)
    return (f"ROBOTLASER{k} {config(len(rec.ranges))} {ranges_text(rec)} {lx:f} {ly:f} {lt:f} "
            f"{rec.odom_x:f} {rec.odom_y:f} {rec.odom_theta:f} 0.250000 -0.100000 0.300000 "
            f"0.200000 0.000000 {tail(rec)}")


def rawlaser(rec: LaserRecord, k: int) -> str:
    return f"RAWLASER{k} {config(len(rec.ranges))} {ranges_text(rec, k != 2)} {tail(rec, k / 100)}"


def old_laser(rec: LaserRecord, kind: str, mount=(0.0, 0.0, 0.0)) -> str:
    lx, ly, lt = mounted(rec, mount)
    r = " ".join(f"{v:.2f}" for v in rec.ranges)
    return (f"{kind} {len(rec.ranges)} {r} {lx:f} {ly:f} {lt:f} {rec.odom_x:f} {rec.odom_y:f} "
            f"{rec.odom_theta:f} {tail(rec, 0.001)}")


def write(path: Path, lines: list[str]) -> Path:
    text = "\n".join(["# CARMEN Logfile", "PARAM robot_frontlaser_offset 0.12 nohost 0",
                      *lines]) + "\n"
    opener = {".bz2": bz2.open, ".gz": gzip.open}.get(path.suffix)
    if opener:
        with opener(path, "wt") as f:
            f.write(text)
    else:
        path.write_text(text)
    return path


def decoded(path: Path) -> dict[str, list[tuple[int, object]]]:
    out: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, msg in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append((message.log_time, msg))
    return out


def stamp(msg) -> int:
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


def yaw(q) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def test_robotlaser1_round_trip(tmp_path: Path, intel: list[LaserRecord]) -> None:
    """A log of ROBOTLASER1 lines only (as Freiburg's): scans, mounting, odometry, velocities."""
    src = write(tmp_path / "fr.clf", [robotlaser(r) for r in intel])
    report = import_log(src, tmp_path / "fr.mcap", progress=False)
    assert report["lines"] == {"#": 1, "PARAM": 1, "ROBOTLASER1": N}
    assert report["topics"] == {"/scan": {"type": "sensor_msgs/msg/LaserScan", "count": N},
                                "/odom": {"type": "nav_msgs/msg/Odometry", "count": N},
                                "/tf_static": {"type": "tf2_msgs/msg/TFMessage", "count": 1}}
    assert report["odometry_from"] == "ROBOTLASER1" and report["velocity_source"] == "logged"
    assert report["problem"] is None
    out = decoded(tmp_path / "fr.mcap")
    for (t, m), rec in zip(out["/scan"], intel, strict=True):
        n = len(rec.ranges)
        assert t == stamp(m) == rec.ts_ns and m.header.frame_id == "laser"
        # The logged configuration, as written (%f: 6 decimals).
        step = float(f"{math.pi / (n - 1):f}")
        assert m.angle_min == np.float32(-1.570796) and m.range_max == np.float32(81.83)
        assert m.angle_increment == np.float32(step)
        assert m.angle_max == np.float32(-1.570796 + (n - 1) * step)
        expected = np.where(rec.ranges >= 81.83, np.inf, rec.ranges.astype(np.float32))
        np.testing.assert_array_equal(m.ranges, expected)
        np.testing.assert_array_equal(m.intensities, np.float32(0.5 + np.arange(n) / 1000))
    assert sum(np.isposinf(m.ranges).sum() for _, m in out["/scan"]) == sum(
        (r.ranges >= 81.83).sum() for r in intel) > 0
    for (t, m), rec in zip(out["/odom"], intel, strict=True):
        p = m.pose.pose.position
        assert t == rec.ts_ns and (p.x, p.y) == pytest.approx((rec.odom_x, rec.odom_y), abs=1e-6)
        assert (m.twist.twist.linear.x, m.twist.twist.angular.z) == (0.25, -0.1)  # logged
    ((_, tf),) = out["/tf_static"]
    (transform,) = tf.transforms
    assert (transform.header.frame_id, transform.child_frame_id) == ("base_link", "laser")
    v = transform.transform.translation
    assert (v.x, v.y, yaw(transform.transform.rotation)) == pytest.approx(MOUNT, abs=2e-6)
    pose = report["laser_poses"]["laser"]
    assert pose["lines"] == N and pose["max_deviation_m"] < 2e-6
    assert pose["from"] == "ROBOTLASER1"


def test_the_mounting_reaches_the_scan_table(tmp_path: Path, intel: list[LaserRecord]) -> None:
    src = write(tmp_path / "fr.clf.gz", [robotlaser(r) for r in intel])
    import_log(src, tmp_path / "fr.mcap", progress=False)
    report = ingest_scans(tmp_path / "fr.mcap", tmp_path / "fr.parquet", progress=False)
    scalars, ranges = read_scan_table(tmp_path / "fr.parquet")
    assert len(scalars) == N and ranges.shape == (N, 180)
    for column, value in zip(("laser_x", "laser_y", "laser_yaw"), MOUNT, strict=True):
        np.testing.assert_allclose(scalars[column], value, atol=2e-6)
    assert report["laser_poses"]["laser"]["parent"] == "base_link"
    assert (scalars["cmd_source"] == "odom").all() and (scalars["v"] == 0.25).all()


def test_rawlaser_rlaser_and_truepos(tmp_path: Path, intel: list[LaserRecord]) -> None:
    """Every laser kind at once: one topic per kind, no topic written twice; rear laser
    mounted backwards; the simulator's true pose."""
    lines = []
    for rec in intel[:4]:
        lines += [old_laser(rec, "FLASER"), robotlaser(rec), *(rawlaser(rec, k) for k in range(
            1, 5)), old_laser(rec, "RLASER", (-0.2, 0.0, math.pi)),
                  f"TRUEPOS 1.5 2.5 0.25 {rec.odom_x:f} {rec.odom_y:f} {rec.odom_theta:f} "
                  f"{tail(rec)}"]
    report = convert_carmen(write(tmp_path / "all.log", lines), tmp_path / "all.mcap",
                            progress=False)
    assert report["laser_topics"] == {
        "FLASER": "/scan", "ROBOTLASER1": "/robotlaser1/scan", "RAWLASER1": "/rawlaser1/scan",
        "RLASER": "/rear_scan", "RAWLASER2": "/rawlaser2/scan", "RAWLASER3": "/rawlaser3/scan",
        "RAWLASER4": "/rawlaser4/scan"}
    out = decoded(tmp_path / "all.mcap")
    assert {t: len(v) for t, v in out.items()} == {
        **dict.fromkeys(report["laser_topics"].values(), 4), "/odom": 4, "/truepos": 4,
        "/tf_static": 1}
    frames = {t: {m.header.frame_id for _, m in out[t]} for t in report["laser_topics"].values()}
    assert frames["/scan"] == frames["/robotlaser1/scan"] == frames["/rawlaser1/scan"] == {
        "laser"}
    assert frames["/rear_scan"] == frames["/rawlaser2/scan"] == {"rear_laser"}
    for (t, m), rec in zip(out["/rawlaser3/scan"], intel, strict=False):
        assert t == stamp(m) == rec.ts_ns + 30_000_000 and m.header.frame_id == "laser3"
        assert len(m.intensities) == len(rec.ranges)
    assert all(len(m.intensities) == 0 for _, m in out["/rawlaser2/scan"])  # 0 remissions
    for (_, m), rec in zip(out["/rear_scan"], intel, strict=False):
        np.testing.assert_array_equal(m.ranges, np.where(rec.ranges >= 81.83, np.inf,
                                                         rec.ranges.astype(np.float32)))
    (tf,) = [m for _, m in out["/tf_static"]]
    mounts = {t.child_frame_id: (t.transform.translation.x, t.transform.translation.y,
                                 abs(yaw(t.transform.rotation))) for t in tf.transforms}
    assert mounts["laser"] == pytest.approx((0.0, 0.0, 0.0), abs=2e-6)  # FLASER's, /scan's
    assert report["laser_poses"]["laser"]["from"] == "FLASER"
    assert mounts["rear_laser"] == pytest.approx((-0.2, 0.0, math.pi), abs=2e-6)
    assert "laser3" not in mounts  # RAWLASER lines carry no pose
    for (t, m), rec in zip(out["/truepos"], intel, strict=False):
        assert t == rec.ts_ns and m.header.frame_id == "map"
        assert (m.pose.position.x, m.pose.position.y) == (1.5, 2.5)
        assert yaw(m.pose.orientation) == pytest.approx(0.25)


def test_kinds_are_reported_by_name_with_the_reason(tmp_path: Path,
                                                    intel: list[LaserRecord]) -> None:
    lines = [old_laser(r, "FLASER") for r in intel[:3]] + [
        "SONAR 0.4 2 1.0 2.0 0 0 0 0 0 0 100.0 nohost 0", "GLOBALPOS 0 0 0 0 0 0 1 h 1",
        "WHATEVER 1 2 3"]
    with pytest.warns(UserWarning, match=r"skipped all 1 SONAR lines: sensor data this "
                                         r"importer does not convert"):
        report = import_log(write(tmp_path / "x.clf", lines), tmp_path / "x.mcap",
                            progress=False)
    assert report["skipped"] == {
        "#": {"count": 1, "reason": "comment"},
        "PARAM": {"count": 1, "reason": "configuration parameter, not a measurement"},
        "SONAR": {"count": 1, "reason": "sensor data this importer does not convert"},
        "GLOBALPOS": {"count": 1, "reason": "a localiser's estimate, not a measurement"},
        "WHATEVER": {"count": 1, "reason": "unknown message type (not defined by CARMEN's "
                                           "logger)"}}
    assert report["odometry_from"] == "FLASER"  # no ODOM lines: the laser lines' robot pose


@pytest.mark.parametrize(("bad", "problem"), [
    # (one of the 11 fields after the remissions missing: an older ROBOTLASER1 layout)
    ("ROBOTLASER1 0 -1.57 3.14 0.0175 81.9 0.01 0 3 1 2 3 0 0 0 0 0 0 0 0 0 0 0 1 h 1",
     "ROBOTLASER1 with num_readings=3, num_remissions=0 needs 27 fields"),
    ("RAWLASER1 0 -1.57 3.14 0.0175 81.9 0.01 0 2 1 2 3 0.5 0.5 1 h",
     "RAWLASER1 with num_readings=2, num_remissions=3 needs 18 fields"),
    ("RAWLASER3 0 -1.57 3.14 0.0175 0 0.01 0 2 1 2 0 1 h 1",
     "RAWLASER3 needs maximum_range > 0"),
    ("RAWLASER2 x -1.57 3.14 0.0175 8 0.01 0 2 1 2 0 1 h 1",
     "RAWLASER2 field laser_type is not an integer: 'x'"),
    ("ROBOTLASER2 0 -1.57 3.14 0.0175 81.9 0.01 0 2 1 -2 0 0 0 0 0 0 0 0 0 0 0 0 1 h 1",
     "ROBOTLASER2 range 2 of 2 is not a distance: '-2'"),
    ("TRUEPOS 0 0 0 0 0 1 h 1", "TRUEPOS needs 10 fields"),
    ("RLASER 2 1.0 1.0 0 0 zero 0 0 0 100.0 nohost 0", "RLASER field theta is not a number"),
])
def test_malformed_new_lines_name_file_line_and_field(tmp_path: Path, bad: str,
                                                      problem: str) -> None:
    path = write(tmp_path / "bad.clf", ["ODOM 0 0 0 0 0 0 99.0 nohost 0", bad])
    with pytest.raises(CarmenFormatError, match=f"bad.clf:4: {problem}"):
        convert_carmen(path, tmp_path / "out.mcap", progress=False)
    assert not (tmp_path / "out.mcap").exists()


def test_log_kinds_by_name_and_content(tmp_path: Path, intel: list[LaserRecord]) -> None:
    for name in ("a.clf", "a.clf.bz2", "a.clf.gz", "a.log", "a.log.gz"):
        path = write(tmp_path / name, [old_laser(intel[0], "FLASER")])
        assert log_kind(path) == "carmen", name
        assert [r.kind for r in iter_carmen(path)] == ["FLASER"]
    other = tmp_path / "server.log"
    other.write_text("2026-01-01 12:00 started\n")
    assert log_kind(other) is None


def test_a_log_of_unread_laser_lines_fails_and_writes_nothing(tmp_path: Path) -> None:
    lines = [f"LASER3 3 1.0 2.0 3.0 {100 + i}.0 nohost {i}.0" for i in range(5)]
    src = write(tmp_path / "old.clf", lines + ["ODOM 0 0 0 0 0 0 99.0 nohost 0"])
    with pytest.raises(EmptyImportError, match=r"old.clf: no laser scans imported: 5 LASER3 "
                                               r"lines skipped \(sensor data .*\); 0 FLASER, 0 "
                                               r"ROBOTLASER1, 0 RAWLASER1, 0 RLASER, 1 ODOM"):
        import_log(src, tmp_path / "old.mcap", progress=False)
    assert not list(tmp_path.glob("*.mcap*"))
    report = import_log(src, tmp_path / "old.mcap", progress=False, on_empty="report")
    assert report["problem"].startswith(f"{src}: no laser scans imported")


def test_a_log_without_messages_fails(tmp_path: Path) -> None:
    src = write(tmp_path / "params.clf", ["PARAM robot_use_laser on nohost 0"])
    with pytest.raises(EmptyImportError, match=r"params.clf: nothing to import: .* the log "
                                               r"holds: 2 PARAM, 1 #"):
        import_log(src, tmp_path / "p.mcap", progress=False)
    assert not (tmp_path / "p.mcap").exists()


@pytest.mark.parametrize("suffix", [".clf.bz2", ".clf.gz"])
def test_a_cut_off_compressed_log_names_the_line_reached(tmp_path: Path, suffix: str,
                                                         intel: list[LaserRecord]) -> None:
    whole = write(tmp_path / f"whole{suffix}", [robotlaser(r) for r in intel])
    cut = tmp_path / f"cut{suffix}"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size // 2])
    with pytest.raises(CarmenFormatError, match=rf"cut{suffix}: cannot decompress after line "
                                                r"\d+: EOFError"):
        import_log(cut, tmp_path / "cut.mcap", progress=False)
    assert not (tmp_path / "cut.mcap").exists()
