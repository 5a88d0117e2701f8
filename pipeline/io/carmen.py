"""Read CARMEN robot logs (``.clf``, ``.clf.bz2``) and convert them to ROS 2 MCAP.

The Radish SLAM benchmark logs (Intel Research Lab, ACES) are CARMEN text logs: one message per
line, ``ODOM x y theta tv rv accel ts host logger_ts`` and ``FLASER n r1..rn x y theta odom_x
odom_y odom_theta ts host logger_ts``. The reader streams them (bz2 included) and stops at the
first malformed line with an error naming file, line and fault: a silently dropped record would
shift every later velocity. Conventions of the conversion, with the evidence for each:

* Beam angles. CARMEN's own reader (``carmen_laser_guess_angle_increment`` in
  ``src/logger/readlog.c``) puts the first beam at -pi/2 (right; beams run right to left) and,
  for 180 or 181 beams, 1 degree apart: for 180 beams the field of view is 179 degrees ("last
  beam ignored"). So ``angle_increment`` is pi/180 = pi/n for n = 180, pi/(n - 1) for n = 181,
  and ``angle_max = angle_min + (n - 1) * angle_increment`` (+89 degrees for both logs here).
* No return. A SICK reports "nothing within range" as one fixed value; both logs show it as a
  spike at the top of the histogram: Intel 81.83 m (68,313 readings, 2.8 %; next largest 26.37 m,
  once), ACES 50.00 m (11,139, 0.8 %; real returns continue smoothly up to 49.91 m). ``auto``
  takes the largest reading as this code when it holds >= 0.1 % of all readings and is >= 10
  times as frequent as the next value (centimetre bins); those readings become +inf (REP 117:
  no return / out of range), and ``range_max`` is that value (CARMEN's reader assumes 80 m for
  FLASER lines, so Intel's 81.83 m is out of range by its own convention too). ``range_min`` is
  0, as CARMEN logs no minimum; ``scan_time`` and ``time_increment`` are 0 (not logged).
* Velocities. The logged ``tv``/``rv`` are all zero in these logs, so ``/odom`` twists come from
  the poses: v = displacement projected on the mean heading / dt, omega = wrapped dtheta / dt.
  The Intel log's time stamps are arrival times: records come in bursts a few hundred
  microseconds apart, then a gap (median ODOM dt 0.9 ms; 602 go backwards), so successive-pose
  differences give median speeds of 2 m/s and peaks of 800 m/s. Each ODOM is therefore
  differenced against the latest earlier ODOM at least ``velocity_window_s`` (0.5 s) older:
  the immediate predecessor in a log sampled at 2 Hz or slower, about three records back in
  ACES (median dt 0.18 s), more in Intel's bursts. ``velocity_window_s=0`` gives plain
  successive-pose differences.
  A record whose time stamp is not after its predecessor's gets the previous velocity (warned,
  counted); records in the log's first ``velocity_window_s`` get 0.
"""

from __future__ import annotations

import bz2
import io
import math
import time
import warnings
from collections import Counter, deque
from collections.abc import Iterator
from contextlib import nullcontext
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import Any, Literal

import numpy as np
from tqdm import tqdm

from pipeline.io.mcap_writer import RosMcapWriter

ANGLE_MIN = -math.pi / 2
SCAN_TOPIC, ODOM_TOPIC = "/scan", "/odom"
LASER_FRAME, ODOM_FRAME, BASE_FRAME = "laser", "odom", "base_link"
_ODOM_FIELDS = ("x", "y", "theta", "tv", "rv", "accel", "ts", "host", "logger_ts")
_LASER_TAIL = ("x", "y", "theta", "odom_x", "odom_y", "odom_theta", "ts", "host", "logger_ts")


class CarmenFormatError(ValueError):
    """A CARMEN log line that cannot be read; the message names the file and line."""


@dataclass(frozen=True, slots=True)
class OdomRecord:
    line: int
    x: float
    y: float
    theta: float
    tv: float
    rv: float
    accel: float
    ts: float
    ts_ns: int  # ``ts`` in integer nanoseconds, exact to the digits logged
    host: str
    logger_ts: float


@dataclass(frozen=True, slots=True)
class LaserRecord:
    line: int
    ranges: np.ndarray  # float64, metres, right to left
    x: float  # laser pose
    y: float
    theta: float
    odom_x: float  # robot odometry pose
    odom_y: float
    odom_theta: float
    ts: float
    ts_ns: int
    host: str
    logger_ts: float


def angle_increment(n_beams: int) -> float:
    """Beam spacing as CARMEN guesses it for old-style FLASER lines (see the module docstring)."""
    if n_beams in (180, 181):
        return math.pi / 180
    if n_beams in (360, 361):
        return math.pi / 360
    if n_beams in (400, 401):
        return math.pi / 720
    return math.pi / max(n_beams - 1, 1)


def _fail(where: str, problem: str) -> CarmenFormatError:
    return CarmenFormatError(f"{where}: {problem}")


def _number(text: str, where: str, kind: str, name: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise _fail(where, f"{kind} field {name} is not a number: {text!r}") from None
    if not math.isfinite(value):
        raise _fail(where, f"{kind} field {name} is not finite: {text!r}")
    return value


def _nanoseconds(text: str, where: str, kind: str) -> int:
    """Seconds as written (e.g. ``976052857.337284``) to integer ns, without float rounding."""
    try:
        value = Decimal(text)
    except InvalidOperation:
        raise _fail(where, f"{kind} field ts is not a number: {text!r}") from None
    if not value.is_finite():
        raise _fail(where, f"{kind} field ts is not finite: {text!r}")
    return int(value.scaleb(9).to_integral_value())


def _parse_odom(fields: list[str], where: str, line: int) -> OdomRecord:
    if len(fields) != 10:
        raise _fail(where, f"ODOM needs 10 fields (ODOM {' '.join(_ODOM_FIELDS)}), "
                           f"got {len(fields)}")
    x, y, theta, tv, rv, accel, ts = (_number(t, where, "ODOM", n)
                                      for t, n in zip(fields[1:8], _ODOM_FIELDS, strict=False))
    return OdomRecord(line, x, y, theta, tv, rv, accel, ts, _nanoseconds(fields[7], where, "ODOM"),
                      fields[8], _number(fields[9], where, "ODOM", "logger_ts"))


def _parse_laser(fields: list[str], where: str, line: int) -> LaserRecord:
    try:
        n = int(fields[1]) if len(fields) > 1 else -1
    except ValueError:
        raise _fail(where, f"FLASER beam count is not an integer: {fields[1]!r}") from None
    if n < 1:
        raise _fail(where, f"FLASER needs a positive beam count, got {' '.join(fields[1:2])!r}")
    if len(fields) != n + 11:
        raise _fail(where, f"FLASER with n={n} beams needs {n + 11} fields (FLASER n, {n} "
                           f"ranges, {' '.join(_LASER_TAIL)}), got {len(fields)}")
    try:
        ranges = np.array(fields[2:2 + n], dtype=np.float64)
    except ValueError:
        ranges = np.array([_number(t, where, "FLASER", f"range {i}")
                           for i, t in enumerate(fields[2:2 + n], start=1)])
    bad = np.flatnonzero(~np.isfinite(ranges) | (ranges < 0))
    if len(bad):
        i = int(bad[0])
        raise _fail(where, f"FLASER range {i + 1} of {n} is not a distance: {fields[2 + i]!r}")
    tail = fields[2 + n:]
    pose = [_number(t, where, "FLASER", name) for t, name in zip(tail[:7], _LASER_TAIL,
                                                                strict=False)]
    return LaserRecord(line, ranges, *pose, _nanoseconds(tail[6], where, "FLASER"), tail[7],
                       _number(tail[8], where, "FLASER", "logger_ts"))


def iter_carmen(path: str | Path, *, skipped: Counter[str] | None = None,
                progress: bool = False) -> Iterator[OdomRecord | LaserRecord]:
    """Stream the ODOM and FLASER records of a ``.clf`` or ``.clf.bz2`` log, in file order.

    Comment lines (``#``), blank lines and other message types (PARAM, RLASER, TRUEPOS, ...) are
    skipped and counted in ``skipped`` (keys ``#``, ``blank`` or the message name). A malformed
    ODOM/FLASER line raises ``CarmenFormatError``. ``progress`` shows a tqdm bar in file bytes.
    """
    path = Path(path)
    skipped = Counter() if skipped is None else skipped
    with (
        open(path, "rb") as raw,
        bz2.open(raw, "rb") if path.suffix == ".bz2" else nullcontext(raw) as binary,
        io.TextIOWrapper(binary, encoding="latin-1", newline=None) as text,
        tqdm(total=path.stat().st_size, unit="B", unit_scale=True, desc=f"read {path.name}",
             disable=not progress, leave=False) as bar,
    ):
        for number, line in enumerate(text, start=1):
            if number % 1024 == 0:
                bar.update(raw.tell() - bar.n)
            fields = line.split()
            kind = fields[0] if fields else "blank"
            if kind == "ODOM":
                record: OdomRecord | LaserRecord = _parse_odom(fields, f"{path}:{number}", number)
            elif kind == "FLASER":
                record = _parse_laser(fields, f"{path}:{number}", number)
            else:
                skipped["#" if kind.startswith("#") else kind] += 1
                continue
            yield record
        bar.update(bar.total - bar.n)


@dataclass
class RangeStats:
    readings: int
    max_reading: float
    top_count: int  # readings in the top centimetre bin
    next_count: int  # readings in the next occupied bin below it
    no_return: float | None  # the detected "no return" value, if any


def scan_range_stats(path: str | Path, *, progress: bool = False) -> RangeStats:
    """Histogram all FLASER ranges (centimetre bins) and detect the "no return" value."""
    hist = np.zeros(0, dtype=np.int64)
    largest = -math.inf
    for record in iter_carmen(path, progress=progress):
        if isinstance(record, LaserRecord):
            bins = np.minimum(np.rint(record.ranges * 100), 100_000).astype(np.int64)
            counts = np.bincount(bins, minlength=len(hist))
            counts[:len(hist)] += hist
            hist = counts
            largest = max(largest, float(record.ranges.max()))
    occupied = np.flatnonzero(hist)
    total = int(hist.sum())
    if not total:
        return RangeStats(0, math.nan, 0, 0, None)
    top = int(hist[occupied[-1]])
    below = int(hist[occupied[-2]]) if len(occupied) > 1 else 0
    spike = top >= max(2, 0.001 * total) and top >= 10 * below
    return RangeStats(total, largest, top, below, largest if spike else None)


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


def convert_carmen(src: str | Path, dst: str | Path, *,
                   no_return: float | None | Literal["auto"] = "auto",
                   velocity_window_s: float = 0.5, compression: str = "zstd",
                   progress: bool = True) -> dict[str, Any]:
    """Convert a CARMEN log to ROS 2 MCAP: FLASER -> ``/scan`` LaserScan, ODOM -> ``/odom``
    Odometry (pose and pose-derived twist), log time and stamp = the record's ``ts``.

    ``no_return``: the range meaning "no return" (mapped to +inf), ``"auto"`` to detect it, None
    for none. Two passes over the file: range statistics, then conversion. Returns a report.
    """
    src, dst = Path(src), Path(dst)
    started = time.perf_counter()
    stats = scan_range_stats(src, progress=progress)
    cutoff = stats.no_return if no_return == "auto" else no_return
    range_max = float(cutoff if cutoff is not None else stats.max_reading)
    skipped: Counter[str] = Counter()
    velocity = PoseVelocity(velocity_window_s)
    vs: list[float] = []
    omegas: list[float] = []
    beams: Counter[int] = Counter()
    no_returns = logged_nonzero = 0
    with RosMcapWriter(dst, compression=compression) as writer:
        for rec in iter_carmen(src, skipped=skipped, progress=progress):
            if isinstance(rec, LaserRecord):
                n = len(rec.ranges)
                beams[n] += 1
                ranges = rec.ranges.astype(np.float32)
                if cutoff is not None:
                    far = rec.ranges >= cutoff
                    ranges[far] = np.inf
                    no_returns += int(far.sum())
                step = angle_increment(n)
                writer.write_scan(SCAN_TOPIC, rec.ts_ns, stamp_ns=rec.ts_ns, frame_id=LASER_FRAME,
                                  angle_min=ANGLE_MIN, angle_max=ANGLE_MIN + (n - 1) * step,
                                  angle_increment=step, time_increment=0.0, scan_time=0.0,
                                  range_min=0.0, range_max=range_max, ranges=ranges)
            else:
                v, omega = velocity.update(rec)
                vs.append(v)
                omegas.append(omega)
                logged_nonzero += rec.tv != 0 or rec.rv != 0
                writer.write_odometry(ODOM_TOPIC, rec.ts_ns, stamp_ns=rec.ts_ns,
                                      frame_id=ODOM_FRAME, child_frame_id=BASE_FRAME, x=rec.x,
                                      y=rec.y, theta=rec.theta, v=v, omega=omega)
    if velocity.out_of_order:
        lines = ", ".join(map(str, velocity.out_of_order[:5]))
        warnings.warn(f"{src}: {len(velocity.out_of_order)} ODOM records are not later than the "
                      f"one before (lines {lines}, ...); they carry the previous velocity",
                      stacklevel=2)
    speeds = np.abs(np.asarray(vs))
    start, end = writer.start_ns, writer.end_ns
    return {
        "src": str(src), "dst": str(dst), "kind": "carmen",
        "topics": {t: {"type": s, "count": writer.counts.get(t, 0)} for t, s in
                   ((SCAN_TOPIC, "sensor_msgs/msg/LaserScan"),
                    (ODOM_TOPIC, "nav_msgs/msg/Odometry"))},
        "skipped": dict(skipped), "beams": dict(beams), "readings": stats.readings,
        "angle_min": ANGLE_MIN, "angle_increment": {n: angle_increment(n) for n in beams},
        "no_return": cutoff, "no_return_readings": no_returns, "range_max": range_max,
        "max_reading": stats.max_reading, "velocity_window_s": velocity_window_s,
        "v": {**_distribution(vs), "share_below_2": float((speeds < 2).mean()) if vs else 1.0},
        "omega": _distribution(omegas), "logged_velocity_nonzero": int(logged_nonzero),
        "out_of_order_odom": len(velocity.out_of_order),
        "start_ns": start, "end_ns": end,
        "duration_s": (end - start) / 1e9 if start is not None and end is not None else 0.0,
        "bytes": dst.stat().st_size, "seconds": time.perf_counter() - started,
    }
