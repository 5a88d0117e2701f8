"""CARMEN logs: parsing, errors naming file and line, conversion to MCAP, the real Radish logs."""

from __future__ import annotations

import bz2
import math
import re
from collections import Counter
from itertools import islice
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from pipeline.io.carmen import (
    CarmenFormatError,
    LaserRecord,
    OdomRecord,
    PoseVelocity,
    angle_increment,
    convert_carmen,
    iter_carmen,
    scan_range_stats,
)
from pipeline.io.convert import import_log

ROOT = Path(__file__).resolve().parents[2]
INTEL = ROOT / "logs/carmen/intel.clf.bz2"
ACES = ROOT / "logs/carmen/aces.clf.bz2"


def odom(x: float, y: float, theta: float, ts: float) -> str:
    return f"ODOM {x!r} {y!r} {theta!r} 0.000000 0.000000 0.000000 {ts:.6f} nohost {ts - 100:.6f}"


def flaser(ranges: list[float], x: float, y: float, theta: float, ts: float) -> str:
    r = " ".join(f"{v:.2f}" for v in ranges)
    return (f"FLASER {len(ranges)} {r} {x!r} {y!r} {theta!r} {x!r} {y!r} {theta!r} {ts:.6f} "
            f"nohost {ts - 100:.6f}")


# A straight line at 0.5 m/s, a turn in place through +-pi, a drive at 0.4 m/s, a reverse.
HEADING = 2.5 + 1.0 - 2 * math.pi  # 3.5 rad, wrapped
PATH = [  # x, y, theta, ts, expected v, expected omega
    (0.0, 0.0, 0.0, 100.0, 0.0, 0.0),
    (0.5, 0.0, 0.0, 101.0, 0.5, 0.0),
    (1.0, 0.0, 0.0, 102.0, 0.5, 0.0),
    (1.0, 0.0, 1.0, 104.0, 0.0, 0.5),
    (1.0, 0.0, 2.5, 105.0, 0.0, 1.5),
    (1.0, 0.0, HEADING, 106.0, 0.0, 1.0),
    (1.0 + 0.4 * math.cos(HEADING), 0.4 * math.sin(HEADING), HEADING, 107.0, 0.4, 0.0),
    (1.0, 0.0, HEADING, 109.0, -0.2, 0.0),
]
SCANS = [[1.0, 2.0, 50.0, 3.0], [50.0, 50.0, 0.25, 4.5], [7.0, 8.0, 9.0, 10.0]]


def synthetic_lines() -> list[str]:
    lines = ["# CARMEN Logfile", "# message_name [message contents] ipc_timestamp ...",
             "PARAM robot_frontlaser_offset 0.0 nohost 0", ""]
    for i, (x, y, theta, ts, _, _) in enumerate(PATH):
        lines.append(odom(x, y, theta, ts))
        if i < len(SCANS):
            lines.append(flaser(SCANS[i], x, y, theta, ts + 0.25))
        if i == 4:
            lines.append("GLOBALPOS 0 0 0 0 0 0 105.5 nohost 5.5")
            lines.append("SYNC tag 105.6 nohost 5.6")
    return lines


def write_log(path: Path, lines: list[str]) -> Path:
    text = "\n".join(lines) + "\n"
    if path.suffix == ".bz2":
        with bz2.open(path, "wt") as f:
            f.write(text)
    else:
        path.write_text(text)
    return path


def decoded(path: Path) -> list[tuple]:
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(c.topic, m.log_time, msg) for _, c, m, msg in reader.iter_decoded_messages()]


@pytest.mark.parametrize("name", ["run.clf", "run.clf.bz2"])
def test_iter_carmen_parses_and_counts_what_it_skips(tmp_path: Path, name: str) -> None:
    path = write_log(tmp_path / name, synthetic_lines())
    skipped: Counter[str] = Counter()
    records = list(iter_carmen(path, skipped=skipped))
    assert skipped == {"#": 2, "PARAM": 1, "blank": 1, "GLOBALPOS": 1, "SYNC": 1}
    odoms = [r for r in records if isinstance(r, OdomRecord)]
    lasers = [r for r in records if isinstance(r, LaserRecord)]
    assert len(odoms) == len(PATH) and len(lasers) == len(SCANS)
    first = odoms[0]
    assert (first.line, first.x, first.theta, first.ts, first.host) == (5, 0.0, 0.0, 100.0,
                                                                       "nohost")
    assert first.ts_ns == 100_000_000_000
    assert lasers[0].line == 6 and lasers[0].ts_ns == 100_250_000_000
    np.testing.assert_array_equal(lasers[1].ranges, SCANS[1])
    assert (lasers[2].odom_x, lasers[2].logger_ts) == (1.0, 2.25)


def test_time_stamps_are_exact_nanoseconds(tmp_path: Path) -> None:
    path = write_log(tmp_path / "t.clf", ["ODOM 0 0 0 0 0 0 976052857.337284 nohost 0.000000"])
    (record,) = iter_carmen(path)
    assert record.ts_ns == 976_052_857_337_284_000  # float seconds would be off by ~100 ns


def test_conversion_round_trips_through_the_generic_decoder(tmp_path: Path) -> None:
    src = write_log(tmp_path / "run.clf", synthetic_lines())
    dst = tmp_path / "run.mcap"
    report = import_log(src, dst, no_return=50.0, progress=False)
    assert report["topics"]["/scan"]["count"] == 3 and report["topics"]["/odom"]["count"] == 8
    assert (report["no_return"], report["no_return_readings"], report["range_max"]) == (50, 3, 50)
    assert {k: v["count"] for k, v in report["skipped"].items()} == {
        "#": 2, "PARAM": 1, "blank": 1, "GLOBALPOS": 1, "SYNC": 1}
    assert report["skipped"]["GLOBALPOS"]["reason"] == "a localiser's estimate, not a measurement"
    messages = decoded(dst)
    scans = [(t, m) for topic, t, m in messages if topic == "/scan"]
    for (t, m), ranges, row in zip(scans, SCANS, PATH, strict=False):
        assert t == round((row[3] + 0.25) * 1e9)
        assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == t
        assert m.header.frame_id == "laser"
        assert m.angle_min == np.float32(-math.pi / 2)
        assert m.angle_increment == np.float32(math.pi / 3)  # CARMEN: 180 deg over n - 1 gaps
        assert m.angle_max == np.float32(math.pi / 2)
        assert (m.range_min, m.range_max, m.scan_time, m.time_increment) == (0, 50, 0, 0)
        np.testing.assert_array_equal(m.ranges, np.where(np.array(ranges) >= 50, np.inf,
                                                         np.float32(ranges)))
    odoms = [(t, m) for topic, t, m in messages if topic == "/odom"]
    assert len(odoms) == len(PATH)
    for (t, m), (x, y, theta, ts, v, omega) in zip(odoms, PATH, strict=True):
        assert t == round(ts * 1e9)
        assert (m.header.frame_id, m.child_frame_id) == ("odom", "base_link")
        p, q = m.pose.pose.position, m.pose.pose.orientation
        assert (p.x, p.y, p.z) == (x, y, 0.0)
        assert 2 * math.atan2(q.z, q.w) == pytest.approx(theta, abs=1e-12)
        assert m.twist.twist.linear.x == pytest.approx(v, abs=1e-12)
        assert m.twist.twist.angular.z == pytest.approx(omega, abs=1e-12)


def test_angle_increment_follows_carmen() -> None:
    assert angle_increment(180) == angle_increment(181) == math.pi / 180
    assert angle_increment(361) == math.pi / 360
    assert angle_increment(4) == math.pi / 3  # otherwise 180 degrees over n - 1 gaps


def test_no_return_detection(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    scans = rng.uniform(0.3, 20.0, size=(30, 10))
    scans[:, 3] = 81.83  # one "no return" per scan
    lines = [flaser(list(s), 0, 0, 0, 100 + i) for i, s in enumerate(scans)]
    stats = scan_range_stats(write_log(tmp_path / "spike.clf", lines))
    assert (stats.readings, stats.no_return, stats.top_count) == (300, 81.83, 30)
    scans[:, 3] = rng.uniform(20.0, 21.0, size=30)  # a smooth tail: no code value
    lines = [flaser(list(s), 0, 0, 0, 100 + i) for i, s in enumerate(scans)]
    stats = scan_range_stats(write_log(tmp_path / "smooth.clf", lines))
    assert stats.no_return is None and stats.max_reading == pytest.approx(scans.max(), abs=0.01)


def test_out_of_order_stamps_warn_and_carry_the_previous_velocity(tmp_path: Path) -> None:
    lines = [odom(0.0, 0, 0, 100.0), odom(1.0, 0, 0, 101.0), odom(1.5, 0, 0, 100.5),
             odom(3.0, 0, 0, 102.0)]
    src = write_log(tmp_path / "ooo.clf", lines)
    with pytest.warns(UserWarning, match=r"1 ODOM records are not later.*lines 3"):
        report = convert_carmen(src, tmp_path / "ooo.mcap", progress=False)
    assert report["out_of_order_odom"] == 1
    speeds = [m.twist.twist.linear.x for _, _, m in decoded(tmp_path / "ooo.mcap")]
    assert speeds == [0.0, 1.0, 1.0, 2.0]  # the last against 101.0, the latest >= 0.5 s older


def test_velocity_window_smooths_bursty_time_stamps() -> None:
    """Poses every 0.1 s at 0.5 m/s, logged in bursts (as Intel's are): a 0.5 s window copes."""
    true_t = np.arange(60) * 0.1
    logged = np.ceil(true_t / 0.5 + 1e-9) * 0.5 + 1e-4 * np.arange(60) % 5e-4
    records = [OdomRecord(i, 0.05 * i, 0.0, 0.0, 0, 0, 0, float(t), round(t * 1e9), "h", 0)
               for i, t in enumerate(logged)]
    for window, plausible in ((0.5, True), (0.0, False)):
        estimator = PoseVelocity(window)
        v = np.array([estimator.update(r)[0] for r in records][10:])
        assert (np.abs(v - 0.5) < 0.3).all() == plausible


BAD_LINES = [
    ("FLASER 3 1.0 2.0 0 0 0 0 0 0 100.0 nohost 0", "FLASER with n=3 beams needs 14 fields"),
    ("FLASER two 1.0 2.0 0 0 0 0 0 0 100.0 nohost 0", "FLASER beam count is not an integer"),
    ("FLASER 0 0 0 0 0 0 0 100.0 nohost 0", "FLASER needs a positive beam count, got '0'"),
    ("FLASER 2 1.0 x 0 0 0 0 0 0 100.0 nohost 0", "FLASER field range 2 is not a number: 'x'"),
    ("FLASER 2 1.0 -1.0 0 0 0 0 0 0 100.0 nohost 0",
     "FLASER range 2 of 2 is not a distance: '-1.0'"),
    ("FLASER 2 1.0 1.0 0 0 0 0 0 0 1O0.0 nohost 0", "FLASER field ts is not a number"),
    ("ODOM 0 0 zero 0 0 0 100.0 nohost 0", "ODOM field theta is not a number: 'zero'"),
    ("ODOM 0 0 nan 0 0 0 100.0 nohost 0", "ODOM field theta is not finite"),
    ("ODOM 0 0 0 0 0 0 100.0 nohost", "ODOM needs 10 fields"),
    ("ODOM 0 0 0 0 0 0 100.0 nohost 0 extra", "ODOM needs 10 fields"),
]


@pytest.mark.parametrize(("bad", "problem"), BAD_LINES)
@pytest.mark.parametrize("name", ["bad.clf", "bad.clf.bz2"])
def test_malformed_lines_name_file_and_line(tmp_path: Path, name: str, bad: str,
                                            problem: str) -> None:
    path = write_log(tmp_path / name, ["# header", odom(0, 0, 0, 99.0), bad, odom(0, 0, 0, 101)])
    with pytest.raises(CarmenFormatError, match=re.escape(f"{name}:3: {problem}")) as info:
        list(iter_carmen(path))
    assert isinstance(info.value, ValueError)
    with pytest.raises(CarmenFormatError):
        convert_carmen(path, tmp_path / "out.mcap", progress=False)
    assert not (tmp_path / "out.mcap").exists()


def test_progress_bar_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = write_log(tmp_path / "run.clf.bz2", synthetic_lines())
    convert_carmen(src, tmp_path / "run.mcap", no_return=None, progress=True)
    assert "run.clf.bz2" in capsys.readouterr().err


# --- the real logs ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def real(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    out = tmp_path_factory.mktemp("carmen")
    reports = {}
    for src in (INTEL, ACES):
        with pytest.warns(UserWarning, match="not later than the one before"):
            reports[src.name] = convert_carmen(src, out / f"{src.name}.mcap", progress=False)
    return reports


@pytest.mark.parametrize(("name", "scans", "odoms", "no_return", "no_returns"), [
    ("intel.clf.bz2", 13_631, 26_915, 81.83, 68_313),
    ("aces.clf.bz2", 7_374, 7_375, 50.0, 11_139),
])
def test_real_logs_convert_completely(real: dict, name: str, scans: int, odoms: int,
                                      no_return: float, no_returns: int) -> None:
    report = real[name]
    print(f"\n{name}: {report['seconds']:.2f} s, {report['bytes'] / 1e6:.2f} MB; "
          f"|v| {report['v']}; |omega| {report['omega']}")
    assert report["topics"] == {"/scan": {"type": "sensor_msgs/msg/LaserScan", "count": scans},
                                "/odom": {"type": "nav_msgs/msg/Odometry", "count": odoms},
                                "/tf_static": {"type": "tf2_msgs/msg/TFMessage", "count": 1}}
    # FLASER's laser pose equals its odometry pose on every line of both logs: a zero mounting.
    assert report["laser_poses"] == {"laser": {
        "x": 0.0, "y": 0.0, "yaw": 0.0, "from": "FLASER", "lines": scans, "max_deviation_m": 0.0,
        "max_deviation_rad": 0.0}}
    assert report["odometry_from"] == "ODOM" and report["velocity_source"] == "poses"
    assert {k: v["count"] for k, v in report["skipped"].items()} == {
        k: n for k, n in report["lines"].items() if k in ("#", "PARAM")}
    assert report["beams"] == {180: scans} and report["readings"] == 180 * scans
    assert (report["no_return"], report["no_return_readings"]) == (no_return, no_returns)
    assert report["logged_velocity_nonzero"] == 0  # hence the pose-derived velocities
    with open(report["dst"], "rb") as f:
        summary = make_reader(f).get_summary()
    counts = {summary.channels[i].topic: n
              for i, n in summary.statistics.channel_message_counts.items()}
    assert counts == {"/scan": scans, "/odom": odoms, "/tf_static": 1}
    # Derived speeds are a real robot's (Pioneer-class: well under 2 m/s), not timing noise.
    assert report["v"]["share_below_2"] == 1.0
    assert report["v"]["abs_p99"] < 1.0 and report["v"]["abs_max"] < 2.0
    assert report["omega"]["abs_p99"] < 1.0 and report["omega"]["abs_max"] < 3.0


def test_real_log_messages_match_the_text(real: dict) -> None:
    """The first 400 messages of the ACES conversion, decoded generically, against the text."""
    with open(real["aces.clf.bz2"]["dst"], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        out = [(c.topic, m.log_time, msg) for _, c, m, msg in
               islice(reader.iter_decoded_messages(log_time_order=False), 401)]
    assert out[0][0] == "/tf_static" and out[0][1] == out[1][1]  # at the first record's time
    out = out[1:]
    records = list(islice(iter_carmen(ACES), 400))
    for (topic, t, msg), rec in zip(out, records, strict=True):
        assert t == rec.ts_ns
        if isinstance(rec, LaserRecord):
            assert topic == "/scan" and msg.range_max == 50.0
            expected = np.where(rec.ranges >= 50.0, np.inf, rec.ranges.astype(np.float32))
            np.testing.assert_array_equal(msg.ranges, expected)
        else:
            assert topic == "/odom"
            assert (msg.pose.pose.position.x, msg.pose.pose.position.y) == (rec.x, rec.y)


def test_successive_pose_differences_are_implausible_on_intel() -> None:
    """Why the 0.5 s window: Intel's bursty stamps make neighbouring-pose speeds absurd."""
    naive = PoseVelocity(0.0)
    v = np.abs([naive.update(r)[0] for r in iter_carmen(INTEL) if isinstance(r, OdomRecord)])
    assert np.median(v) > 1.0 and (v < 2).mean() < 0.6
