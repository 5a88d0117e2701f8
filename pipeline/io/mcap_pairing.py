"""Pair each laser scan with the robot's commanded velocity and pose at that moment.

A behaviour is learned from (what the robot saw, what it was told to do). The command is the
latest ``cmd_vel`` (Twist or TwistStamped) logged at most ``tolerance`` before the scan; when
there is none (many logs do not record commands), the odometry's velocity stands in: its twist,
or, when the twist is all zero (drivers that never fill it, like the CARMEN logs), the velocity
derived from the last two poses. Only what came *before* the scan is used, so a pairing never
looks into the future. Everything is keyed on MCAP log time, the one clock all topics share.

Also here: direct CDR decoders for the three small message types (a few ``struct`` calls each;
Twists also many at once) and adapters from ``mcap_ros2``'s generic decoded objects, so both
decoders feed the same pairer, which pairs one scan (``pair``) or many (``pair_many``) alike.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import as_strided

from pipeline.io.laserscan_cdr import HEADER_SIZE, align, cdr_byte_order, need, read_string

NAN = math.nan
#: ``CommandPairer.pair_many``'s source codes.
SOURCES = ("cmd_vel", "odom", "none")
#: ``pair_many``'s log time of "no message yet": before any scan's tolerance window (log times
#: are >= 0 and the tolerance is under 2**63 ns).
_NO_TIME = -(2**63)


@dataclass(slots=True)
class Odometry:
    """The parts of ``nav_msgs/msg/Odometry`` the pairing uses (planar pose, body twist)."""

    stamp_ns: int
    x: float
    y: float
    theta: float
    v: float  # twist.twist.linear.x (m/s, body frame)
    omega: float  # twist.twist.angular.z (rad/s)


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def wrap_angle(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _doubles(data, offset: int, count: int, order: str, what: str) -> tuple[float, ...]:
    offset = align(offset, 8)
    need(data, offset, 8 * count, what)
    return struct.unpack_from(f"{order}{count}d", data, offset)


def decode_twist(data: bytes | memoryview) -> tuple[float, float]:
    """(linear.x, angular.z) of a CDR ``geometry_msgs/msg/Twist``."""
    values = _doubles(data, HEADER_SIZE, 6, cdr_byte_order(data), "Twist (6 float64)")
    return values[0], values[5]


def decode_twists(data: bytes, starts: np.ndarray, ends: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray] | None:
    """(linear.x, angular.z) arrays of the Twists ``data[starts[i]:ends[i]]``, read at once;
    None unless every one decodes and all share a byte order (then use ``decode_twist``)."""
    if not len(starts) or (ends - starts < HEADER_SIZE + 48).any():
        return None
    u8 = np.frombuffer(data, np.uint8)
    rows = as_strided(u8, (len(u8) - 51, 52), (1, 1), writeable=False)[starts]
    if rows[0, 1] > 1 or (rows[:, 0] != 0).any() or (rows[:, 1] != rows[0, 1]).any():
        return None
    f8 = np.dtype((">", "<")[rows[0, 1]] + "f8")
    k = len(starts)
    return (np.ndarray((k,), f8, rows, 4, (52,)).astype(np.float64),
            np.ndarray((k,), f8, rows, 44, (52,)).astype(np.float64))


def _skip_header(data, order: str) -> tuple[int, int]:
    """Header stamp (ns) and the offset after ``header.frame_id``."""
    need(data, HEADER_SIZE, 8, "header stamp")
    sec, nanosec = struct.unpack_from(order + "iI", data, HEADER_SIZE)
    _, offset = read_string(data, HEADER_SIZE + 8, order, "header.frame_id")
    return sec * 1_000_000_000 + nanosec, offset


def decode_twist_stamped(data: bytes | memoryview) -> tuple[float, float]:
    """(linear.x, angular.z) of a CDR ``geometry_msgs/msg/TwistStamped``."""
    order = cdr_byte_order(data)
    _, offset = _skip_header(data, order)
    values = _doubles(data, offset, 6, order, "TwistStamped.twist (6 float64)")
    return values[0], values[5]


def decode_odometry(data: bytes | memoryview) -> Odometry:
    """A CDR ``nav_msgs/msg/Odometry``: pose (7), covariance (36), twist (6), covariance (36)."""
    order = cdr_byte_order(data)
    stamp_ns, offset = _skip_header(data, order)
    _, offset = read_string(data, offset, order, "child_frame_id")
    d = _doubles(data, offset, 49, order, "Odometry pose, covariance and twist (49 float64)")
    return Odometry(stamp_ns, d[0], d[1], yaw_from_quaternion(*d[3:7]), d[43], d[48])


def command_from_ros(msg: Any) -> tuple[float, float]:
    """(linear.x, angular.z) of a generically decoded Twist or TwistStamped."""
    twist = getattr(msg, "twist", msg)
    return twist.linear.x, twist.angular.z


def odometry_from_ros(msg: Any) -> Odometry:
    """The same ``Odometry`` as ``decode_odometry``, from ``mcap_ros2``'s decoded object."""
    stamp = msg.header.stamp
    pose, twist = msg.pose.pose, msg.twist.twist
    q = pose.orientation
    return Odometry(stamp.sec * 1_000_000_000 + stamp.nanosec, pose.position.x, pose.position.y,
                    yaw_from_quaternion(q.x, q.y, q.z, q.w), twist.linear.x, twist.angular.z)


class CommandPairer:
    """Holds the latest command and odometry (nothing else) and pairs scans with them."""

    def __init__(self, tolerance_s: float):
        if not tolerance_s >= 0:
            raise ValueError(f"pair tolerance must be >= 0 s, got {tolerance_s}")
        self.tolerance_ns = round(tolerance_s * 1e9)
        self._cmd_time: int | None = None
        self._cmd = (NAN, NAN)
        self._odom_time: int | None = None
        self._odom: Odometry | None = None
        self._odom_velocity = (NAN, NAN)

    def add_command(self, log_time: int, v: float, omega: float) -> None:
        self._cmd_time, self._cmd = log_time, (v, omega)

    def add_odometry(self, log_time: int, odom: Odometry) -> None:
        prev, prev_time = self._odom, self._odom_time
        if odom.v != 0.0 or odom.omega != 0.0 or prev is None:
            velocity = (odom.v, odom.omega)  # the twist (the first message's, even if zero)
        else:
            velocity = _pose_velocity(prev, prev_time, odom, log_time)
        self._odom_time, self._odom, self._odom_velocity = log_time, odom, velocity

    def pair_many(self, log_time: np.ndarray, commands: np.ndarray, odometry: np.ndarray
                  ) -> dict[str, np.ndarray]:
        """``pair`` for many scans at once, each given the state it would see.

        ``log_time``: the scans' log times (int64); ``commands``/``odometry``: for each scan,
        the row of the ``command_states``/``odometry_states`` table in force when it comes
        (row 0: this pairer's state before them). Returns the columns v, omega, x, y, theta
        (float64) and source (uint8 codes into ``SOURCES``).
        """
        cmd_time, cmd_v, cmd_w = (c[commands] for c in self._cmd_table)
        odom_time, x, y, theta, odom_v, odom_w = (c[odometry] for c in self._odom_table)
        earliest = log_time - self.tolerance_ns
        odom_fresh = (earliest <= odom_time) & (odom_time <= log_time)  # (none: _NO_TIME)
        use_cmd = (earliest <= cmd_time) & (cmd_time <= log_time)
        use_odom = ~use_cmd & odom_fresh & ~np.isnan(odom_v)
        out = {name: np.where(odom_fresh, value, NAN) for name, value in
               (("x", x), ("y", y), ("theta", theta))}
        out["v"] = np.where(use_cmd, cmd_v, np.where(use_odom, odom_v, NAN))
        out["omega"] = np.where(use_cmd, cmd_w, np.where(use_odom, odom_w, NAN))
        out["source"] = np.where(use_cmd, 0, np.where(use_odom, 1, 2)).astype(np.uint8)
        return out

    def command_states(self, log_time: np.ndarray, v: np.ndarray, omega: np.ndarray) -> None:
        """Start a batch: the command states are this pairer's, then after each of these
        commands in turn (``pair_many`` row i + 1); the pairer keeps the last."""
        now = _NO_TIME if self._cmd_time is None else self._cmd_time
        self._cmd_table = (np.concatenate([[now], log_time]).astype(np.int64),
                           np.concatenate([[self._cmd[0]], v]),
                           np.concatenate([[self._cmd[1]], omega]))
        if len(log_time):
            self.add_command(int(log_time[-1]), float(v[-1]), float(omega[-1]))

    def odometry_states(self, messages: list[tuple[int, Odometry]]) -> None:
        """Start a batch: the odometry states are this pairer's, then after adding each of
        these (log time, odometry) in turn (``pair_many`` row i + 1)."""
        rows = [self._odometry_state()]
        for log_time, odom in messages:
            self.add_odometry(log_time, odom)
            rows.append(self._odometry_state())
        table = list(zip(*rows, strict=True))
        self._odom_table = (np.array(table[0], np.int64),
                            *(np.array(c, np.float64) for c in table[1:]))

    def _odometry_state(self) -> tuple[int, float, float, float, float, float]:
        odom = self._odom
        if self._odom_time is None:  # never fresh, so the rest is never used
            return _NO_TIME, NAN, NAN, NAN, NAN, NAN
        return (self._odom_time, odom.x, odom.y, odom.theta, *self._odom_velocity)

    def pair(self, log_time: int) -> tuple[float, float, str, float, float, float]:
        """(v, omega, cmd_source, x, y, theta) for a scan logged at ``log_time``."""
        earliest = log_time - self.tolerance_ns
        odom_fresh = self._odom_time is not None and earliest <= self._odom_time <= log_time
        odom = self._odom
        pose = (odom.x, odom.y, odom.theta) if odom_fresh else (NAN, NAN, NAN)
        if self._cmd_time is not None and earliest <= self._cmd_time <= log_time:
            return (*self._cmd, "cmd_vel", *pose)
        if odom_fresh and not math.isnan(self._odom_velocity[0]):
            return (*self._odom_velocity, "odom", *pose)
        return (NAN, NAN, "none", *pose)


def _pose_velocity(prev: Odometry, prev_log_time: int, cur: Odometry,
                   log_time: int) -> tuple[float, float]:
    """Forward speed and turn rate between two poses (header stamps, else log times)."""
    dt_ns = cur.stamp_ns - prev.stamp_ns
    if prev.stamp_ns <= 0 or dt_ns <= 0:
        dt_ns = log_time - prev_log_time
    if dt_ns <= 0:
        return NAN, NAN
    dt = dt_ns * 1e-9
    dtheta = wrap_angle(cur.theta - prev.theta)
    heading = prev.theta + dtheta / 2.0  # the chord of a constant-curvature arc
    dx, dy = cur.x - prev.x, cur.y - prev.y
    return (dx * math.cos(heading) + dy * math.sin(heading)) / dt, dtheta / dt
