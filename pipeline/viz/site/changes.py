"""What changed since ``reports/baseline.json``: the regression gate's own comparison, rendered.

The gate (``pipeline.evaluation.regression_gate``) is the one owner of "changed": this module
calls its ``compare`` and keeps the rows it does not call "ok"; it computes no delta or
tolerance of its own.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from html import escape
from typing import Any

from pipeline.evaluation import regression_gate as gate
from pipeline.viz.report import note, table


@dataclass(frozen=True)
class Change:
    group: str
    model: str
    key: str
    baseline: float | None
    current: float | None
    delta: float | None
    n: int | None
    tolerance: float | None
    status: str
    reason: str


def _field(row: Any, *names: str, default: Any = None) -> Any:
    for name in names:
        if hasattr(row, name):
            return getattr(row, name)
    return default


def gate_changes(metrics: Mapping[str, Any], baseline: Mapping[str, Any],
                 known_failures: Mapping[tuple[str, str, str], str] | None = None
                 ) -> tuple[int, list[Change]]:
    """(rows compared, rows outside tolerance or missing or new) from the gate itself.

    Written for the two-sided gate (``compare(metrics, baseline, known_failures)``, rows with
    ``group/model/key/n/tolerance/reason`` and a ``status`` property, ``changed(rows)``); until
    it lands, the one-sided gate's ``status(tolerance)`` method is called the same way."""
    try:
        rows = gate.compare(dict(metrics), dict(baseline), known_failures)
    except TypeError:  # the one-sided gate: compare(metrics, baseline) only
        rows = gate.compare(dict(metrics), dict(baseline))
    tolerance = baseline.get("tolerance", getattr(gate, "DEFAULT_TOLERANCE", None))
    out = []
    for row in rows:
        state = row.status
        state = state(tolerance) if callable(state) else state
        if state == "ok":
            continue
        out.append(Change(
            group=str(_field(row, "group", "config")), model=str(row.model),
            key=str(_field(row, "key", "protocol")), baseline=row.baseline, current=row.current,
            delta=row.delta, n=_field(row, "n"),
            tolerance=_field(row, "tolerance", default=tolerance), status=str(state),
            reason=str(_field(row, "reason", default="") or "")))
    return len(rows), out


def _num(value: float | None, signed: bool = False) -> str:
    if value is None:
        return "–"
    return f"{value:+.4f}" if signed else f"{value:.4f}"


def changes_html(n_compared: int, changes: Sequence[Change]) -> str:
    if not changes:
        return note(f"All {n_compared} gated numbers are within tolerance of "
                    "<code>reports/baseline.json</code>.")
    rows = [[c.group, c.model, c.key, _num(c.baseline), _num(c.current), _num(c.delta, True),
             "–" if c.n is None else c.n, _num(c.tolerance), c.status, c.reason]
            for c in changes]
    css = [["", "", "", "", "", "", "", "",
            "bad" if c.status in ("DROP", "MISSING") else "", ""] for c in changes]
    return (note(f"{len(changes)} of {n_compared} gated numbers are outside tolerance of "
                 "<code>reports/baseline.json</code>, missing, or new, as "
                 "<code>python -m pipeline check</code> reports them. A change that is meant "
                 "(and not a leak) is accepted with <code>python -m pipeline baseline "
                 "--update</code>.")
            + table(["group", "model", "protocol or metric", "baseline", "current", "delta",
                     "n", "tolerance", "status", "reason"], rows, left=3, classes=css))


def changes_summary(n_compared: int, changes: Sequence[Change]) -> str:
    """One line for the summary page."""
    drops = sum(c.status in ("DROP", "MISSING") for c in changes)
    text = (f"{len(changes)} of {n_compared} gated numbers changed since the baseline"
            f" ({drops} dropped or missing)" if changes else
            f"none of {n_compared} gated numbers changed since the baseline")
    return f'<a href="pages/changes.html">What changed</a>: {escape(text)}.'
