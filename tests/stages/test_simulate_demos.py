"""Simulated demonstrations are ordinary MCAP logs: the real ingest path reads them back."""

from __future__ import annotations

import numpy as np

from pipeline.io.mcap_reader import ingest_scans, read_scan_table
from stages import simulate_demos


def test_demo_logs_ingest_like_real_logs(tmp_path):
    params = simulate_demos.Params(n_steps=200, demos={
        "wall": {"scenario": "uci_room", "controller": "laser_right_wall",
                 "sensor": "hokuyo_240"},
        "rule": {"scenario": "uci_room", "controller": "uci_rule", "sensor": "sonar"}})
    files = simulate_demos.run({}, params)["demo_logs"]
    assert set(files) == {"wall.mcap", "rule.mcap", "demos.json"}
    report = ingest_scans(files["wall.mcap"], tmp_path / "wall.parquet", odom_topic="/odom",
                          progress=False)
    assert report["n_scans"] == 200 and report["n_beams"] == 683
    scalars, ranges = read_scan_table(tmp_path / "wall.parquet")
    assert (scalars["cmd_source"] == "cmd_vel").all()  # every scan paired with its command
    assert np.isfinite(ranges).any() and np.nanmax(ranges[np.isfinite(ranges)]) <= 4.0
    assert scalars["v"].abs().max() > 0.05  # the demonstrator drove
    rule = ingest_scans(files["rule.mcap"], tmp_path / "rule.parquet", odom_topic="/odom",
                        progress=False)
    assert rule["n_beams"] == 24
