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
from pipeline.viz.report import details, note, table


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


def gate_changes(metrics: Mapping[str, Any], baseline: Mapping[str, Any],
                 known_failures: Mapping[str, str] | None = None) -> tuple[int, list[Change]]:
    """(rows compared, rows the gate calls changed: outside tolerance, missing, new, a present
    class never recalled, or a known failure), in the gate's own terms."""
    # The reduced closed loop is recomputed by `make test`, not by the run this report shows.
    rows = gate.compare(metrics, baseline, known_failures, exclude=gate.not_measured_in(metrics))
    return len(rows), [
        Change(group=r.group, model=r.model, key=r.key, baseline=r.baseline, current=r.current,
               delta=r.delta, n=r.n, tolerance=r.tolerance, status=r.status, reason=r.reason)
        for r in gate.changed(rows)]


def _num(value: float | None, signed: bool = False) -> str:
    if value is None:
        return "–"
    return f"{value:+.4f}" if signed else f"{value:.4f}"


def _table(changes: Sequence[Change]) -> str:
    rows = [[c.group, c.model, c.key, _num(c.baseline), _num(c.current), _num(c.delta, True),
             "–" if c.n is None else c.n, _num(c.tolerance), c.status, c.reason]
            for c in changes]
    css = [["", "", "", "", "", "", "", "",
            "bad" if c.status in gate.FAILING else "", ""] for c in changes]
    return table(["group", "model", "protocol or metric", "baseline", "current", "delta",
                  "n", "tolerance", "status", "reason"], rows, left=3, classes=css)


def changes_html(n_compared: int, changes: Sequence[Change]) -> str:
    moved = [c for c in changes if c.status != "known failure"]
    known = [c for c in changes if c.status == "known failure"]
    if moved:
        head = (note(f"{len(moved)} of {n_compared} gated numbers are outside tolerance of "
                     "<code>reports/baseline.json</code> (either way: a rise may be a leak), "
                     "missing, new, or a present class never recalled, as <code>python -m "
                     "pipeline check</code> reports them. The tolerance of a row is two "
                     "standard errors of its proportion (n: its sample size). A change that is "
                     "meant is accepted with <code>python -m pipeline baseline --update</code>.")
                + _table(moved))
    else:
        head = note(f"All {n_compared} gated numbers are within tolerance of "
                    "<code>reports/baseline.json</code>.")
    if known:
        by_reason: dict[str, list[Change]] = {}
        for c in known:
            by_reason.setdefault(c.reason, []).append(c)
        head += ("<h2>Known failures</h2>"
                 + note(f"{len(known)} rows at recall 0 for a class that is present, accepted "
                        "with the reason given under <code>[gate.known_failures]</code> in "
                        "params.toml (one line per reason; the rows are folded).")
                 + "<table><tr><th class='l'>reason</th><th>rows</th></tr>"
                 + "".join(f"<tr><td class='l'>{escape(reason)}"
                           + details("which rows" if len(rows) > 1 else "which row",
                                     "<br>".join(escape(f"{c.group}/{c.model}/{c.key}")
                                                 for c in rows))
                           + f"</td><td>{len(rows)}</td></tr>"
                           for reason, rows in by_reason.items())
                 + "</table>")
    return head


def changes_summary(n_compared: int, changes: Sequence[Change]) -> str:
    """One line for the summary page."""
    moved = sum(c.status != "known failure" for c in changes)
    known = len(changes) - moved
    text = (f"{moved} of {n_compared} gated numbers changed since the baseline"
            if moved else f"none of {n_compared} gated numbers changed since the baseline")
    if known:
        text += f"; {known} known failures, with reasons"
    return f'<a href="pages/changes.html">What changed</a>: {escape(text)}.'
