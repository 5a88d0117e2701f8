"""Import a recorded robot log into the pipeline's one log format, ROS 2 MCAP.

One entry point for every source format, so callers (the ``import`` CLI command, stages) need not
know which reader a file needs: the source's name and kind decide.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pipeline.io.bags import bag_kind, convert_bag
from pipeline.io.carmen import convert_carmen

SUPPORTED = ("ROS 1 .bag", "ROS 2 .db3", "rosbag2 folder (with metadata.yaml)",
             "CARMEN .clf or .clf.bz2")


def log_kind(src: str | Path) -> str | None:
    """'ros1', 'ros2' or 'carmen' for a log the pipeline can import, else None."""
    src = Path(src)
    if src.is_file() and src.name.lower().endswith((".clf", ".clf.bz2")):
        return "carmen"
    return bag_kind(src)


def import_log(src: str | Path, dst: str | Path, **options: Any) -> dict[str, Any]:
    """Convert ``src`` to a ROS 2 MCAP file at ``dst``; returns the converter's report.

    ``options`` go to the converter (``compression``, ``progress``; for CARMEN also
    ``no_return``, ``velocity_window_s``). Raises ``FileNotFoundError`` for a missing source
    and ``ValueError`` naming the file and the supported kinds for anything else.
    """
    src = Path(src)
    if not src.exists():
        raise FileNotFoundError(f"{src}: no such log file or folder")
    kind = log_kind(src)
    if kind == "carmen":
        return convert_carmen(src, dst, **options)
    if kind in ("ros1", "ros2"):
        return convert_bag(src, dst, **options)
    raise ValueError(f"{src}: unknown log type; supported: {', '.join(SUPPORTED)}")
