"""A simulated run -> ROS 2 MCAP -> the pipeline's own ingest gives the run back."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from pipeline.io.mcap_reader import ingest_scans, read_scan_table
from pipeline.sim.recording import body_velocities, sonar_ring_geometry, write_run_mcap


def wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


@pytest.fixture(scope="module")
def run() -> dict:
    rng = np.random.default_rng(7)
    n = 60
    t = np.arange(n) / 9.0  # the UCI rate: 9 Hz (an inexact step in binary)
    commands = np.column_stack([rng.uniform(0.0, 0.3, n), rng.uniform(-1.0, 1.0, n)])
    poses = np.zeros((n, 3))
    poses[0] = 1.0, -2.0, 3.0  # headings will cross +-pi
    for k in range(1, n):  # exact unicycle arcs driven by the commands
        x, y, th = poses[k - 1]
        v, w = commands[k - 1]
        dt = t[k] - t[k - 1]
        poses[k] = (x + v / w * (math.sin(th + w * dt) - math.sin(th)),
                    y - v / w * (math.cos(th + w * dt) - math.cos(th)), th + w * dt)
    ranges = rng.uniform(0.2, 5.0, (n, 24))
    ranges[rng.random((n, 24)) < 0.1] = np.inf  # no echo
    odom = poses + np.array([0.01, -0.02, 0.005]) * np.arange(n)[:, None]  # drifting odometry
    colours = rng.integers(0, 3, (n, 24)).astype(float)
    return {"t": t, "poses": poses, "commands": commands, "ranges": ranges, "odom": odom,
            "colours": colours}


@pytest.fixture(scope="module")
def mcap_file(run, tmp_path_factory) -> tuple:
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    report = write_run_mcap(path, run["t"], run["poses"], run["commands"], run["ranges"],
                            sonar_ring_geometry(), odom_poses=run["odom"],
                            intensities=run["colours"])
    return path, report


def test_report(mcap_file, run):
    path, report = mcap_file
    n = len(run["t"])
    assert report["counts"] == {"/cmd_vel": n, "/odom": n, "/ground_truth": n, "/scan": n}
    assert report["n_beams"] == 24 and path.exists()


@pytest.mark.parametrize("decoder", ["fast", "generic"])
def test_round_trip_through_ingest(mcap_file, run, tmp_path, decoder):
    path, _ = mcap_file
    out = tmp_path / "scans.parquet"
    report = ingest_scans(path, out, odom_topic="/odom", decoder=decoder, progress=False)
    assert report["n_scans"] == len(run["t"]) and report["n_paired_cmd_vel"] == len(run["t"])
    table, ranges = read_scan_table(out)
    assert ranges.dtype == np.float32
    assert np.array_equal(ranges, run["ranges"].astype(np.float32))  # float32-exact, inf kept
    assert np.array_equal(table[["v", "omega"]].to_numpy(), run["commands"])  # scan k: cmd k
    assert (table["cmd_source"] == "cmd_vel").all()
    assert np.allclose(table[["x", "y"]].to_numpy(), run["odom"][:, :2], atol=1e-12)
    assert np.allclose(wrap(table["theta"] - run["odom"][:, 2]), 0, atol=1e-9)
    assert np.allclose(table["t"], run["t"] - run["t"][0], atol=1e-9)
    assert np.array_equal(table["stamp_ns"], np.round(run["t"] * 1e9).astype(np.int64))
    assert table["frame_id"].iloc[0] == "base_scan"
    assert table["angle_min"].iloc[0] == pytest.approx(-math.pi)
    assert table["angle_max"].iloc[0] == pytest.approx(math.pi - math.pi / 12, rel=1e-6)


def test_ground_truth_topic_has_the_true_poses(mcap_file, run, tmp_path):
    path, _ = mcap_file
    out = tmp_path / "truth.parquet"
    ingest_scans(path, out, odom_topic="/ground_truth", progress=False)
    table, _ = read_scan_table(out)
    assert np.allclose(table[["x", "y"]].to_numpy(), run["poses"][:, :2], atol=1e-12)
    assert np.allclose(wrap(table["theta"] - run["poses"][:, 2]), 0, atol=1e-9)


def test_messages_decode_generically(mcap_file, run):
    """Any ROS 2 MCAP reader sees the intensities and the true velocity on /ground_truth."""
    path, _ = mcap_file
    truth = body_velocities(run["t"], run["poses"])
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        k_scan = k_truth = 0
        for _, channel, _, msg in reader.iter_decoded_messages(["/scan", "/ground_truth"]):
            if channel.topic == "/scan":
                assert list(msg.intensities) == list(run["colours"][k_scan])
                k_scan += 1
            else:
                assert msg.twist.twist.linear.x == pytest.approx(truth[k_truth, 0])
                assert msg.twist.twist.angular.z == pytest.approx(truth[k_truth, 1])
                k_truth += 1
    assert k_scan == k_truth == len(run["t"])
    # The true motion is the commands' arcs (exactly recovered, but for the repeated last step).
    assert np.allclose(truth[:-1], run["commands"][:-1], atol=1e-9)


def test_geometry_object_and_laser_scan(tmp_path):
    """A geometry object (like the simulator's ScanGeometry) and a 360-beam laser scan."""
    geometry = SimpleNamespace(kind="laser", angle_min=0.0, angle_increment=2 * math.pi / 360,
                               range_min=0.12, range_max=3.5)
    t = np.arange(5) * 0.2
    ranges = np.linspace(0.1, 4.0, 5 * 360).reshape(5, 360)
    path = tmp_path / "laser.mcap"
    write_run_mcap(path, t, np.zeros((5, 3)), np.zeros((5, 2)), ranges, geometry)
    report = ingest_scans(path, tmp_path / "laser.parquet", odom_topic="/odom", progress=False)
    assert report["n_beams"] == 360 and report["n_skipped_scans"] == 0
    assert report["n_out_of_range"] > 0  # readings outside [range_min, range_max] counted
    assert report["range_max"] == pytest.approx(3.5)
    _, back = read_scan_table(tmp_path / "laser.parquet")
    assert np.array_equal(back, ranges.astype(np.float32))


def test_checks(tmp_path, run):
    geometry = sonar_ring_geometry()
    t, p, c, r = run["t"], run["poses"], run["commands"], run["ranges"]
    with pytest.raises(ValueError, match="scan_latency"):
        write_run_mcap(tmp_path / "a.mcap", t, p, c, r, geometry, scan_latency_s=0.5)
    with pytest.raises(ValueError, match="lacks"):
        write_run_mcap(tmp_path / "a.mcap", t, p, c, r, {"angle_min": 0.0})
    with pytest.raises(ValueError, match="ranges must have shape"):
        write_run_mcap(tmp_path / "a.mcap", t, p, c, r[:5], geometry)
    assert not (tmp_path / "a.mcap").exists()
