"""Import a recorded robot log into the pipeline's one log format, ROS 2 MCAP.

One entry point for every source format, so callers (the ``import`` CLI command, stages) need not
know which reader a file needs: the source's name and kind decide. A ``.log`` file is taken as a
CARMEN log only if its first lines look like one (the suffix is common to many formats).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pipeline.io.bags import bag_kind, convert_bag
from pipeline.io.carmen import convert_carmen
from pipeline.io.carmen_lines import CARMEN_SUFFIXES, looks_like_carmen

SUPPORTED = ("ROS 1 .bag", "ROS 2 .db3", "rosbag2 folder (with metadata.yaml)",
             "CARMEN .clf or .log (plain, .bz2 or .gz)")


def log_kind(src: str | Path) -> str | None:
    """'ros1', 'ros2' or 'carmen' for a log the pipeline can import, else None."""
    src = Path(src)
    name = src.name.lower()
    if src.is_file() and name.endswith(CARMEN_SUFFIXES):
        if ".clf" in name or looks_like_carmen(src):
            return "carmen"
        return None
    return bag_kind(src)


def import_log(src: str | Path, dst: str | Path, **options: Any) -> dict[str, Any]:
    """Convert ``src`` to a ROS 2 MCAP file at ``dst``; returns the converter's report.

    ``options`` go to the converter (``compression``, ``progress``, ``on_empty``; for CARMEN
    also ``no_return``, ``velocity_window_s``). Raises ``FileNotFoundError`` for a missing
    source, ``BadLogError`` (bad input) for a log that cannot be read or would import nothing,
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
