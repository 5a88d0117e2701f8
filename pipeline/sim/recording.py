"""Save a simulated run as a ROS 2 MCAP log, so it goes through the same ingest as real logs.

Topics: ``/scan`` (sensor_msgs/LaserScan; a sonar ring too, as an n-beam scan), ``/cmd_vel``
(geometry_msgs/Twist), ``/odom`` (nav_msgs/Odometry: the robot's own pose estimate and wheel
velocity) and ``/ground_truth`` (nav_msgs/Odometry: the true pose and its velocity).

Timing: step k's messages are stamped t_k. The command decided on scan k, the odometry and the
ground truth are logged at t_k; the scan is logged ``scan_latency_s`` later (as a receiver would
log it). A reader pairing each scan with the latest earlier command and pose (``ingest_scans``)
therefore pairs scan k with command k and pose k, in any reader, whatever it does with equal
log times. Log time = ``start_ns`` + t_k in ns (t is simulation time, s, usually from 0).
Two topics carry Odometry, so ingest with ``odom_topic="/odom"`` (or ``"/ground_truth"``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.io.mcap_writer import RosMcapWriter

TOPICS = {"scan": "/scan", "cmd": "/cmd_vel", "odom": "/odom", "ground_truth": "/ground_truth"}
_GEOMETRY_KEYS = ("angle_min", "angle_increment", "range_min", "range_max")


def sonar_ring_geometry(n_sensors: int = 24, range_min: float = 0.0, range_max: float = 5.0
                        ) -> dict[str, float]:
    """The UCI-style ring (sensor 1 behind, numbered anticlockwise) as scan geometry."""
    return {"angle_min": -math.pi, "angle_increment": 2 * math.pi / n_sensors,
            "range_min": range_min, "range_max": range_max}


def body_velocities(t: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """(v, omega) over [t_k, t_{k+1}) from consecutive poses, exact for a constant-curvature
    arc (the chord lies along the mid heading and is 2 sin(h) / (2 h) of the arc, h half the
    turn); the last step repeats the one before, a single pose gives zeros."""
    n = len(t)
    out = np.zeros((n, 2))
    if n < 2:
        return out
    dt = np.diff(t)
    dtheta = (np.diff(poses[:, 2]) + math.pi) % (2 * math.pi) - math.pi
    half = dtheta / 2
    heading = poses[:-1, 2] + half
    d = np.diff(poses[:, :2], axis=0)
    chord = d[:, 0] * np.cos(heading) + d[:, 1] * np.sin(heading)
    out[:-1, 0] = chord / np.sinc(half / math.pi) / dt  # np.sinc(x) = sin(pi x) / (pi x)
    out[:-1, 1] = dtheta / dt
    out[-1] = out[-2]
    return out


def write_run_mcap(path: str | Path, t: Any, poses: Any, commands: Any, ranges: Any,
                   scan_geometry: Mapping[str, float] | Any, frame_id: str = "base_scan", *,
                   odom_poses: Any = None, intensities: Any = None, start_ns: int = 0,
                   scan_latency_s: float = 1e-3, odom_frame: str = "odom",
                   world_frame: str = "map", base_frame: str = "base_link",
                   compression: str | None = "zstd") -> dict[str, Any]:
    """Write one robot's run of T steps: t (T,) s increasing, poses (T, 3) true (x, y, theta),
    commands (T, 2) (v, omega), ranges (T, n_beams) m (inf = no return), ``scan_geometry`` with
    angle_min, angle_increment, range_min, range_max (optional time_increment, scan_time;
    default 0 and the median step): a dict, or an object with those attributes.
    ``odom_poses`` (T, 3): the robot's odometry estimate (default: the true poses); /odom
    carries the commanded velocity (ideal wheels), /ground_truth the velocity of the true
    motion. ``intensities`` (T, n_beams), e.g. colour ids, optional.

    Returns {path, n_steps, n_beams, counts per topic, start_ns, end_ns, topics}.
    """
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1 or len(t) == 0:
        raise ValueError(f"t must be a non-empty 1-D array, got shape {t.shape}")
    n = len(t)
    poses = _shaped("poses", poses, (n, 3))
    commands = _shaped("commands", commands, (n, 2))
    odom_poses = poses if odom_poses is None else _shaped("odom_poses", odom_poses, (n, 3))
    ranges = np.asarray(ranges, dtype=np.float32)
    if ranges.ndim != 2 or ranges.shape[0] != n or ranges.shape[1] == 0:
        raise ValueError(f"ranges must have shape ({n}, n_beams), got {ranges.shape}")
    n_beams = ranges.shape[1]
    if intensities is not None:
        intensities = np.asarray(intensities, dtype=np.float32)
        if intensities.shape != ranges.shape:
            raise ValueError(f"intensities shape {intensities.shape} differs from ranges "
                             f"{ranges.shape}")
    dt = np.diff(t)
    geometry = _scan_geometry(scan_geometry, n_beams, np.median(dt) if len(dt) else 0.0)

    stamps = start_ns + np.round(t * 1e9).astype(np.int64)
    latency_ns = round(scan_latency_s * 1e9)
    if latency_ns < 1:
        raise ValueError(f"scan_latency_s must be >= 1 ns, got {scan_latency_s}")
    if np.any(np.diff(stamps) <= latency_ns):
        k = int(np.argmax(np.diff(stamps) <= latency_ns))
        raise ValueError(f"steps must be more than scan_latency_s = {scan_latency_s} s apart "
                         f"(and increasing): t[{k}] = {t[k]}, t[{k + 1}] = {t[k + 1]}")
    if stamps[0] < 0:
        raise ValueError(f"log times must be >= 0: t[0] = {t[0]} s with start_ns {start_ns}")
    true_velocity = body_velocities(t, poses)

    with RosMcapWriter(path, compression=compression) as writer:
        for k in range(n):
            stamp = int(stamps[k])
            v, omega = float(commands[k, 0]), float(commands[k, 1])
            writer.write_twist(TOPICS["cmd"], stamp, v, omega)
            x, y, theta = (float(a) for a in odom_poses[k])
            writer.write_odometry(TOPICS["odom"], stamp, stamp_ns=stamp, frame_id=odom_frame,
                                  child_frame_id=base_frame, x=x, y=y, theta=theta, v=v,
                                  omega=omega)
            x, y, theta = (float(a) for a in poses[k])
            writer.write_odometry(TOPICS["ground_truth"], stamp, stamp_ns=stamp,
                                  frame_id=world_frame, child_frame_id=base_frame, x=x, y=y,
                                  theta=theta, v=float(true_velocity[k, 0]),
                                  omega=float(true_velocity[k, 1]))
            writer.write_scan(TOPICS["scan"], stamp + latency_ns, stamp_ns=stamp,
                              frame_id=frame_id, ranges=ranges[k],
                              intensities=() if intensities is None else intensities[k],
                              **geometry)
        counts = dict(writer.counts)
        start, end = writer.start_ns, writer.end_ns
    return {"path": str(path), "n_steps": n, "n_beams": n_beams, "counts": counts,
            "start_ns": start, "end_ns": end, "topics": dict(TOPICS),
            "scan_latency_ns": latency_ns}


def _scan_geometry(given: Any, n_beams: int, scan_time: float) -> dict[str, float]:
    """LaserScan fields from a mapping or an object with the same attributes (the simulator's
    ``ScanGeometry``); other keys are ignored, angle_max follows from the beam count."""
    get = given.get if isinstance(given, Mapping) else (lambda k, d=None: getattr(given, k, d))
    missing = [k for k in _GEOMETRY_KEYS if get(k) is None]
    if missing:
        have = sorted(given) if isinstance(given, Mapping) else type(given).__name__
        raise ValueError(f"scan_geometry lacks {missing} (has {have})")
    geometry = {k: float(get(k)) for k in _GEOMETRY_KEYS}
    geometry["angle_max"] = geometry["angle_min"] + (n_beams - 1) * geometry["angle_increment"]
    geometry["time_increment"] = float(get("time_increment", 0.0))
    geometry["scan_time"] = float(get("scan_time", scan_time))
    return geometry


def _shaped(name: str, value: Any, shape: tuple[int, int]) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    return array
