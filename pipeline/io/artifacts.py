"""Read and write pipeline artifacts: atomically, by file type, with content hashes.

Every write goes to a temporary file in the destination folder and is renamed into place, so a
stage that fails (or a machine that stops) never leaves a half-written artifact behind: readers
see the old file or the new one, nothing in between.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # numpy and pandas load on first use: deciding what to re-run needs neither
    import pandas as pd

# mkstemp/mkdtemp create private (0600/0700) entries; artifacts get the usual umask-based modes.
_UMASK = os.umask(0o022)
os.umask(_UMASK)
FILE_MODE = 0o666 & ~_UMASK
DIR_MODE = 0o777 & ~_UMASK


@contextmanager
def atomic_path(path: str | Path, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it over ``path`` if the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f"{suffix}.tmp",
                                    dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_bytes(path: str | Path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | Path, text: str) -> None:
    write_bytes(path, text.encode("utf-8"))


def _jsonable(obj: Any) -> Any:
    """Turn numpy scalars/arrays into plain JSON values; NaN/inf become null (JSON has none)."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if type(obj).__module__ != "numpy":
        return None if isinstance(obj, float) and not math.isfinite(obj) else obj
    import numpy as np

    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def to_json(obj: Any) -> str:
    return json.dumps(_jsonable(obj), indent=1, sort_keys=True, allow_nan=False) + "\n"


def write_json(path: str | Path, obj: Any) -> None:
    write_text(path, to_json(obj))


def read_json(path: str | Path) -> Any:
    return json.loads(Path(path).read_text(encoding="utf-8"))


def write_parquet(path: str | Path, table: pd.DataFrame) -> None:
    with atomic_path(path, suffix=".parquet") as tmp:
        table.to_parquet(tmp, engine="pyarrow", index=False)


def read_parquet(path: str | Path) -> pd.DataFrame:
    import pandas as pd

    return pd.read_parquet(path, engine="pyarrow")


def write_directory(path: str | Path, files: dict[str, bytes | Path]) -> None:
    """Replace the folder ``path`` by one holding ``files``, all or nothing.

    A value is the file's bytes, or the Path of a finished file to move in (for artifacts
    written by streaming, too large to hold in memory)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    old = path.with_name(f".{path.name}.old")
    try:
        os.chmod(tmp, DIR_MODE)
        for name, data in files.items():
            file = tmp / name
            file.parent.mkdir(parents=True, exist_ok=True)
            if isinstance(data, Path):
                shutil.move(data, file)
                os.chmod(file, FILE_MODE)
                with contextlib.suppress(OSError):  # the writer's scratch folder, once empty
                    data.parent.rmdir()
            else:
                file.write_bytes(data)
        # A write that stopped between the two renames below left ``old`` behind (and maybe no
        # ``path``): renaming onto a non-empty folder fails, so restore or clear it first.
        if old.exists() and not path.exists():
            os.replace(old, path)
        shutil.rmtree(old, ignore_errors=True)
        if path.exists():
            os.replace(path, old)
        try:
            os.replace(tmp, path)
        except BaseException:
            if old.exists() and not path.exists():
                os.replace(old, path)  # put the previous folder back
            raise
        shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def save(path: str | Path, value: Any) -> None:
    """Write an artifact by the kind its path names: .parquet, .json, a folder, or text/bytes."""
    path = Path(path)
    if path.suffix == ".parquet":
        write_parquet(path, value)
    elif path.suffix == ".json":
        write_json(path, value)
    elif isinstance(value, dict):
        write_directory(path, value)
    elif isinstance(value, bytes):
        write_bytes(path, value)
    elif isinstance(value, str):
        write_text(path, value)
    else:
        raise TypeError(f"cannot save {type(value).__name__} to {path}")


def load(path: str | Path) -> Any:
    """Read an artifact written by ``save``; raw logs and other files come back as their Path."""
    path = Path(path)
    if path.suffix == ".parquet":
        return read_parquet(path)
    if path.suffix == ".json":
        return read_json(path)
    return path


def file_hash(path: str | Path) -> str:
    """SHA-256 of one file's bytes."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def tree_hash(entries: list[tuple[str, str]]) -> str:
    """Hash of a folder from its (relative name, file hash) pairs in sorted order; the name and
    a separator delimit each entry, so {"a": b"bc"} and {"ab": b"c"} differ."""
    digest = hashlib.sha256()
    for name, file_digest in sorted(entries):
        digest.update(name.encode() + b"\0" + file_digest.encode() + b"\n")
    return digest.hexdigest()


def folder_files(path: str | Path) -> list[Path]:
    """Every file under a folder, sorted (hidden scratch entries of atomic writes included)."""
    return sorted(p for p in Path(path).rglob("*") if p.is_file())


def content_hash(path: str | Path, hasher: Any = file_hash) -> str:
    """SHA-256 of a file's bytes, or a folder's hash over its file names and file hashes.

    ``hasher`` maps a file to its hash (the runner passes one that reuses earlier hashes of
    files whose size and modification time have not changed)."""
    path = Path(path)
    if not path.is_dir():
        return hasher(path)
    return tree_hash([(file.relative_to(path).as_posix(), hasher(file))
                      for file in folder_files(path)])
