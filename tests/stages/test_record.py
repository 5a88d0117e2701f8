"""The record stage's choices and the `record` command: which runs get full detail, re-sensed
runs, nothing half-written on bad input."""

from __future__ import annotations

import numpy as np

from pipeline.cli import main
from pipeline.record.closed_loop import headings, rank_runs, resensed_run
from pipeline.record.log import label_states
from pipeline.sim import SonarRing, load_scenario
from pipeline.sim.geometry import cast_rays_numpy, unit_directions
from tests.viz.rrd_readback import rows_per_entity


def test_best_and_worst_rank_by_verdict_then_in_band_fraction():
    runs = [{"success": False, "in_band_fraction": 0.9}, {"success": True, "in_band_fraction": 0.5},
            {"success": True, "in_band_fraction": 0.7}, {"success": False, "in_band_fraction": 0.2},
            {"success": True, "in_band_fraction": 0.7}]
    assert rank_runs(runs) == {"first": 0, "best": 2, "worst": 3}  # ties: the lower index


def test_resensed_run_follows_the_path_and_reads_the_scenario():
    scenario = load_scenario("uci_room")
    t = np.arange(40) / 9
    xy = np.column_stack([1.0 + 0.03 * np.arange(40), np.full(40, 1.5)])  # straight along +x
    xy[20:23] = xy[20]  # standing still keeps the heading
    log = resensed_run("r", scenario, t, xy)
    np.testing.assert_allclose(log.poses[:, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(headings(xy[::-1])[:5], np.pi)
    # sonar 13 looks straight ahead (+x), from the ring: its 15-degree cone's nearest echo
    # (the desk's corner) is no farther than the central ray's wall, and near it
    ahead, _ = cast_rays_numpy(xy[:1], unit_directions(np.array([0.0])), scenario.scene, 10.0)
    ring = SonarRing()
    assert 4.0 < log.ranges[0, 12] <= ahead[0] - ring.ring_radius
    np.testing.assert_allclose(log.v[:19], 0.27, atol=1e-9)
    assert set(log.states) == {"left", "right", "fused"}
    assert all((log.states[k] == v).all() for k, v in label_states(log).items())


def test_record_command_writes_a_recording_and_nothing_on_bad_input(tmp_path):
    from pipeline.sim.recording import sonar_ring_geometry, write_run_mcap

    n = 30
    rng = np.random.default_rng(0)
    poses = np.column_stack([np.linspace(1, 2, n), np.full(n, 1.0), np.zeros(n)])
    mcap = tmp_path / "run.mcap"
    write_run_mcap(mcap, np.arange(n) / 9, poses, np.tile([0.3, 0.0], (n, 1)),
                   rng.uniform(0.3, 4.0, (n, 24)), sonar_ring_geometry())
    out = tmp_path / "out" / "run.rrd"
    assert main(["-q", "record", str(mcap), "-o", str(out), "--odom-topic", "/odom"]) == 0
    rows = rows_per_entity(out)
    assert rows["/world/robot"] == n and rows["/commands/v"] == n and "/world/map/grid" in rows
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    assert main(["-q", "record", str(bad), "-o", str(tmp_path / "bad.rrd")]) == 4
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.mcap", "out", "run.mcap"]


def test_scans_ingest_skipped_are_named_in_the_notes():
    import pandas as pd

    from pipeline.record.sources import from_scan_table

    n = 4
    scalars = pd.DataFrame({"t": np.arange(n) * 0.1, "log_time_ns": np.arange(n) * 10**8,
                            "angle_min": -np.pi / 2, "angle_increment": np.pi / 180,
                            "range_min": 0.05, "range_max": 10.0, "x": 0.0, "y": 0.0,
                            "theta": 0.0})
    report = {"skipped_scans": [{"sequence": 5, "reason": "256 beams; the log's first scan has "
                                 "180"}, {"sequence": 9, "reason": "256 beams; ..."}]}
    log = from_scan_table("changes", scalars, np.full((n, 180), 2.0, np.float32), report=report)
    note = [line for line in log.notes if "skipped" in line]
    assert note and "sequence numbers 5, 9" in note[0] and "256 beams" in note[0]


def test_vectorised_mover_positions_and_camera_match_the_one_at_a_time_ones():
    from pipeline.record.closed_loop import path_movers, path_positions
    from pipeline.sim.camera import ColumnCamera

    scenario = load_scenario("corridor_people")
    t = np.arange(200) * 0.37
    movers = path_movers(scenario)
    assert movers
    for m in movers:
        np.testing.assert_allclose(path_positions(m, t), [m.position(s) for s in t], atol=1e-12)
    camera = ColumnCamera(width=32)
    circles = np.stack([np.column_stack([path_positions(m, t), np.full(len(t), m.radius)])
                        for m in movers], axis=1)
    colours = np.array([5] * len(movers))
    poses = np.column_stack([np.linspace(1, 8, len(t)), np.full(len(t), 1.5),
                             np.linspace(-3, 3, len(t))])
    many_d, many_ids = camera.cast_many(scenario.scene, poses, circles, colours)
    for k in range(0, len(t), 17):
        d, ids = camera.cast(ColumnCamera.scene_with(scenario.scene, circles[k], colours),
                             poses[k])
        np.testing.assert_allclose(many_d[k], d, atol=1e-9)
        np.testing.assert_array_equal(many_ids[k], ids)
    assert (many_ids == 5).any()  # the people are seen
