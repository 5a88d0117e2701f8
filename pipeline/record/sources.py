"""Every kind of log the pipeline has, as a :class:`~pipeline.record.log.ScanLog`.

Real logs come from their scan tables (``ingest_mcap``) and danger tables (``label_danger``):
the recorded states ARE the labeller's. Simulated logs (demonstrations, closed-loop runs) come
from their MCAP files through the same ingest, with the true pose (``/ground_truth``), the
scenario's geometry, and states from the same labeller. The UCI log is a 24-sonar ring at 9 Hz
with no poses.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.features.danger import DangerParams
from pipeline.record.closed_loop import mover_positions, path_movers
from pipeline.record.log import DEFAULT_DANGER, ScanLog, label_states
from pipeline.sim.geometry import colour_id
from pipeline.sim.scenario import Scenario

GEOMETRY = ("angle_min", "angle_increment", "range_min", "range_max")
LASER_POSE = ("laser_x", "laser_y", "laser_yaw")


def _geometry(name: str, scalars: pd.DataFrame) -> tuple[float, float, float, float]:
    distinct = scalars[list(GEOMETRY)].drop_duplicates()
    if len(distinct) != 1:
        raise ValueError(f"{name}: the scan geometry changes within the scan table "
                         f"({len(distinct)} geometries); ingest keeps one: re-ingest the log")
    return tuple(float(v) for v in distinct.iloc[0])


def _laser_pose(scalars: pd.DataFrame) -> tuple[float, float, float]:
    if not set(LASER_POSE) <= set(scalars.columns) or len(scalars) == 0:
        return 0.0, 0.0, 0.0
    values = [float(scalars[c].iloc[0]) for c in LASER_POSE]
    return tuple(0.0 if math.isnan(v) else v for v in values)


def from_scan_table(name: str, scalars: pd.DataFrame, ranges: np.ndarray,
                    danger: pd.DataFrame | None = None, report: Mapping | None = None,
                    params: DangerParams = DEFAULT_DANGER, kind: str = "real") -> ScanLog:
    """A real log: scans on log time, logged poses and velocities where paired, danger states
    from ``danger`` (the label_danger table of the same scans) or labelled here."""
    if len(scalars) == 0:
        raise ValueError(f"{name}: the scan table has no scans")
    angle_min, increment, range_min, range_max = _geometry(name, scalars)
    lx, ly, yaw = _laser_pose(scalars)
    angles = angle_min + yaw + increment * np.arange(ranges.shape[1])
    poses = scalars[["x", "y", "theta"]].to_numpy(np.float64) if {"x", "y", "theta"} <= set(
        scalars.columns) else None
    notes = []
    if poses is None or not np.isfinite(poses).all(axis=1).any():
        poses = None
        notes.append("no poses in this log: ego views only, no map and no trajectory")
    elif not np.isfinite(poses).all(axis=1).all():
        missing = int((~np.isfinite(poses).all(axis=1)).sum())
        notes.append(f"{missing} scans have no pose within the pairing tolerance: left out of "
                     "the map and the trajectory")
    skipped = list((report or {}).get("skipped_scans") or [])
    if skipped:
        seqs = ", ".join(str(s.get("sequence")) for s in skipped[:20])
        more = f" (+{len(skipped) - 20} more)" if len(skipped) > 20 else ""
        notes.append(f"ingest skipped {len(skipped)} scans (sequence numbers {seqs}{more}): "
                     f"{skipped[0].get('reason', 'geometry change')}; recorded: the scans "
                     "ingest keeps")
    log = ScanLog(name=name, kind=kind, t=scalars["t"].to_numpy(np.float64), ranges=ranges,
                  angles=angles, range_min=range_min, range_max=range_max, laser_xy=(lx, ly),
                  laser_yaw=yaw,
                  log_time_ns=scalars["log_time_ns"].to_numpy(np.int64), poses=poses,
                  v=_column(scalars, "v"), omega=_column(scalars, "omega"), notes=notes)
    if danger is not None:
        if len(danger) != log.n:
            raise ValueError(f"{name}: the danger table has {len(danger)} rows for {log.n} scans")
        log.states = {"left": danger["left_state"].to_numpy(np.int8),
                      "right": danger["right_state"].to_numpy(np.int8),
                      "fused": danger["state"].to_numpy(np.int8)}
    else:
        log.states = label_states(log, params)
    return log


def _column(table: pd.DataFrame, key: str) -> np.ndarray | None:
    if key not in table.columns:
        return None
    values = table[key].to_numpy(np.float64)
    return values if np.isfinite(values).any() else None


def read_log(path: str | Path, *, odom_topic: str | None = None,
             params: DangerParams = DEFAULT_DANGER) -> ScanLog:
    """Any MCAP log, ingested as the pipeline does (``ingest_scans``)."""
    from pipeline.io.mcap_reader import ingest_scans, read_scan_table

    path = Path(path)
    with tempfile.TemporaryDirectory(prefix="record.") as tmp:
        table = Path(tmp) / "scans.parquet"
        report = ingest_scans(path, table, odom_topic=odom_topic, progress=False)
        scalars, ranges = read_scan_table(table)
    return from_scan_table(path.stem, scalars, ranges, report=report, params=params)


def simulated(log: ScanLog, scenario: Scenario, robot_radius: float,
              dt: float | None = None) -> ScanLog:
    """Mark a log read from a simulated run's MCAP as simulated: step and sim time timelines,
    the scenario's world, its scripted movers' positions, its route."""
    log.kind = "sim"
    log.step = np.arange(log.n) if dt is None else np.rint(log.t / dt).astype(np.int64)
    log.scene = scenario.scene
    log.route = scenario.route
    log.robot_radius = robot_radius
    paths = path_movers(scenario)
    if paths:
        log.movers = mover_positions(scenario, log.t)
        log.mover_colours = np.array([colour_id(m.colour) for m in paths], dtype=np.int64)
    if len(paths) < len(scenario.movers):
        log.notes.append(f"{len(scenario.movers) - len(paths)} random walkers of the scenario "
                         "are not in the log (their paths are drawn in the run): not shown")
    return log


def read_sim_log(path: str | Path, scenario: Scenario, robot_radius: float,
                 dt: float | None = None, params: DangerParams = DEFAULT_DANGER) -> ScanLog:
    """A simulated run's MCAP (pipeline.sim.recording): true poses from /ground_truth."""
    log = read_log(path, odom_topic="/ground_truth", params=params)
    return simulated(log, scenario, robot_radius, dt)


def uci_log(readings: pd.DataFrame, belief: np.ndarray | None = None,
            classes: Sequence[str] = (), dt: float = 1 / 9, name: str = "uci_sensor_readings_24",
            params: DangerParams = DEFAULT_DANGER) -> ScanLog:
    """The UCI log: sonars S1 (behind) .. S24 anticlockwise, 15 degrees apart, S13 ahead; the
    action taken per sample; ``belief`` (N, A) the Bayesian network's P(action | readings)."""
    sonars = [f"S{i}" for i in range(1, 25)]
    ranges = readings[sonars].to_numpy(np.float32)
    angles = (np.arange(24) - 12) * (2 * np.pi / 24)
    log = ScanLog(name=name, kind="uci", t=np.arange(len(readings)) * dt, ranges=ranges,
                  angles=angles, range_min=0.0, range_max=5.0,
                  step=readings["sample"].to_numpy(np.int64) if "sample" in readings else None,
                  notes=["no poses in this log: ego views only, no map and no trajectory",
                         "5.0 m is the sonar's no-echo reading (shown as a reading at 5 m)"])
    log.labels["action"] = [str(a) for a in readings["action"]]
    if belief is not None:
        for j, action in enumerate(classes):
            log.series[f"belief/{action}"] = np.asarray(belief)[:, j]
    log.states = label_states(log, params)
    return log
