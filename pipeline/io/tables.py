"""Read a plain data table (Parquet or CSV) for command-line model fitting."""

from __future__ import annotations

from pathlib import Path

import pandas as pd


class TableError(ValueError):
    """A table that cannot be used; the message names the file (and column)."""


def read_table(path: str | Path) -> pd.DataFrame:
    path = Path(path)
    if not path.exists():
        raise TableError(f"{path}: no such file")
    suffix = path.suffix.lower()
    try:
        if suffix == ".parquet":
            return pd.read_parquet(path, engine="pyarrow")
        if suffix == ".csv":
            return pd.read_csv(path)
    except (OSError, ValueError) as err:
        raise TableError(f"{path}: cannot read as {suffix[1:]}: {err}") from None
    raise TableError(f"{path}: expected a .parquet or .csv table, got {suffix or 'no suffix'}")
