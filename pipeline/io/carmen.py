"""Convert CARMEN robot logs (``.clf``/``.log``, plain, ``.bz2`` or ``.gz``) to ROS 2 MCAP.

The lines are parsed by :mod:`pipeline.io.carmen_lines` (CARMEN's own field definitions). What
each kind becomes, with the evidence for each convention:

* Lasers -> ``sensor_msgs/msg/LaserScan``. The front laser (FLASER, else ROBOTLASER1, else
  RAWLASER1: the first of these the log has) is ``/scan`` in frame ``laser``; the rear laser
  (RLASER, else ROBOTLASER2, else RAWLASER2) ``/rear_scan`` in ``rear_laser``; any further kind
  of the same laser gets its own topic (``/robotlaser1/scan`` ...) so no scan is written twice
  to one topic; RAWLASER3/4 are ``/rawlaser3/scan`` (``laser3``) and ``/rawlaser4/scan``.
* Beam angles of old lines (FLASER, RLASER log no configuration). CARMEN's reader
  (``carmen_laser_guess_angle_increment`` in ``src/logger/readlog.c``) puts the first beam at
  -pi/2 (right; beams run right to left) and, for 180 or 181 beams, 1 degree apart: for 180
  beams the field of view is 179 degrees ("last beam ignored"). So ``angle_increment`` is
  pi/180 for n = 180 or 181, else as CARMEN guesses, and ``angle_max = angle_min + (n - 1) *
  angle_increment``. New lines (RAWLASER, ROBOTLASER) log ``start_angle`` and
  ``angular_resolution``, used as logged; their ``remission values`` become ``intensities``
  when there is one per beam.
* No return. A SICK reports "nothing within range" as one fixed value. New lines log
  ``maximum_range``: readings >= it become +inf (REP 117) and ``range_max`` is it. Old lines
  do not; both bundled logs show the value as a spike at the top of the histogram: Intel 81.83 m
  (68,313 readings, 2.8 %; next largest 26.37 m, once), ACES 50.00 m (11,139, 0.8 %). ``auto``
  takes the largest reading of a kind as this code when it holds >= 0.1 % of the kind's
  readings and is >= 10 times as frequent as the next value (centimetre bins). ``range_min`` is
  0, as CARMEN logs no minimum; ``scan_time`` and ``time_increment`` are 0 (not logged).
* Laser mounting -> ``/tf_static`` (``tf2_msgs/msg/TFMessage``, base_link -> laser frame, once,
  at the log's first time stamp). FLASER/RLASER/ROBOTLASER lines log the laser's pose and the
  robot's pose in the same frame, so the laser's pose relative to the robot is
  ``inverse(robot pose) * laser pose`` (as CARMEN's tools compute ``laser_offset``); the
  median over a frame's lines is written and its largest deviation reported (a laser pose that
  is a corrected estimate, not odometry plus a mounting, shows up there). In both bundled logs
  it is exactly zero. RAWLASER lines carry no pose: no transform.
* Odometry -> ``/odom`` (``nav_msgs/msg/Odometry``): ODOM lines; in a log without them, the
  robot pose of the front laser's lines (ROBOTLASER1's ``robot_pose``, FLASER's ``odom_*``).
  Twists: the logged ``tv``/``rv`` when any is non-zero. In both bundled logs they are all zero,
  so twists come from the poses: v = displacement projected on the mean heading / dt,
  omega = wrapped dtheta / dt, each pose differenced against the latest earlier one at least
  ``velocity_window_s`` (0.5 s) older: Intel's time stamps are arrival times in bursts (median
  ODOM dt 0.9 ms; 602 go backwards), where successive-pose differences give median speeds of
  2 m/s and peaks of 800 m/s. ``velocity_window_s=0`` gives plain successive-pose differences.
  A record whose time stamp is not after its predecessor's gets the previous velocity (warned,
  counted); records in the log's first ``velocity_window_s`` get 0.
* TRUEPOS -> ``/truepos`` (``geometry_msgs/msg/PoseStamped``, frame ``map``): the simulator's
  true pose.

Every other line kind is counted and reported by name with the reason it is skipped. An import
that would write no message at all, or no scan where the log holds laser data this converter
does not read, raises ``EmptyImportError`` (bad input) and leaves no output file.
"""

from __future__ import annotations

import math
import time
import warnings
from collections import Counter, deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from pipeline.io.carmen_lines import (
    CARMEN_SUFFIXES,
    OLD_LASERS,
    RAW_LASERS,
    READ_KINDS,
    ROBOT_LASERS,
    UNREAD_SCAN_KINDS,
    UNREAD_SENSOR_KINDS,
    CarmenFormatError,
    LaserRecord,
    OdomRecord,
    TruePosRecord,
    iter_carmen,
    looks_like_carmen,
    skip_reason,
)
from pipeline.io.errors import EmptyImportError
from pipeline.io.mcap_writer import RosMcapWriter

__all__ = ["CARMEN_SUFFIXES", "CarmenFormatError", "LaserRecord", "OdomRecord", "PoseVelocity",
           "TruePosRecord", "angle_increment", "convert_carmen", "iter_carmen",
           "looks_like_carmen", "scan_range_stats", "survey"]

ANGLE_MIN = -math.pi / 2
SCAN_TOPIC, ODOM_TOPIC, TF_STATIC_TOPIC, TRUEPOS_TOPIC = "/scan", "/odom", "/tf_static", "/truepos"
LASER_FRAME, ODOM_FRAME, BASE_FRAME, MAP_FRAME = "laser", "odom", "base_link", "map"
#: (kinds in order of preference, topic of the first present, frame) per physical laser.
LASER_GROUPS = ((("FLASER", "ROBOTLASER1", "RAWLASER1"), SCAN_TOPIC, LASER_FRAME),
                (("RLASER", "ROBOTLASER2", "RAWLASER2"), "/rear_scan", "rear_laser"),
                (("RAWLASER3",), "/rawlaser3/scan", "laser3"),
                (("RAWLASER4",), "/rawlaser4/scan", "laser4"))
LASER_KINDS = (*OLD_LASERS, *RAW_LASERS, *ROBOT_LASERS)


def angle_increment(n_beams: int) -> float:
    """Beam spacing as CARMEN guesses it for old-style FLASER lines (see the module docstring)."""
    if n_beams in (180, 181):
        return math.pi / 180
    if n_beams in (360, 361):
        return math.pi / 360
    if n_beams in (400, 401):
        return math.pi / 720
    return math.pi / max(n_beams - 1, 1)


def laser_topics(lines: Counter[str]) -> dict[str, tuple[str, str]]:
    """kind -> (topic, frame) for the laser kinds present in a log (see the module docstring)."""
    plan: dict[str, tuple[str, str]] = {}
    for kinds, topic, frame in LASER_GROUPS:
        present = [k for k in kinds if lines.get(k)]
        for i, kind in enumerate(present):
            plan[kind] = (topic if i == 0 else f"/{kind.lower()}/scan", frame)
    return plan


@dataclass
class RangeStats:
    readings: int
    max_reading: float
    top_count: int  # readings in the top centimetre bin
    next_count: int  # readings in the next occupied bin below it
    no_return: float | None  # the detected "no return" value, if any


class _Histogram:
    def __init__(self) -> None:
        self.hist = np.zeros(0, dtype=np.int64)
        self.largest = -math.inf

    def add(self, ranges: np.ndarray) -> None:
        bins = np.minimum(np.rint(ranges * 100), 100_000).astype(np.int64)
        counts = np.bincount(bins, minlength=len(self.hist))
        counts[:len(self.hist)] += self.hist
        self.hist = counts
        self.largest = max(self.largest, float(ranges.max()))

    def stats(self) -> RangeStats:
        occupied = np.flatnonzero(self.hist)
        total = int(self.hist.sum())
        if not total:
            return RangeStats(0, math.nan, 0, 0, None)
        top = int(self.hist[occupied[-1]])
        below = int(self.hist[occupied[-2]]) if len(occupied) > 1 else 0
        spike = top >= max(2, 0.001 * total) and top >= 10 * below
        return RangeStats(total, self.largest, top, below, self.largest if spike else None)


@dataclass
class Survey:
    """What a first pass over a log finds: line counts per kind, old-laser range statistics,
    laser-to-robot offsets per laser frame, and whether velocities are logged."""

    lines: Counter[str] = field(default_factory=Counter)
    ranges: dict[str, RangeStats] = field(default_factory=dict)
    offsets: dict[str, np.ndarray] = field(default_factory=dict)  # kind -> (n, 3) x, y, yaw
    logged_velocity: Counter[str] = field(default_factory=Counter)  # kind -> non-zero tv/rv
    first_ns: int | None = None

    @property
    def plan(self) -> dict[str, tuple[str, str]]:
        return laser_topics(self.lines)

    @property
    def odometry_from(self) -> str | None:
        if self.lines.get("ODOM"):
            return "ODOM"
        front = next((k for k in LASER_GROUPS[0][0] if self.lines.get(k)), None)
        return front if front is not None and front != "RAWLASER1" else None


def _offset(rec: LaserRecord) -> tuple[float, float, float]:
    """The laser's pose in the robot frame: inverse(robot pose) * laser pose."""
    dx, dy = rec.x - rec.odom_x, rec.y - rec.odom_y
    c, s = math.cos(rec.odom_theta), math.sin(rec.odom_theta)
    return c * dx + s * dy, -s * dx + c * dy, math.remainder(rec.theta - rec.odom_theta, math.tau)


def survey(path: str | Path, *, progress: bool = False) -> Survey:
    """The first pass of ``convert_carmen`` (see ``Survey``)."""
    result = Survey()
    hists: dict[str, _Histogram] = {}
    offsets: dict[str, list[tuple[float, float, float]]] = {}
    skipped: Counter[str] = Counter()
    for rec in iter_carmen(path, skipped=skipped, progress=progress):
        kind = rec.kind if isinstance(rec, LaserRecord) else (
            "ODOM" if isinstance(rec, OdomRecord) else "TRUEPOS")
        result.lines[kind] += 1
        result.first_ns = rec.ts_ns if result.first_ns is None else min(result.first_ns,
                                                                         rec.ts_ns)
        if isinstance(rec, LaserRecord):
            if kind in OLD_LASERS:
                hists.setdefault(kind, _Histogram()).add(rec.ranges)
            if rec.has_poses:
                offsets.setdefault(kind, []).append(_offset(rec))
        if not isinstance(rec, TruePosRecord) and (rec.tv != 0 or rec.rv != 0) and not (
                math.isnan(rec.tv) and math.isnan(rec.rv)):
            result.logged_velocity[kind] += 1
    result.lines.update(skipped)
    result.ranges = {kind: h.stats() for kind, h in hists.items()}
    result.offsets = {kind: np.array(v) for kind, v in offsets.items()}
    return result


def scan_range_stats(path: str | Path, *, kind: str = "FLASER",
                     progress: bool = False) -> RangeStats:
    """Histogram all ranges of one old laser kind (centimetre bins); detect "no return"."""
    return survey(path, progress=progress).ranges.get(kind, RangeStats(0, math.nan, 0, 0, None))


class PoseVelocity:
    """v and omega of each ODOM pose against the latest earlier pose >= ``window_s`` older.

    Until such a pose exists (the first ``window_s`` of the log) the previous value (0) is
    carried; in a log so fast that the last ``HISTORY`` poses span less than ``window_s``, the
    oldest of them is used.
    """

    HISTORY = 256

    def __init__(self, window_s: float) -> None:
        self.window_ns = round(window_s * 1e9)
        self.history: deque[OdomRecord] = deque(maxlen=self.HISTORY)
        self.previous_ns: int | None = None
        self.v = self.omega = 0.0
        self.out_of_order: list[int] = []  # line numbers

    def update(self, rec: OdomRecord) -> tuple[float, float]:
        if self.previous_ns is not None and rec.ts_ns <= self.previous_ns:
            self.previous_ns = rec.ts_ns
            self.out_of_order.append(rec.line)
            return self.v, self.omega  # carry the previous value
        self.previous_ns = rec.ts_ns
        ref = oldest = None
        for old in reversed(self.history):
            if old.ts_ns < rec.ts_ns:
                oldest = old
                if rec.ts_ns - old.ts_ns >= self.window_ns:
                    ref = old
                    break
        if ref is None and len(self.history) == self.HISTORY:
            ref = oldest
        self.history.append(rec)
        if ref is None:
            return self.v, self.omega
        dt = (rec.ts_ns - ref.ts_ns) / 1e9
        dtheta = math.remainder(rec.theta - ref.theta, math.tau)
        heading = ref.theta + dtheta / 2  # the chord direction of a constant-curvature arc
        self.v = ((rec.x - ref.x) * math.cos(heading) + (rec.y - ref.y) * math.sin(heading)) / dt
        self.omega = dtheta / dt
        return self.v, self.omega


def _distribution(values: list[float]) -> dict[str, float]:
    a = np.abs(np.asarray(values, dtype=np.float64))
    if not len(a):
        return {}
    p50, p95, p99 = np.quantile(a, [0.5, 0.95, 0.99])
    return {"abs_p50": float(p50), "abs_p95": float(p95), "abs_p99": float(p99),
            "abs_max": float(a.max())}


def _laser_poses(offsets: dict[str, np.ndarray]) -> dict[str, dict[str, Any]]:
    """frame -> the median mounting over the lines of the frame's first kind with poses (the
    kind whose topic is the frame's main one), its largest deviation, and that kind."""
    poses = {}
    for kinds, _, frame in LASER_GROUPS:
        kind = next((k for k in kinds if k in offsets), None)
        if kind is None:
            continue
        values = offsets[kind]
        median = np.median(values, axis=0)
        deviation = np.abs(values - median)
        poses[frame] = {"x": float(median[0]), "y": float(median[1]), "yaw": float(median[2]),
                        "from": kind, "lines": len(values),
                        "max_deviation_m": float(np.hypot(deviation[:, 0], deviation[:, 1]).max()),
                        "max_deviation_rad": float(deviation[:, 2].max())}
    return poses


def _as_odom(rec: LaserRecord) -> OdomRecord:
    return OdomRecord(rec.line, rec.odom_x, rec.odom_y, rec.odom_theta, rec.tv, rec.rv, 0.0,
                      rec.ts, rec.ts_ns, rec.host, rec.logger_ts)


def _skipped(lines: Counter[str]) -> dict[str, dict[str, Any]]:
    return {kind: {"count": n, "reason": skip_reason(kind)} for kind, n in lines.items()
            if kind not in READ_KINDS}


def _found(lines: Counter[str]) -> str:
    return ", ".join(f"{n} {kind}" for kind, n in lines.most_common() if n) or "no lines at all"


def _problem(src: Path, lines: Counter[str], written: dict[str, int], n_scans: int) -> str | None:
    """Why the import would give the user nothing of what the log carries, or None."""
    read = ", ".join(f"{lines.get(k, 0)} {k}" for k in ("FLASER", "ROBOTLASER1", "RAWLASER1",
                                                          "RLASER", "ODOM"))
    unread = [k for k in UNREAD_SCAN_KINDS if lines.get(k)]
    if n_scans == 0 and unread:
        lost = ", ".join(f"{lines[k]} {k} lines skipped ({skip_reason(k)})" for k in unread)
        return (f"{src}: no laser scans imported: {lost}; {read} lines read; the log holds: "
                f"{_found(lines)}")
    if not sum(written.values()):
        return (f"{src}: nothing to import: no line of a kind this importer converts "
                f"({', '.join(READ_KINDS)}); {read} lines; the log holds: {_found(lines)}")
    return None


def convert_carmen(src: str | Path, dst: str | Path, *,
                   no_return: float | None | Literal["auto"] = "auto",
                   velocity_window_s: float = 0.5, compression: str = "zstd",
                   progress: bool = True, on_empty: Literal["raise", "report"] = "raise"
                   ) -> dict[str, Any]:
    """Convert a CARMEN log to ROS 2 MCAP (see the module docstring); returns a report.

    ``no_return``: the range meaning "no return" in old laser lines (mapped to +inf),
    ``"auto"`` to detect it per kind, None for none. Two passes over the file: ``survey``, then
    conversion. An import that would give nothing of what the log carries raises
    ``EmptyImportError`` and writes nothing; ``on_empty="report"`` (``inspect``) writes what
    there is and puts the message in ``report["problem"]``.
    """
    src, dst = Path(src), Path(dst)
    started = time.perf_counter()
    found = survey(src, progress=progress)
    plan, odometry_from = found.plan, found.odometry_from
    cutoffs = {kind: (stats.no_return if no_return == "auto" else no_return)
               for kind, stats in found.ranges.items()}
    range_max = {kind: float(cutoffs[kind] if cutoffs[kind] is not None else stats.max_reading)
                 for kind, stats in found.ranges.items()}
    logged = bool(odometry_from and found.logged_velocity[odometry_from])
    poses = _laser_poses(found.offsets)
    velocity = PoseVelocity(velocity_window_s)
    vs: list[float] = []
    omegas: list[float] = []
    beams: Counter[int] = Counter()
    configs: dict[str, dict[str, float]] = {}
    config_changes: Counter[str] = Counter()
    no_returns = 0
    problem = None
    with RosMcapWriter(dst, compression=compression) as writer:
        if poses:
            writer.write_static_transforms(TF_STATIC_TOPIC, found.first_ns, [
                (BASE_FRAME, frame, p["x"], p["y"], p["yaw"]) for frame, p in poses.items()])
        for rec in iter_carmen(src, progress=progress):
            if isinstance(rec, TruePosRecord):
                writer.write_pose(TRUEPOS_TOPIC, rec.ts_ns, stamp_ns=rec.ts_ns,
                                  frame_id=MAP_FRAME, x=rec.x, y=rec.y, theta=rec.theta)
                continue
            if isinstance(rec, LaserRecord):
                if rec.kind == odometry_from:  # (first: the scan pairs with its own pose)
                    odom = _as_odom(rec)
                    v, omega = (odom.tv, odom.rv) if logged else velocity.update(odom)
                    _write_odometry(writer, odom, v, omega, vs, omegas)
                no_returns += _write_scan(writer, rec, plan[rec.kind], cutoffs, range_max,
                                          beams, configs, config_changes)
                continue
            if odometry_from != "ODOM":
                continue
            v, omega = (rec.tv, rec.rv) if logged else velocity.update(rec)
            _write_odometry(writer, rec, v, omega, vs, omegas)
        scan_topics = {t for t, _ in plan.values()}
        n_scans = sum(writer.counts.get(t, 0) for t in scan_topics)
        problem = _problem(src, found.lines, writer.counts, n_scans)
        if problem and on_empty == "raise":
            raise EmptyImportError(problem)  # (inside the writer: no output file is left)
    _warn(src, found, velocity, n_scans, problem, poses)
    speeds = np.abs(np.asarray(vs))
    start_ns, end_ns = writer.start_ns, writer.end_ns
    main = next((k for k in OLD_LASERS if k in found.ranges), None)
    return {
        "src": str(src), "dst": str(dst), "kind": "carmen",
        "topics": {t: {"type": s, "count": writer.counts[t]} for t, s in _types(plan).items()
                   if t in writer.counts},
        "lines": dict(found.lines), "skipped": _skipped(found.lines),
        "laser_topics": {kind: topic for kind, (topic, _) in plan.items()},
        "laser_poses": poses, "odometry_from": odometry_from,
        "velocity_source": "logged" if logged else "poses", "configs": configs,
        "config_changes": dict(config_changes), "beams": dict(beams),
        "readings": sum(s.readings for s in found.ranges.values()),
        "angle_min": ANGLE_MIN, "angle_increment": {n: angle_increment(n) for n in beams},
        "no_return": cutoffs.get(main) if main else None, "no_return_readings": no_returns,
        "range_max": range_max.get(main) if main else None,
        "max_reading": found.ranges[main].max_reading if main else None,
        "velocity_window_s": velocity_window_s,
        "v": {**_distribution(vs), "share_below_2": float((speeds < 2).mean()) if vs else 1.0},
        "omega": _distribution(omegas),
        "logged_velocity_nonzero": int(sum(found.logged_velocity.values())),
        "out_of_order_odom": len(velocity.out_of_order), "problem": problem,
        "start_ns": start_ns, "end_ns": end_ns,
        "duration_s": (end_ns - start_ns) / 1e9 if start_ns is not None else 0.0,
        "bytes": dst.stat().st_size, "seconds": time.perf_counter() - started,
    }


def _write_odometry(writer: RosMcapWriter, rec: OdomRecord, v: float, omega: float,
                    vs: list[float], omegas: list[float]) -> None:
    vs.append(v)
    omegas.append(omega)
    writer.write_odometry(ODOM_TOPIC, rec.ts_ns, stamp_ns=rec.ts_ns, frame_id=ODOM_FRAME,
                          child_frame_id=BASE_FRAME, x=rec.x, y=rec.y, theta=rec.theta, v=v,
                          omega=omega)


def _write_scan(writer: RosMcapWriter, rec: LaserRecord, where: tuple[str, str],
                cutoffs: dict[str, float | None], range_max: dict[str, float],
                beams: Counter[int], configs: dict[str, dict], config_changes: Counter[str]
                ) -> int:
    """Write one laser line as a LaserScan; returns its number of no-return readings."""
    n = len(rec.ranges)
    beams[n] += 1
    ranges = rec.ranges.astype(np.float32)
    intensities: np.ndarray | tuple = ()
    if rec.kind in OLD_LASERS:
        start, step = ANGLE_MIN, angle_increment(n)
        cutoff, top = cutoffs[rec.kind], range_max[rec.kind]
    else:
        start, step = rec.start_angle, rec.angular_resolution
        cutoff = top = rec.maximum_range
        config = {"laser_type": rec.laser_type, "start_angle": start, "fov": rec.fov,
                  "angular_resolution": step, "maximum_range": top, "accuracy": rec.accuracy,
                  "remission_mode": rec.remission_mode}
        config_changes[rec.kind] += configs.setdefault(rec.kind, config) != config
        if len(rec.remissions) == n:
            intensities = rec.remissions.astype(np.float32)
    far = 0
    if cutoff is not None:
        beyond = rec.ranges >= cutoff
        ranges[beyond] = np.inf
        far = int(beyond.sum())
    topic, frame = where
    writer.write_scan(topic, rec.ts_ns, stamp_ns=rec.ts_ns, frame_id=frame, angle_min=start,
                      angle_max=start + (n - 1) * step, angle_increment=step,
                      time_increment=0.0, scan_time=0.0, range_min=0.0, range_max=top,
                      ranges=ranges, intensities=intensities)
    return far


def _types(plan: dict[str, tuple[str, str]]) -> dict[str, str]:
    types = {topic: "sensor_msgs/msg/LaserScan" for topic, _ in plan.values()}
    return types | {ODOM_TOPIC: "nav_msgs/msg/Odometry",
                    TF_STATIC_TOPIC: "tf2_msgs/msg/TFMessage",
                    TRUEPOS_TOPIC: "geometry_msgs/msg/PoseStamped"}


def _warn(src: Path, found: Survey, velocity: PoseVelocity, n_scans: int, problem: str | None,
          poses: dict[str, dict[str, float]]) -> None:
    if velocity.out_of_order:
        lines = ", ".join(map(str, velocity.out_of_order[:5]))
        warnings.warn(f"{src}: {len(velocity.out_of_order)} ODOM records are not later than the "
                      f"one before (lines {lines}, ...); they carry the previous velocity",
                      stacklevel=3)
    if problem is None and n_scans == 0:
        warnings.warn(f"{src}: no laser lines ({', '.join(LASER_KINDS)}): only "
                      f"{_found(Counter({k: found.lines[k] for k in ('ODOM', 'TRUEPOS')}))} "
                      "written", stacklevel=3)
    for kind in UNREAD_SENSOR_KINDS:
        if found.lines.get(kind) and not problem:
            warnings.warn(f"{src}: skipped all {found.lines[kind]} {kind} lines: "
                          f"{skip_reason(kind)}", stacklevel=3)
    for frame, pose in poses.items():
        if pose["max_deviation_m"] > 0.01 or pose["max_deviation_rad"] > 0.01:
            warnings.warn(f"{src}: the laser pose relative to the robot ({frame}) varies over "
                          f"{pose['lines']} lines (up to {pose['max_deviation_m']:.3f} m, "
                          f"{pose['max_deviation_rad']:.3f} rad from the median written to "
                          f"{TF_STATIC_TOPIC}): a corrected pose rather than a mounting?",
                          stacklevel=3)
