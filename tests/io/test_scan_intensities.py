"""LaserScan intensities through the ingest: a simulated Hokuyo run in the red/green room
(intensities by surface colour) written as MCAP and read back by both decoders; logs without
intensities keep exactly their columns. (None of the bundled real logs carries intensities:
leg_tracker's MCAP and bags and the CARMEN logs all have empty intensity arrays.)"""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest

from pipeline.io.mcap_reader import (
    ingest_scans,
    read_scan_intensities,
    read_scan_table,
    scan_table_schema,
)
from pipeline.io.mcap_writer import RosMcapWriter
from pipeline.sim import COLOUR_IDS, BatchSim, hokuyo_240
from pipeline.sim.laser_intensity import INTENSITY, laser_intensities
from pipeline.sim.recording import write_run_mcap


@pytest.fixture(scope="module")
def coloured_run(tmp_path_factory):
    """20 steps of a robot turning in place in the red/green room, with intensities."""
    sensor = hokuyo_240(no_return="inf")
    sim = BatchSim("red_green_boxes", 1, sensor, rng=np.random.default_rng(0), dt=0.25,
                   start_poses=np.array([[1.0, 2.0, 0.0]]))
    ranges, colours, poses = [], [], []
    for _ in range(20):
        ranges.append(sim.sense()[0, :sensor.n_beams])
        colours.append(sim.colours[0].copy())
        poses.append(sim.poses[0].copy())
        sim.step(np.array([[0.0, 0.8]]))
    ranges, colours = np.array(ranges), np.array(colours)
    path = tmp_path_factory.mktemp("intens") / "run.mcap"
    commands = np.column_stack([np.zeros(20), np.full(20, 0.8)])
    write_run_mcap(path, np.arange(20) * 0.25, np.array(poses), commands, ranges, sensor.scan,
                   intensities=laser_intensities(colours))
    return path, ranges, colours


def test_simulated_intensities_follow_the_hit_colour():
    colours = np.array([[COLOUR_IDS["red"], COLOUR_IDS["green"], -1, COLOUR_IDS["white"]]])
    assert laser_intensities(colours).tolist() == [[INTENSITY["red"], INTENSITY["green"], 0.0,
                                                    INTENSITY["white"]]]
    with pytest.raises(ValueError, match="unknown colour id 99"):
        laser_intensities(np.array([99]))


@pytest.mark.parametrize("decoder", ["fast", "generic"])
def test_intensities_reach_the_scan_table(coloured_run, tmp_path, decoder):
    path, ranges, colours = coloured_run
    out = tmp_path / "scans.parquet"
    report = ingest_scans(path, out, odom_topic="/odom", decoder=decoder, progress=False)
    assert report["intensities"] and report["n_scans_without_intensities"] == 0
    got = read_scan_intensities(out)
    np.testing.assert_array_equal(got, laser_intensities(colours))
    # Both colours are in view while the robot turns, and the walls (white) too.
    seen = set(np.unique(got))
    assert {INTENSITY["red"], INTENSITY["green"], INTENSITY["white"]} <= seen
    scalars, table_ranges = read_scan_table(out)
    np.testing.assert_array_equal(table_ranges, ranges.astype(np.float32))
    assert "intensities" not in scalars.columns  # the scalar frame is as before
    # The existing columns unchanged, in order; the new one after them.
    names = pq.read_schema(out).names
    assert names == scan_table_schema(ranges.shape[1]).names + ["intensities"]


def test_logs_without_intensities_keep_their_columns(coloured_run, tmp_path):
    path, ranges, _ = coloured_run
    plain = tmp_path / "plain.mcap"
    write_run_mcap(plain, np.arange(5) * 0.25, np.zeros((5, 3)), np.zeros((5, 2)), ranges[:5],
                   hokuyo_240().scan)
    out = tmp_path / "plain.parquet"
    report = ingest_scans(plain, out, odom_topic="/odom", progress=False)
    assert not report["intensities"]
    assert pq.read_schema(out).names == scan_table_schema(ranges.shape[1]).names
    assert read_scan_intensities(out) is None


@pytest.mark.parametrize("decoder", ["fast", "generic"])
def test_scans_without_intensities_in_a_log_with_them_read_nan(tmp_path, decoder):
    path = tmp_path / "mixed.mcap"
    geometry = {"angle_min": -0.5, "angle_max": 0.5, "angle_increment": 0.25,
                "time_increment": 0.0, "scan_time": 0.1, "range_min": 0.1, "range_max": 5.0}
    with RosMcapWriter(path) as writer:
        for k in range(6):
            intensities = [100.0 * k + b for b in range(5)] if k % 3 != 1 else []
            writer.write_scan("/scan", 10**9 * (k + 1), stamp_ns=10**9 * (k + 1),
                              frame_id="laser", ranges=[1.0] * 5, intensities=intensities,
                              **geometry)
    out = tmp_path / "mixed.parquet"
    report = ingest_scans(path, out, decoder=decoder, progress=False)
    assert report["n_scans_without_intensities"] == 2
    got = read_scan_intensities(out)
    assert np.isnan(got[[1, 4]]).all()
    np.testing.assert_array_equal(got[[0, 2, 3, 5]],
                                  [[100.0 * k + b for b in range(5)] for k in (0, 2, 3, 5)])
