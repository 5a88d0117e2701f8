"""Read and write the UCI Wall-Following Robot Navigation log format.

One row per sample, comma separated: n sensor readings in metres, then the commanded action.
The published files differ in small ways (LF or CRLF, no newline after the last row, one copy
with a header line), so the reader accepts all of them; anything else is an error that names the
file and line, because a silently dropped or mis-parsed row shifts every later sample in time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

#: The commanded actions, in the order the report and confusion matrices use.
ACTIONS: tuple[str, ...] = (
    "Move-Forward",
    "Slight-Right-Turn",
    "Sharp-Right-Turn",
    "Slight-Left-Turn",
)
SAMPLE_RATE_HZ = 9.0

#: Column names per sensor count: the 24 ring sonars, or the published simplified distances.
SENSOR_COLUMNS: dict[int, tuple[str, ...]] = {
    24: tuple(f"S{i}" for i in range(1, 25)),
    4: ("SD_front", "SD_left", "SD_right", "SD_back"),
    2: ("SD_front", "SD_left"),
}


class UciFormatError(ValueError):
    """A UCI log that cannot be read; the message names the file and line."""


@dataclass
class UciReadResult:
    table: pd.DataFrame
    path: Path
    n_sensors: int
    had_header: bool
    skipped: list[str] = field(default_factory=list)  # "file:line: reason", when skipping


def _parse_row(fields: list[str], n_sensors: int) -> tuple[list[float], str]:
    """Return (readings, action) or raise ValueError saying what is wrong with the row."""
    if len(fields) != n_sensors + 1:
        raise ValueError(
            f"expected {n_sensors + 1} fields ({n_sensors} readings + action), got {len(fields)}"
        )
    readings = []
    for col, text in enumerate(fields[:-1], start=1):
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"field {col} is not a number: {text.strip()!r}") from None
        if math.isnan(value) or math.isinf(value):
            raise ValueError(f"field {col} is not a finite reading: {text.strip()!r}")
        if value < 0:
            raise ValueError(f"field {col} is a negative distance: {value}")
        readings.append(value)
    action = fields[-1].strip()
    if action not in ACTIONS:
        raise ValueError(f"unknown action {action!r} (expected one of {', '.join(ACTIONS)})")
    return readings, action


def _looks_like_header(fields: list[str]) -> bool:
    try:
        float(fields[0])
    except ValueError:
        return True
    return False


def read_uci(
    path: str | Path, n_sensors: int | None = None, skip_bad_rows: bool = False
) -> UciReadResult:
    """Parse a UCI wall-following log into the canonical table.

    Columns: ``sample`` (0-based index in time order), ``t`` (seconds, ``sample / 9``), one float
    column per sensor (see ``SENSOR_COLUMNS``), ``action``. ``n_sensors`` defaults to what the
    first data row holds. A bad row raises ``UciFormatError`` unless ``skip_bad_rows``, in which
    case it is left out and listed in ``skipped``; sample indices then stay those of the file
    (a gap in ``sample`` shows where rows were dropped).
    """
    path = Path(path)
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise UciFormatError(f"{path}: not UTF-8 text at byte offset {err.start}") from None
    lines = text.split("\n")

    had_header = False
    rows: list[list[float]] = []
    actions: list[str] = []
    line_numbers: list[int] = []
    skipped: list[str] = []
    first_data_line: int | None = None
    for number, line in enumerate(lines, start=1):
        line = line.rstrip("\r").strip()
        if not line:
            continue  # trailing blank lines, or the empty string after a final newline
        fields = line.split(",")
        if not rows and not had_header and not skipped and _looks_like_header(fields):
            had_header = True
            continue
        if first_data_line is None:
            first_data_line = number
        if n_sensors is None:
            n_sensors = len(fields) - 1
            if n_sensors not in SENSOR_COLUMNS:
                raise UciFormatError(
                    f"{path}:{number}: {len(fields)} fields; a UCI log has 25, 5 or 3 "
                    "(24, 4 or 2 readings + action)"
                )
        try:
            readings, action = _parse_row(fields, n_sensors)
        except ValueError as err:
            message = f"{path}:{number}: {err}"
            if not skip_bad_rows:
                raise UciFormatError(message) from None
            skipped.append(message)
            continue
        rows.append(readings)
        actions.append(action)
        line_numbers.append(number)

    if not rows:
        raise UciFormatError(f"{path}: no data rows")
    assert n_sensors is not None and first_data_line is not None
    sample = np.asarray(line_numbers, dtype=np.int64) - first_data_line
    table = pd.DataFrame(np.asarray(rows, dtype=np.float64), columns=SENSOR_COLUMNS[n_sensors])
    table.insert(0, "t", sample / SAMPLE_RATE_HZ)
    table.insert(0, "sample", sample)
    table["action"] = pd.Categorical(actions, categories=ACTIONS)
    return UciReadResult(table, path, n_sensors, had_header, skipped)


def format_uci(
    readings: np.ndarray,
    actions: Sequence[str],
    line_ending: str = "\n",
    final_newline: bool = True,
) -> str:
    """Render rows in the UCI format: readings with 3 decimals (as published), then the action."""
    lines = [
        ",".join(f"{v:.3f}" for v in row) + "," + action
        for row, action in zip(readings, actions, strict=True)
    ]
    body = line_ending.join(lines)
    return body + line_ending if final_newline else body


def sensor_matrix(table: pd.DataFrame) -> tuple[pd.DataFrame, np.ndarray]:
    """The sensor columns of a canonical table (in ring/arc order) and the actions as str."""
    columns = [c for c in table.columns if c not in ("sample", "t", "action")]
    return table[columns].astype(np.float64), table["action"].to_numpy(dtype=str)
