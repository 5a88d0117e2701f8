"""Benchmark: an inspection recording written columnar (ours) vs the same content row by row.

``rerun_record_10min_360beam`` — a 10-minute log at 10 Hz of a 360-beam laser (6,000 scans, a
robot driving loops in the UCI-like room, ranges cast from the scenario): everything the record
stage writes except the occupancy grid (robot, heading, scan points in the world and robot
frames coloured by danger band, invalid readings, the point of view every 10th scan, the three
safety-state timelines, text events at changes, v and ω). Ours: ``write_log_rrd`` (one
``send_columns`` per entity and column set). Reference: the same entities and values with one
``rr.log`` per entity per scan (``set_time`` each scan), measured in the same run. Target:
ours <= 2 s and >= 5x faster.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from bench.timing import best_of_wall_and_cpu
from pipeline.record.log import (
    BAND_TABLE,
    STATE_LABELS,
    ScanLog,
    beam_bands,
    invalid_readings,
    label_states,
    state_changes,
)
from pipeline.sim import load_scenario
from pipeline.sim.geometry import cast_rays_numpy, unit_directions
from pipeline.viz.log_rrd import Detail, write_log_rrd

N_SCANS, RATE_HZ, N_BEAMS = 6000, 10.0, 360


def bench_log() -> ScanLog:
    """Loops round the middle of the UCI-like room, scanned from the scenario geometry."""
    scenario = load_scenario("uci_room")
    t = np.arange(N_SCANS) / RATE_HZ
    phase = 2 * np.pi * t / 40.0  # a 40 s loop
    poses = np.column_stack([3.0 + 1.8 * np.cos(phase), 1.7 + 0.9 * np.sin(phase),
                             phase + np.pi / 2])
    angles = np.radians(np.arange(N_BEAMS, dtype=np.float64))
    ranges = np.empty((N_SCANS, N_BEAMS), np.float32)
    for lo in range(0, N_SCANS, 250):
        p = poses[lo:lo + 250]
        r, _ = cast_rays_numpy(p[:, None, :2], unit_directions(p[:, 2:3] + angles), scenario.scene,
                               3.5)
        ranges[lo:lo + 250] = r
    ranges[::37, ::11] = np.nan  # some invalid readings
    v = np.full(N_SCANS, 2 * np.pi * 1.35 / 40.0)
    log = ScanLog(name="bench", kind="sim", t=t, ranges=ranges, angles=angles, range_min=0.12,
                  range_max=3.5, step=np.arange(N_SCANS), poses=poses, v=v,
                  omega=np.full(N_SCANS, 2 * np.pi / 40.0), scene=scenario.scene)
    log.states = label_states(log)
    return log


def row_by_row(path: Path, log: ScanLog, pov_every: int) -> None:
    """The reference: the same content, one ``rr.log`` per entity per scan."""
    import rerun as rr

    from pipeline.sim.camera import ColumnCamera
    from pipeline.viz.log_rrd import STRIP_ROWS, _column_beams

    camera = ColumnCamera()
    rec = rr.RecordingStream("bench-row-by-row")
    rec.save(str(path))
    bands = beam_bands(log)
    colours = BAND_TABLE[bands]
    bad = invalid_readings(log)
    valid = np.isfinite(log.ranges) & ~bad
    cos, sin = np.cos(log.angles), np.sin(log.angles)
    beams = _column_beams(log, camera)
    changes = {side: set(state_changes(s).tolist()) for side, s in log.states.items()}
    for k in range(log.n):
        rec.set_time("step", sequence=int(log.step[k]))
        rec.set_time("sim_time", duration=float(log.t[k]))
        x, y, th = log.poses[k]
        rec.log("world/robot", rr.Points2D([[x, y]], radii=log.robot_radius))
        rec.log("world/heading", rr.Arrows2D(origins=[[x, y]],
                                             vectors=[[np.cos(th) * 0.58, np.sin(th) * 0.58]]))
        r = log.ranges[k][valid[k]]
        ego = np.column_stack([r * cos[valid[k]], r * sin[valid[k]]])
        world = np.column_stack([x + np.cos(th) * ego[:, 0] - np.sin(th) * ego[:, 1],
                                 y + np.sin(th) * ego[:, 0] + np.cos(th) * ego[:, 1]])
        rec.log("ego/scan", rr.Points2D(ego, colors=colours[k][valid[k]]))
        rec.log("world/scan", rr.Points2D(world, colors=colours[k][valid[k]]))
        if bad[k].any():
            rec.log("ego/invalid", rr.Points2D(0.15 * np.column_stack([cos[bad[k]],
                                                                       sin[bad[k]]])))
        if k % pov_every == 0:
            image, _, _ = camera.image(log.scene, log.poses[k])
            strip = np.repeat(BAND_TABLE[bands[k, beams]][None], STRIP_ROWS, axis=0)
            rec.log("pov/image", rr.Image(np.vstack([image, strip])))
        for side, states in log.states.items():
            if k in changes[side]:
                rec.log(f"state/{side}", rr.StateChange(state=STATE_LABELS[int(states[k])]))
                rec.log("events", rr.TextLog(f"{side}: {STATE_LABELS[int(states[k])]}"))
        rec.log("commands/v", rr.Scalars(float(log.v[k])))
        rec.log("commands/omega", rr.Scalars(float(log.omega[k])))
    rec.flush()
    rec.disconnect()


def run() -> list[dict]:
    log = bench_log()
    detail = Detail(scan_every=1, pov_every=10)
    with tempfile.TemporaryDirectory() as tmp:
        ours = best_of_wall_and_cpu(
            lambda: write_log_rrd(Path(tmp) / "ours.rrd", log, None, detail), 3)
        reference = best_of_wall_and_cpu(
            lambda: row_by_row(Path(tmp) / "rows.rrd", log, 10), 2)
    what = ("10-min 10 Hz 360-beam log recorded (no grid): send_columns vs rr.log per row, "
            "same content; target <= 2 s and >= 5x")
    return [{"name": "rerun_record_10min_360beam", "what": what + " (wall time)",
             "ours": ours[0], "reference": reference[0], "unit": "s",
             "ratio": reference[0] / ours[0]},
            {"name": "rerun_record_10min_360beam_cpu", "what": what + " (CPU time: steadier "
             "on a shared machine)", "ours": ours[1], "reference": reference[1], "unit": "s",
             "ratio": reference[1] / ours[1]}]


if __name__ == "__main__":
    for entry in run():
        print(entry)
