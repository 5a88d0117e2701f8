"""One run at a time per project: a lock file in ``build/`` naming its holder.

Two ``make all`` started together would otherwise run the same stages and race on the same
files. As DVC does, the second one stops at once with the holder's pid and start time; a lock
left by a process that no longer exists (killed, machine restarted) is cleared.
"""

from __future__ import annotations

import json
import os
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


class BuildLockedError(RuntimeError):
    """Another live process holds the project's build lock."""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, but belongs to another user
        return True
    return True


def _holder(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def _is_stale(holder: dict | None, path: Path) -> bool:
    if holder is None:
        # Unreadable: a writer that died between creating and filling the file, or one still
        # filling it. Only an old one is stale.
        try:
            return time.time() - path.stat().st_mtime > 10
        except FileNotFoundError:
            return True
    if holder.get("host") != socket.gethostname():
        return False  # a process on another machine sharing the folder: cannot tell, keep it
    return not _alive(int(holder.get("pid", -1)))


@contextmanager
def build_lock(path: str | Path, command: str = "") -> Iterator[Path]:
    """Hold the lock file ``path`` for the block; raise BuildLockedError if a live one has it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    me = {"pid": os.getpid(), "host": socket.gethostname(),
          "started": time.strftime("%Y-%m-%d %H:%M:%S %z"), "command": command}
    for _attempt in range(3):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            holder = _holder(path)
            if _is_stale(holder, path):
                path.unlink(missing_ok=True)
                continue
            who = (f"pid {holder.get('pid')} on {holder.get('host')}, started "
                   f"{holder.get('started')} ({holder.get('command') or 'a pipeline run'})"
                   if holder else "a process that is starting")
            raise BuildLockedError(f"{path}: another run holds the build lock: {who}; wait for it "
                              "to finish (or, if that process is gone, delete the file)") from None
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            json.dump(me, handle)
        break
    else:
        raise BuildLockedError(f"{path}: could not take the build lock")
    try:
        yield path
    finally:
        holder = _holder(path)
        if holder is not None and holder.get("pid") == me["pid"]:
            path.unlink(missing_ok=True)
