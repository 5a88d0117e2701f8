"""File hashes (and the project imports each source file makes) remembered between runs.

Deciding that nothing needs to run means hashing every input, output and code file. As make
and DVC do, a file whose size, modification time and inode match the last hash is not read
again; any difference, or a file modified within the last two seconds of being hashed (its time
stamp may not yet tell a later write apart), is hashed afresh.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from pipeline.io import artifacts

#: A file changed this recently may change again within the time stamp's resolution.
RACY_S = 2.0


class FileCache:
    """``hash(path)`` and ``get/put(path, key)`` for per-file facts, saved to one JSON file."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._entries: dict[str, dict[str, Any]] = {}
        self._dirty = False
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
            if isinstance(data, dict) and data.get("version") == 1:
                self._entries = data["files"]
        except (OSError, ValueError, KeyError):
            pass  # no cache yet, or an unreadable one: everything is hashed again

    @staticmethod
    def _stamp(stat: os.stat_result) -> list[int]:
        return [stat.st_size, stat.st_mtime_ns, stat.st_ino]

    def _entry(self, path: Path) -> dict[str, Any]:
        key = str(path.resolve())
        stat = path.stat()
        stamp = self._stamp(stat)
        entry = self._entries.get(key)
        if entry is None or entry["stamp"] != stamp:
            entry = {"stamp": stamp, "sha256": artifacts.file_hash(path)}
            if time.time() - stat.st_mtime_ns / 1e9 < RACY_S:
                return entry  # correct now, but not remembered
            self._entries[key] = entry
            self._dirty = True
        return entry

    def hash(self, path: str | Path) -> str:
        return self._entry(Path(path))["sha256"]

    def get(self, path: str | Path, key: str) -> Any:
        """A fact remembered about the file's current content, or None."""
        return self._entry(Path(path)).get(key)

    def put(self, path: str | Path, key: str, value: Any) -> None:
        path = Path(path)
        entry = self._entry(path)
        entry[key] = value
        if str(path.resolve()) in self._entries:
            self._dirty = True

    def content_hash(self, path: str | Path) -> str:
        """``artifacts.content_hash`` with remembered file hashes."""
        return artifacts.content_hash(path, hasher=self.hash)

    def save(self) -> None:
        if not self._dirty:
            return
        live = {k: v for k, v in self._entries.items() if os.path.exists(k)}
        artifacts.write_text(self.path, json.dumps({"version": 1, "files": live}))
        self._dirty = False
