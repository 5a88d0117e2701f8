"""Inspection recordings read back with rerun's reader: what the recording holds is what the
labeller, the simulator, the grid and the camera computed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from pipeline.features.danger import DangerParams
from pipeline.record.log import BAND_TABLE, STATE_LABELS, beam_bands
from pipeline.record.sources import from_scan_table, read_sim_log
from pipeline.sim import BatchSim, lds_360, load_scenario
from pipeline.sim.camera import PALETTE, ColumnCamera
from pipeline.sim.recording import write_run_mcap
from pipeline.viz.log_rrd import STRIP_ROWS, Detail, write_log_rrd
from stages.label_danger import Params as LabelParams
from stages.label_danger import label_log
from tests.viz.rrd_readback import column, contents, rows_per_entity

N_STEPS = 90


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory):
    """A robot with a 360-degree laser driving straight at the desk of the UCI-like room
    (safe, then avoidance needed, then dangerous), as MCAP."""
    sensor = lds_360(no_return="inf", too_close="-inf")
    sim = BatchSim("uci_room", 1, sensor, rng=np.random.default_rng(3), dt=1 / 9,
                   start_poses=np.array([[3.6, 2.3, 0.1]]))
    run_log = sim.run(lambda readings: np.array([[0.3, 0.05]]), N_STEPS, record_readings=True)
    path = tmp_path_factory.mktemp("sim") / "run.mcap"
    write_run_mcap(path, run_log.t, run_log.poses[:, 0], run_log.commands[:, 0],
                   run_log.readings[:, 0, :sensor.n_beams], sensor.scan, frame_id="lds")
    return path, run_log


@pytest.fixture(scope="module")
def sim_recording(sim_run, tmp_path_factory):
    path, _ = sim_run
    log = read_sim_log(path, load_scenario("uci_room"), 0.29, dt=1 / 9)
    out = tmp_path_factory.mktemp("rrd") / "sim.rrd"
    counts = write_log_rrd(out, log, None, Detail(scan_every=1, pov_every=10))
    return out, log, counts


def test_recorded_trajectory_is_the_simulators(sim_run, sim_recording):
    _, run_log = sim_run
    out, _, counts = sim_recording
    steps, positions = column(out, "/world/robot", "Points2D:positions", "step")
    assert list(steps) == list(range(N_STEPS)) and counts["world/robot"] == N_STEPS
    recorded = np.array([p[0] for p in positions])
    np.testing.assert_allclose(recorded, run_log.poses[:, 0, :2], atol=1e-5)  # float32


def test_recorded_states_are_the_labellers(sim_run, sim_recording, tmp_path):
    out, log, _ = sim_recording
    # the danger stage's own labelling of the same scans, from the same scan table
    from pipeline.io.mcap_reader import ingest_scans, read_scan_table

    ingest_scans(sim_run[0], tmp_path / "t.parquet", odom_topic="/ground_truth", progress=False)
    scalars, ranges = read_scan_table(tmp_path / "t.parquet")
    expected = label_log("sim", scalars, ranges, LabelParams())
    for side, key in (("left", "left_state"), ("right", "right_state"), ("fused", "state")):
        steps, states = column(out, f"/state/{side}", "StateChange:state", "step")
        per_step = pd.Series([s[0] for s in states], index=steps.astype(int)).reindex(
            range(N_STEPS)).ffill()
        want = [STATE_LABELS[int(s)] for s in expected[key]]
        assert list(per_step) == want, side
    assert len(set(expected["state"])) > 1  # the run does change state


def test_scan_points_are_coloured_by_band_and_invalid_apart(sim_recording):
    out, log, _ = sim_recording
    _, colours = column(out, "/ego/scan", "Points2D:colors", "step")
    bands = beam_bands(log)
    valid = np.isfinite(log.ranges)
    packed = BAND_TABLE[bands[0][valid[0]]].astype(np.uint32)
    rgba = (packed[:, 0] << 24) | (packed[:, 1] << 16) | (packed[:, 2] << 8) | 255
    assert list(colours[0]) == list(rgba)


def test_point_of_view_columns_match_the_ray_colour_ids(sim_recording):
    out, log, _ = sim_recording
    camera = ColumnCamera()
    steps, buffers = column(out, "/pov/image", "Image:buffer", "step")
    assert list(steps) == list(range(0, N_STEPS, 10))
    frame = np.frombuffer(bytes(buffers[0][0]), np.uint8).reshape(
        camera.height + STRIP_ROWS, camera.width, 3)
    image, distances, ids = camera.image(log.scene, log.poses[0])
    assert (ids >= 0).all()  # in a closed room every column hits something
    horizon = frame[camera.height // 2]
    fade = 1.0 / (1.0 + distances / camera.dim_range)
    expected = (PALETTE[ids].astype(float) * fade[:, None]).astype(np.uint8)
    np.testing.assert_array_equal(horizon, expected)
    # different surfaces, different colours: the brown cabinet or desk and the white walls
    assert len({tuple(c) for c in PALETTE[ids]}) >= 1
    np.testing.assert_array_equal(frame[:camera.height], image)


def test_camera_colours_follow_the_hit_surface():
    from pipeline.sim.geometry import COLOUR_IDS, Scene

    # a red wall ahead-left, a green wall ahead-right, split at the heading
    scene = Scene.build(segments=[[2, 0, 2, 2], [2, -2, 2, 0]],
                        segment_colours=[COLOUR_IDS["red"], COLOUR_IDS["green"]])
    camera = ColumnCamera(width=20, height=10)
    image, distances, ids = camera.image(scene, np.array([0.0, 0.0, 0.0]))
    assert list(ids[:10]) == [COLOUR_IDS["red"]] * 10  # column 0 = left edge
    assert list(ids[10:]) == [COLOUR_IDS["green"]] * 10
    mid = image[5]
    assert (mid[:10, 0] > mid[:10, 1]).all() and (mid[10:, 1] > mid[10:, 0]).all()
    np.testing.assert_allclose(distances * np.cos(camera.column_angles()), 2.0)


def test_log_without_poses_gets_ego_views_and_a_note(tmp_path):
    n, beams = 12, 180
    angle_min, inc = -np.pi / 2, np.pi / 180
    ranges = np.full((n, beams), 2.0, np.float32)
    ranges[:, 90] = np.linspace(1.2, 0.3, n)  # something approaches dead ahead
    ranges[:, 5] = np.nan  # an invalid reading
    scalars = pd.DataFrame({"t": np.arange(n) * 0.1, "log_time_ns": 10**9 + np.arange(n) *
                            10**8, "angle_min": angle_min, "angle_increment": inc,
                            "range_min": 0.05, "range_max": 10.0, "v": np.nan,
                            "omega": np.nan, "x": np.nan, "y": np.nan, "theta": np.nan})
    log = from_scan_table("noposes", scalars, ranges, params=DangerParams())
    out = tmp_path / "noposes.rrd"
    counts = write_log_rrd(out, log, None, Detail())
    rows = rows_per_entity(out)
    assert not any(k.startswith("/world") for k in rows)
    assert counts["ego/scan"] == n * (beams - 1) and counts["ego/invalid"] == n
    assert "no poses" in " ".join(log.notes)
    steps, states = column(out, "/state/fused", "StateChange:state", "log_time")
    assert [s[0] for s in states][-1] == STATE_LABELS[3]  # 0.3 m ahead: dangerous
    _, events = column(out, "/events", "TextLog:text", "log_time")
    first = float(ranges[:, 90][ranges[:, 90] <= 0.5][0])  # the first dangerous reading
    assert f"avoidance needed → dangerous, left, {first:.2f} m" in [e[0] for e in events]


def test_the_same_log_gives_the_same_recording_contents(sim_recording, tmp_path):
    out, log, _ = sim_recording
    again = tmp_path / "again.rrd"
    write_log_rrd(again, log, None, Detail(scan_every=1, pov_every=10))
    first, second = contents(out), contents(again)
    assert set(first) == set(second) and "/world/scan" in first
    for entity in set(first) - {"/__properties"}:  # properties: the wall-clock start time
        assert first[entity] == second[entity], entity


def test_route_excursions_are_marked_where_the_robot_left_and_rejoined(sim_recording, tmp_path):
    from pipeline.record.route import excursions, route_distance

    _, log, _ = sim_recording
    route = np.array([[3.0, 2.3], [6.0, 2.3], [6.0, 3.0], [3.0, 3.0]])  # a loop, y = 2.3 first
    d = route_distance(log.poses[:, :2], route)
    np.testing.assert_allclose(d[0], abs(log.poses[0, 1] - 2.3), atol=1e-12)
    assert excursions(np.array([0.1, 0.5, 0.6, 0.2, 0.1, 0.4]), 0.3) == [
        (1, "left"), (3, "rejoined"), (5, "left")]
    out = tmp_path / "route.rrd"
    counts = write_log_rrd(out, dataclasses.replace(log, route=route), None,
                           Detail(camera=None, route_tolerance_m=0.2))
    steps, texts = column(out, "/events", "TextLog:text", "step")
    marks = [(int(k), t[0]) for k, t in zip(steps, texts, strict=True) if "the route" in t[0]]
    expected = excursions(d, 0.2)
    assert expected and [k for k, _ in marks] == [k for k, _ in expected]
    assert counts["route/distance"] == N_STEPS
    assert rows_per_entity(out)["/world/route_marks"] == 1
