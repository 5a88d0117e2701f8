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


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _looks_like_header(fields: list[str]) -> bool:
    """A header names columns: no field is a number and the last is no action.

    (Only the first field failing to parse is not enough: a corrupted first data row would then
    be dropped silently as a "header".)
    """
    return not any(_is_number(f) for f in fields) and fields[-1].strip() not in ACTIONS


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
    if n_sensors is not None and n_sensors not in SENSOR_COLUMNS:
        raise ValueError(f"n_sensors must be one of {sorted(SENSOR_COLUMNS)}, got {n_sensors}")
    raw = path.read_bytes()
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]  # a UTF-8 byte order mark, as some editors write
    raw_lines = raw.split(b"\n")
    # Blank lines are allowed only after the last row (and before the first): inside the data a
    # blank line is a bad row, since skipping it silently would shift the sample numbers.
    last_nonblank = max((i for i, b in enumerate(raw_lines, start=1) if b.strip()), default=0)

    had_header = False
    rows: list[list[float]] = []
    actions: list[str] = []
    line_numbers: list[int] = []
    skipped: list[str] = []
    first_data_line: int | None = None
    for number, raw_line in enumerate(raw_lines, start=1):
        problem: str | None = None
        try:
            line = raw_line.decode("utf-8").strip()
        except UnicodeDecodeError as err:
            line = None
            problem = (f"not UTF-8 text: byte 0x{raw_line[err.start]:02x} at column "
                       f"{err.start + 1}")
        if line == "":
            if first_data_line is None or number > last_nonblank:
                continue  # leading/trailing blank lines, or the empty string after a final newline
            problem = "blank line inside the data"
        fields = line.split(",") if line else []
        if (problem is None and first_data_line is None and not had_header
                and _looks_like_header(fields)):
            had_header = True
            continue
        if first_data_line is None:
            first_data_line = number
        if problem is None and n_sensors is None:
            n_sensors = len(fields) - 1
            if n_sensors not in SENSOR_COLUMNS:
                raise UciFormatError(
                    f"{path}:{number}: {len(fields)} fields; a UCI log has 25, 5 or 3 "
                    "(24, 4 or 2 readings + action)"
                )
        if problem is None:
            try:
                readings, action = _parse_row(fields, n_sensors)
            except ValueError as err:
                problem = str(err)
        if problem is not None:
            message = f"{path}:{number}: {problem}"
            if not skip_bad_rows:
                raise UciFormatError(message) from None
            skipped.append(message)
            continue
        rows.append(readings)
        actions.append(action)
        line_numbers.append(number)

    if not rows:
        if not raw.strip():
            raise UciFormatError(f"{path}: empty file, no data rows")
        if skipped:
            raise UciFormatError(f"{path}: no valid data rows ({len(skipped)} bad rows skipped)")
        raise UciFormatError(f"{path}: no data rows after the header")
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
