"""The static transforms (``/tf_static``) of an MCAP log: where each sensor frame is mounted.

A scan's ranges are measured from its scanner; features that speak of "left of the robot" or
"near the robot" need the scanner's pose in the robot frame, which a ROS log states once, as a
latched ``tf2_msgs/msg/TFMessage`` on ``/tf_static`` (the CARMEN import writes one from the logged
laser and robot poses). Chains (base_link -> mount -> laser) are composed; only the planar part
is kept (x, y, yaw), and a transform with roll or pitch is reported, as a scanner mounted upside
down reverses its beam order, which a yaw cannot express.
"""

from __future__ import annotations

import logging
import math
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from pipeline.io.mcap_stream import open_mcap

TF_STATIC_TOPIC = "/tf_static"
TF_TYPE = "tf2_msgs/msg/TFMessage"
log = logging.getLogger(__name__)


@contextmanager
def _quiet(name: str):
    """This pass re-reads a file the ingest reads again: its damage is reported once, there."""
    logger = logging.getLogger(name)
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def _planar(t: Any) -> tuple[float, float, float, bool]:
    q, p = t.transform.rotation, t.transform.translation
    yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
    tilted = abs(q.x) > 1e-6 or abs(q.y) > 1e-6
    return float(p.x), float(p.y), yaw, tilted


def read_static_transforms(path: str | Path) -> dict[str, dict[str, Any]]:
    """child frame -> {parent, x, y, yaw, tilted}: the latest transform of each child frame in
    ``/tf_static``, composed up to the frame that has no parent (``parent`` is that root)."""
    from pipeline.io.ros_messages import ros2_typestore

    path = Path(path)
    direct: dict[str, tuple[str, float, float, float, bool]] = {}
    store = ros2_typestore()
    with _quiet("pipeline.io.mcap_stream"), open_mcap(path) as mlog:
        if mlog.summary is not None and mlog.channels and not any(
                c.topic == TF_STATIC_TOPIC for c in mlog.channels.values()):
            return {}

        def wanted(channel, schema) -> bool:
            return channel.topic == TF_STATIC_TOPIC and schema is not None \
                and schema.name == TF_TYPE and channel.message_encoding == "cdr"

        for _, _, message in mlog.iter_messages(wanted):
            try:
                msg = store.deserialize_cdr(message.data, TF_TYPE)
            except Exception as err:  # a damaged transform costs the poses, not the log
                log.warning("%s: %s message at log time %d ns does not decode (%s: %s); "
                            "ignored", path, TF_STATIC_TOPIC, message.log_time,
                            type(err).__name__, err)
                continue
            for t in msg.transforms:
                direct[t.child_frame_id] = (t.header.frame_id, *_planar(t))
    return {child: _compose(child, direct) for child in direct}


def _compose(child: str, direct: dict[str, tuple[str, float, float, float, bool]]
             ) -> dict[str, Any]:
    x = y = yaw = 0.0
    tilted = False
    frame, seen = child, set()
    while frame in direct and frame not in seen:
        seen.add(frame)
        parent, px, py, pyaw, ptilt = direct[frame]
        c, s = math.cos(pyaw), math.sin(pyaw)
        x, y, yaw = px + c * x - s * y, py + s * x + c * y, math.remainder(pyaw + yaw, math.tau)
        tilted |= ptilt
        frame = parent
    return {"parent": frame, "x": x, "y": y, "yaw": yaw, "tilted": tilted}
