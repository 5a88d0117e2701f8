"""Goals and published figures (``reports/targets.toml``) and the summary rows built from them.

The targets file holds one table per family: ``title`` and ``[[<family>.rows]]``, each row
naming a headline number by its key under ``metrics.json`` ``families.<family>``. A value is
looked up, never typed in. Every row is on its family's page; rows with ``summary = false`` are
left off the summary, which stays one screen (about 40 rows) however many families there are.
A key that is absent (a family not built yet, a number not measured) shows as "not yet
measured", never as 0.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Literal

from pipeline.params import ParamsError, build, read_toml, reject_unknown

NOT_MEASURED = "not yet measured"
NO_PUBLISHED = "no published figure"


@dataclass(frozen=True)
class Target:
    key: str  # under families.<family> in metrics.json
    what: str  # what the number is, in words
    protocol: str  # how it was measured: folds, closed loop in which rooms
    unit: Literal["%", "pp", "", "ms", "s"] = "%"  # % and pp: a fraction shown in per cent
    goal: float | None = None
    better: Literal["higher", "lower"] = "higher"
    published: float | None = None
    source: str = ""  # the study and its table or figure, for the published number
    note: str = ""
    summary: bool = True  # false: on the family's page only, not on the one-screen summary


@dataclass(frozen=True)
class FamilyTargets:
    title: str
    rows: tuple[Target, ...] = field(default_factory=tuple)


def load_targets(path: str | Path) -> dict[str, FamilyTargets]:
    """Parse and check the targets file; errors name the file, the family and the row."""
    raw = read_toml(path)
    out = {}
    for family, table in raw.items():
        where = f"{path} [{family}]"
        if not isinstance(table, Mapping):
            raise ParamsError(f"{where}: expected a table with title and rows")
        reject_unknown(table, ("title", "rows"), where)
        if not isinstance(table.get("title"), str):
            raise ParamsError(f"{where}: needs a title (a string)")
        rows = tuple(build(Target, row, f"{where} rows[{i}]")
                     for i, row in enumerate(table.get("rows", [])))
        keys = [r.key for r in rows]
        if len(set(keys)) != len(keys):
            dup = sorted({k for k in keys if keys.count(k) > 1})
            raise ParamsError(f"{where}: key listed twice: {', '.join(dup)}")
        out[family] = FamilyTargets(table["title"], rows)
    return out


def targets_document(targets: Mapping[str, FamilyTargets]) -> dict:
    """The targets as plain data, copied into metrics.json beside the numbers they judge."""
    return {family: {"title": t.title, "rows": [asdict(r) for r in t.rows]}
            for family, t in targets.items()}


def format_value(value: float | int | None, unit: str) -> str:
    if value is None:
        return NOT_MEASURED
    if unit == "%":
        return f"{100 * value:.1f} %"
    if unit == "pp":
        return f"{100 * value:+.1f} pp"
    if unit in ("ms", "s"):
        return f"{value:.3g} {unit}"
    if isinstance(value, int) or float(value).is_integer():
        return f"{int(value)}"
    return f"{value:.3g}"


def status(value: float | int | None, target: Target) -> str:
    """meets / below (above, for lower-is-better) the goal; without a goal, against the
    published figure; without either, "no published figure"."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return NOT_MEASURED
    reference = target.goal if target.goal is not None else target.published
    if reference is None:
        return NO_PUBLISHED
    ok = value >= reference if target.better == "higher" else value <= reference
    against = "goal" if target.goal is not None else "published"
    if ok:
        return "meets" if against == "goal" else "matches published"
    return ("below" if target.better == "higher" else "above") + (
        "" if against == "goal" else " published")


@dataclass(frozen=True)
class SummaryRow:
    family: str
    family_title: str
    target: Target
    value: float | int | None
    status: str
    has_page: bool


def summary_rows(targets: Mapping[str, FamilyTargets], families: Mapping[str, Mapping],
                 titles: Mapping[str, str]) -> list[SummaryRow]:
    """One row per target, then one per measured number of a family that has no target rows
    (so a family present in metrics.json is never missing from the summary)."""
    rows = []
    order = [*targets, *[f for f in families if f not in targets]]
    for family in order:
        numbers = families.get(family, {})
        title = titles.get(family) or (targets[family].title if family in targets else family)
        spec = targets.get(family)
        wanted: Sequence[Target] = spec.rows if spec is not None else ()
        if family in families and not wanted:
            wanted = [Target(key=k, what=k, protocol="see the family page", unit="")
                      for k in list(numbers)[:3]]
        for t in wanted:
            value = numbers.get(t.key)
            rows.append(SummaryRow(family, title, t, value, status(value, t),
                                   family in families))
    return rows


def counts(rows: Sequence[SummaryRow]) -> dict[str, int]:
    out: dict[str, int] = {}
    for r in rows:
        out[r.status] = out.get(r.status, 0) + 1
    return out

