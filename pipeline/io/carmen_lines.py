"""Parse the lines of a CARMEN log: one message per line, fields as CARMEN itself defines them.

The definitions are those CARMEN's logger writes in every log header (``src/logger/writelog.c``)
and its reader parses (``src/logger/readlog.c``); every message ends ``ts host logger_ts``
(the sender's time stamp, its host name, the logger's time stamp):

* ``ODOM x y theta tv rv accel``
* ``TRUEPOS true_x true_y true_theta odom_x odom_y odom_theta`` (the simulator's true pose)
* old laser messages ``FLASER``/``RLASER`` (front/rear laser): ``num_readings [range_readings]
  x y theta odom_x odom_y odom_theta`` -- the laser's pose, then the robot's odometry pose;
  the configuration is not logged and CARMEN guesses it from the beam count
* ``RAWLASER1..4 laser_type start_angle field_of_view angular_resolution maximum_range accuracy
  remission_mode num_readings [range_readings] num_remissions [remission values]`` (laser
  frame only, no pose)
* ``ROBOTLASER1/2``: the RAWLASER fields, then ``laser_pose_x laser_pose_y laser_pose_theta
  robot_pose_x robot_pose_y robot_pose_theta laser_tv laser_rv forward_safety_dist
  side_safety_dist turn_axis``

Lines are streamed (plain, ``.bz2`` or ``.gz``); the first malformed line of a kind read here
raises ``CarmenFormatError`` naming file, line and fault (a silently dropped record would shift
every later velocity). Other lines are counted by kind for the report.
"""

from __future__ import annotations

import bz2
import gzip
import io
import math
from collections import Counter
from collections.abc import Iterator
from contextlib import nullcontext
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pipeline.io.errors import BadLogError

_ODOM_FIELDS = ("x", "y", "theta", "tv", "rv", "accel", "ts", "host", "logger_ts")
_LASER_TAIL = ("x", "y", "theta", "odom_x", "odom_y", "odom_theta", "ts", "host", "logger_ts")
_CONFIG = ("laser_type", "start_angle", "field_of_view", "angular_resolution", "maximum_range",
           "accuracy", "remission_mode")
_ROBOT_TAIL = ("laser_pose_x", "laser_pose_y", "laser_pose_theta", "robot_pose_x",
               "robot_pose_y", "robot_pose_theta", "laser_tv", "laser_rv",
               "forward_safety_dist", "side_safety_dist", "turn_axis")
_TRUEPOS = ("true_x", "true_y", "true_theta", "odom_x", "odom_y", "odom_theta", "ts", "host",
            "logger_ts")
OLD_LASERS = ("FLASER", "RLASER")
RAW_LASERS = ("RAWLASER1", "RAWLASER2", "RAWLASER3", "RAWLASER4")
ROBOT_LASERS = ("ROBOTLASER1", "ROBOTLASER2")
#: Every line kind converted.
READ_KINDS = ("ODOM", "TRUEPOS", *OLD_LASERS, *RAW_LASERS, *ROBOT_LASERS)
#: Kinds CARMEN defines that carry sensor data this reader does not convert.
UNREAD_SENSOR_KINDS = ("LASER3", "LASER4", "REMISSIONFLASER", "REMISSIONRLASER",
                       "REMISSIONLASER3", "REMISSIONLASER4", "SONAR", "BUMPER", "IMU",
                       "NMEAGGA", "NMEARMC", "GPSNMEA", "POSITIONLASER", "SCANMARK", "ARM")
#: Kinds of the same laser family as the scans: skipping them all loses the log's scans.
UNREAD_SCAN_KINDS = UNREAD_SENSOR_KINDS[:6]
SKIP_REASONS = {
    "#": "comment", "blank": "empty line",
    "PARAM": "configuration parameter, not a measurement",
    "SYNC": "logger synchronisation tag, not a measurement",
    "COMMENT": "comment", "GLOBALPOS": "a localiser's estimate, not a measurement",
    **dict.fromkeys(("VECTORMOVE", "ROBOTVELOCITY", "FOLLOWTRAJECTORY", "BASEVELOCITY"),
                    "motion command, not a measurement"),
    **dict.fromkeys(UNREAD_SENSOR_KINDS, "sensor data this importer does not convert"),
}


def skip_reason(kind: str) -> str:
    return SKIP_REASONS.get(kind, "unknown message type (not defined by CARMEN's logger)")


class CarmenFormatError(BadLogError):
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
    """A laser line of any kind. Old-format lines (FLASER, RLASER) log no configuration
    (``start_angle`` ... ``remission_mode`` are None); RAWLASER lines no poses (NaN)."""

    line: int
    ranges: np.ndarray  # float64, metres, in beam order (right to left)
    x: float  # the laser's pose
    y: float
    theta: float
    odom_x: float  # the robot's pose
    odom_y: float
    odom_theta: float
    ts: float
    ts_ns: int
    host: str
    logger_ts: float
    kind: str = "FLASER"
    laser_type: int | None = None
    start_angle: float | None = None
    fov: float | None = None
    angular_resolution: float | None = None
    maximum_range: float | None = None
    accuracy: float | None = None
    remission_mode: int | None = None
    remissions: np.ndarray | None = None
    tv: float = math.nan
    rv: float = math.nan
    forward_safety_dist: float = math.nan
    side_safety_dist: float = math.nan
    turn_axis: float = math.nan

    @property
    def has_poses(self) -> bool:
        return self.kind not in RAW_LASERS


@dataclass(frozen=True, slots=True)
class TruePosRecord:
    line: int
    x: float  # the true pose
    y: float
    theta: float
    odom_x: float
    odom_y: float
    odom_theta: float
    ts: float
    ts_ns: int
    host: str
    logger_ts: float


Record = OdomRecord | LaserRecord | TruePosRecord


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


def _integer(text: str, where: str, kind: str, name: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise _fail(where, f"{kind} field {name} is not an integer: {text!r}") from None


def _nanoseconds(text: str, where: str, kind: str) -> int:
    """Seconds as written (e.g. ``976052857.337284``) to integer ns, without float rounding."""
    try:
        value = Decimal(text)
    except InvalidOperation:
        raise _fail(where, f"{kind} field ts is not a number: {text!r}") from None
    if not value.is_finite():
        raise _fail(where, f"{kind} field ts is not finite: {text!r}")
    return int(value.scaleb(9).to_integral_value())


def _tail(fields: list[str], where: str, kind: str) -> tuple[float, int, str, float]:
    """The common ``ts host logger_ts`` end of every message."""
    ts, host, logger_ts = fields[-3:]
    return (_number(ts, where, kind, "ts"), _nanoseconds(ts, where, kind), host,
            _number(logger_ts, where, kind, "logger_ts"))


def _ranges(fields: list[str], where: str, kind: str, what: str = "range",
            check: bool = True) -> np.ndarray:
    try:
        values = np.array(fields, dtype=np.float64)
    except ValueError:
        values = np.array([_number(t, where, kind, f"{what} {i}")
                           for i, t in enumerate(fields, start=1)])
    bad = np.flatnonzero(~np.isfinite(values) | ((values < 0) if check else False))
    if len(bad):
        i = int(bad[0])
        raise _fail(where, f"{kind} {what} {i + 1} of {len(values)} is not a distance: "
                           f"{fields[i]!r}")
    return values


def _parse_odom(fields: list[str], where: str, line: int) -> OdomRecord:
    if len(fields) != 10:
        raise _fail(where, f"ODOM needs 10 fields (ODOM {' '.join(_ODOM_FIELDS)}), "
                           f"got {len(fields)}")
    x, y, theta, tv, rv, accel = (_number(t, where, "ODOM", n)
                                  for t, n in zip(fields[1:7], _ODOM_FIELDS, strict=False))
    return OdomRecord(line, x, y, theta, tv, rv, accel, *_tail(fields, where, "ODOM"))


def _parse_truepos(fields: list[str], where: str, line: int) -> TruePosRecord:
    if len(fields) != 10:
        raise _fail(where, f"TRUEPOS needs 10 fields (TRUEPOS {' '.join(_TRUEPOS)}), "
                           f"got {len(fields)}")
    pose = [_number(t, where, "TRUEPOS", n) for t, n in zip(fields[1:7], _TRUEPOS, strict=False)]
    return TruePosRecord(line, *pose, *_tail(fields, where, "TRUEPOS"))


def _parse_old_laser(fields: list[str], where: str, line: int) -> LaserRecord:
    kind = fields[0]
    try:
        n = int(fields[1]) if len(fields) > 1 else -1
    except ValueError:
        raise _fail(where, f"{kind} beam count is not an integer: {fields[1]!r}") from None
    if n < 1:
        raise _fail(where, f"{kind} needs a positive beam count, got {' '.join(fields[1:2])!r}")
    if len(fields) != n + 11:
        raise _fail(where, f"{kind} with n={n} beams needs {n + 11} fields ({kind} n, {n} "
                           f"ranges, {' '.join(_LASER_TAIL)}), got {len(fields)}")
    ranges = _ranges(fields[2:2 + n], where, kind)
    pose = [_number(t, where, kind, name)
            for t, name in zip(fields[2 + n:8 + n], _LASER_TAIL, strict=False)]
    return LaserRecord(line, ranges, *pose, *_tail(fields, where, kind), kind=kind)


def _parse_new_laser(fields: list[str], where: str, line: int) -> LaserRecord:
    """RAWLASERk and ROBOTLASERk: the laser's configuration, ranges, remissions [, poses]."""
    kind = fields[0]
    robot = kind in ROBOT_LASERS
    tail = _ROBOT_TAIL if robot else ()
    layout = (f"{kind} {' '.join(_CONFIG)} num_readings [ranges] num_remissions "
              f"[remissions]{' ' if robot else ''}{' '.join(tail)} ts host logger_ts")
    if len(fields) < 10:
        raise _fail(where, f"{kind} needs at least {13 + len(tail)} fields ({layout}), "
                           f"got {len(fields)}")
    laser_type = _integer(fields[1], where, kind, "laser_type")
    start, fov, resolution, max_range, accuracy = (
        _number(t, where, kind, n) for t, n in zip(fields[2:7], _CONFIG[1:6], strict=True))
    remission_mode = _integer(fields[7], where, kind, "remission_mode")
    n = _integer(fields[8], where, kind, "num_readings")
    if n < 1:
        raise _fail(where, f"{kind} needs a positive num_readings, got {n}")
    if len(fields) < 10 + n:
        raise _fail(where, f"{kind} with num_readings={n} needs at least {n + 13 + len(tail)} "
                           f"fields ({layout}), got {len(fields)}")
    m = _integer(fields[9 + n], where, kind, "num_remissions")
    expected = n + m + 13 + len(tail)
    if m < 0 or len(fields) != expected:
        raise _fail(where, f"{kind} with num_readings={n}, num_remissions={m} needs {expected} "
                           f"fields ({layout}), got {len(fields)}")
    if not (max_range > 0 and resolution != 0):
        raise _fail(where, f"{kind} needs maximum_range > 0 and angular_resolution != 0, got "
                           f"{max_range} and {resolution}")
    ranges = _ranges(fields[9:9 + n], where, kind)
    remissions = _ranges(fields[10 + n:10 + n + m], where, kind, "remission", check=False)
    config = {"laser_type": laser_type, "start_angle": start, "fov": fov,
              "angular_resolution": resolution, "maximum_range": max_range,
              "accuracy": accuracy, "remission_mode": remission_mode, "remissions": remissions}
    if robot:
        rest = [_number(t, where, kind, name)
                for t, name in zip(fields[10 + n + m:-3], _ROBOT_TAIL, strict=True)]
        pose, (tv, rv, forward, side, turn) = rest[:6], rest[6:]
        extra = {"tv": tv, "rv": rv, "forward_safety_dist": forward, "side_safety_dist": side,
                 "turn_axis": turn}
    else:
        pose, extra = [math.nan] * 6, {}
    return LaserRecord(line, ranges, *pose, *_tail(fields, where, kind), kind=kind, **config,
                       **extra)


_PARSERS = {"ODOM": _parse_odom, "TRUEPOS": _parse_truepos,
            **dict.fromkeys(OLD_LASERS, _parse_old_laser),
            **dict.fromkeys(RAW_LASERS + ROBOT_LASERS, _parse_new_laser)}
CARMEN_SUFFIXES = (".clf", ".clf.bz2", ".clf.gz", ".log", ".log.bz2", ".log.gz")


def _open(path: Path, raw: io.BufferedReader):
    name = path.name.lower()
    if name.endswith(".bz2"):
        return bz2.open(raw, "rb")
    if name.endswith(".gz"):
        return gzip.open(raw, "rb")
    return nullcontext(raw)


def iter_carmen(path: str | Path, *, skipped: Counter[str] | None = None,
                progress: bool = False) -> Iterator[Record]:
    """Stream the records of a CARMEN log (plain, ``.bz2`` or ``.gz``) in file order.

    Comment lines (``#``), blank lines and message kinds not read here (PARAM, SONAR, ...) are
    skipped and counted in ``skipped`` (keys ``#``, ``blank`` or the message name). A malformed
    line of a kind read here raises ``CarmenFormatError``. ``progress``: a tqdm bar in bytes.
    """
    path = Path(path)
    skipped = Counter() if skipped is None else skipped
    with (
        open(path, "rb") as raw,
        _open(path, raw) as binary,
        io.TextIOWrapper(binary, encoding="latin-1", newline=None) as text,
        tqdm(total=path.stat().st_size, unit="B", unit_scale=True, desc=f"read {path.name}",
             disable=not progress, leave=False) as bar,
    ):
        number = 0
        try:
            for number, line in enumerate(text, start=1):
                if number % 1024 == 0:
                    bar.update(raw.tell() - bar.n)
                fields = line.split()
                kind = fields[0] if fields else "blank"
                parse = _PARSERS.get(kind)
                if parse is None:
                    skipped["#" if kind.startswith("#") else kind] += 1
                    continue
                yield parse(fields, f"{path}:{number}", number)
        except (OSError, EOFError) as err:  # a damaged .bz2/.gz stream
            raise CarmenFormatError(f"{path}: cannot decompress after line {number}: "
                                    f"{type(err).__name__}: {err}") from err
        bar.update(bar.total - bar.n)


def looks_like_carmen(path: str | Path, lines: int = 50) -> bool:
    """True if one of the first ``lines`` lines is a CARMEN message or its log header."""
    try:
        with open(path, "rb") as raw, _open(Path(path), raw) as binary:
            text = io.TextIOWrapper(binary, encoding="latin-1", newline=None)
            for _, line in zip(range(lines), text, strict=False):
                word = line.split(maxsplit=1)[0] if line.strip() else ""
                if word in _PARSERS or word == "PARAM" or "CARMEN" in line.upper():
                    return True
    except (OSError, EOFError, UnicodeError):
        return False
    return False
