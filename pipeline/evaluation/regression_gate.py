"""The regression gate: every gated number against the committed baseline, in both directions.

A number may fail two ways. It *drops* below its baseline by more than its tolerance: the model
got worse. Or it *rises* above it by more than its tolerance: a change nobody explained, and
the usual cause of a number that jumps up is a leak (cut points learned outside the folds,
shuffled folds where blocked ones belong). Both fail until the baseline is updated on purpose
(``python -m pipeline baseline --update``), as DVC's ``metrics diff`` shows both directions.

Tolerance is per row, from the row's sample size, and the rule is here in code, not a number in
the file it guards: two binomial standard errors of the baseline proportion (Agresti-Coull, so
a proportion of 0 or 1 still has a spread), never less than the floor stored in the baseline
(``baseline --tolerance``). A 15-sample row tolerates a sample or two; a 5,456-sample row stays
within about a percentage point. A per-class recall row's sample size is that class's support.

Rows that could never fail are not allowed to hide: a present class with recall 0 fails the
gate unless ``[gate.known_failures]`` in params.toml lists it with a reason (glob patterns over
``group/model/key``), and the report shows the list.
"""

from __future__ import annotations

import fnmatch
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass

DEFAULT_FLOOR = 0.005  # half a percentage point
#: Standard errors a row may move before it counts as changed.
Z = 2.0
#: Groups only ``make test`` recomputes (the reduced closed loop of
#: ``stages.replay_closed_loop.gate_results``): ``check`` on metrics.json leaves them out.
TEST_ONLY_GROUPS = ("closed_loop_ci/",)


def not_measured_in(metrics: Mapping) -> tuple[str, ...]:
    """The test-only groups a metrics document does not carry (metrics.json of a pipeline
    run has no reduced closed loop): pass as ``compare(..., exclude=...)``."""
    return () if "closed_loop_ci" in metrics else TEST_ONLY_GROUPS


#: Statuses that fail the gate.
FAILING = ("DROP", "ROSE", "MISSING", "ZERO", "new")
STATUS_TEXT = {
    "ok": "within tolerance",
    "DROP": "fell below baseline - tolerance",
    "ROSE": "rose above baseline + tolerance: check for leakage, then "
            "`python -m pipeline baseline --update`",
    "MISSING": "in the baseline, not measured now",
    "new": "not in the baseline: check it, then `python -m pipeline baseline --update`",
    "ZERO": "a present class is never recalled: fix the model or list the row under "
            "[gate.known_failures] in params.toml with the reason",
    "known failure": "listed under [gate.known_failures]",
}


@dataclass(frozen=True)
class Gated:
    """One gated number as measured: a proportion, its sample size, or its own standard error
    (for numbers that are not a proportion of independent samples)."""

    value: float
    n: int | None = None
    se: float | None = None
    per_class: bool = False  # a per-class recall: 0 means a present class is never recalled


def tolerance(value: float, n: int | None, se: float | None, floor: float) -> float:
    """Z standard errors of ``value`` (Agresti-Coull for a proportion of n), at least ``floor``."""
    if se is None and n:
        p = min(max(value, 0.0), 1.0)
        p_adj = (p * n + 2.0) / (n + 4.0)
        se = math.sqrt(p_adj * (1.0 - p_adj) / (n + 4.0))
    return max(floor, Z * se) if se is not None else floor


@dataclass(frozen=True)
class GateRow:
    group: str  # "24", "danger/fused", "closed_loop/uci_room", ...
    model: str
    key: str  # protocol, or metric name ("accuracy", "recall:dangerous", ...)
    baseline: float | None
    current: float | None
    n: int | None
    tolerance: float
    per_class: bool = False
    reason: str = ""  # why a known failure is accepted, from [gate.known_failures]

    @property
    def name(self) -> str:
        return f"{self.group}/{self.model}/{self.key}"

    @property
    def delta(self) -> float | None:
        if self.baseline is None or self.current is None:
            return None
        return self.current - self.baseline

    @property
    def status(self) -> str:
        if self.current is None:
            return "MISSING"
        if self.baseline is None:
            return "new"
        if self.current < self.baseline - self.tolerance:
            return "DROP"
        if self.current > self.baseline + self.tolerance:
            return "ROSE"
        if self.per_class and self.current <= 0.0:
            return "known failure" if self.reason else "ZERO"
        return "ok"

    def as_dict(self) -> dict:
        return {**asdict(self), "name": self.name, "delta": self.delta, "status": self.status,
                "meaning": STATUS_TEXT[self.status]}


# --- what is gated -------------------------------------------------------------------------------


def _support(entry: Mapping) -> dict[str, int]:
    """Per-class support from a confusion matrix (rows = true class)."""
    labels, matrix = entry.get("labels"), entry.get("confusion_matrix")
    if not labels or not matrix:
        return {}
    return {str(label): int(sum(row)) for label, row in zip(labels, matrix, strict=True)}


def _classifier_rows(entry: Mapping, accuracy_key: str, prefix: str) -> dict[str, Gated]:
    out = {accuracy_key: Gated(float(entry["accuracy"]), entry.get("n_test"))}
    support = _support(entry)
    for label, recall in (entry.get("per_class_recall") or {}).items():
        if support.get(label, 0) > 0 and recall is not None:
            out[f"{prefix}recall:{label}"] = Gated(float(recall), support[label], per_class=True)
    return out


def gated_numbers(metrics: Mapping) -> dict[tuple[str, str, str], Gated]:
    """Every gated number of a metrics document (``reports/metrics.json``, or the sections of
    it a test recomputes): UCI accuracy and per-class recall per (config, model, protocol);
    danger classifiers' accuracy and per-class recall per (variant, model); closed-loop
    success rate and median in-band fraction per (scenario, controller)."""
    out: dict[tuple[str, str, str], Gated] = {}
    for config, models in metrics.get("uci", {}).items():
        for model, protocols in models.items():
            for protocol, entry in protocols.items():
                if not isinstance(entry, Mapping):
                    raise ValueError(f"uci/{config}/{model}/{protocol}: expected a metrics "
                                     f"table, got {entry!r}")
                for key, gated in _classifier_rows(entry, protocol, f"{protocol}/").items():
                    out[(config, model, key)] = gated
    for variant, models in metrics.get("danger", {}).get("variants", {}).items():
        for model, entry in models.items():
            for key, gated in _classifier_rows(entry, "accuracy", "").items():
                out[(f"danger/{variant}", model, key)] = gated
    for scenario, controllers in metrics.get("closed_loop_ci", {}).items():
        for controller, entry in controllers.items():
            for key, value in entry.items():
                if isinstance(value, Mapping):
                    out[(f"closed_loop_ci/{scenario}", controller, key)] = Gated(
                        float(value["value"]), value.get("n"), value.get("se"))
    return out


def closed_loop_section(results: Mapping) -> dict:
    """The ``closed_loop_ci`` section from the reduced closed loop's results (controller ->
    scenario -> {n_runs, success_rate, median_in_band, in_band_fractions}): the success rate
    is a proportion of the runs; the median in-band fraction carries its own standard error
    (1.2533 s / sqrt(n), the normal approximation for a median), since its spread is not a
    binomial one."""
    section: dict = {}
    for controller, scenarios in results.items():
        for scenario, entry in scenarios.items():
            n = int(entry["n_runs"])
            fractions = [float(f) for f in entry["in_band_fractions"]]
            mean = sum(fractions) / n
            sd = math.sqrt(sum((f - mean) ** 2 for f in fractions) / max(n - 1, 1))
            section.setdefault(scenario, {})[controller] = {
                "success_rate": {"value": float(entry["success_rate"]), "n": n},
                "median_in_band": {"value": float(entry["median_in_band"]),
                                   "se": 1.2533 * sd / math.sqrt(n)},
            }
    return {"closed_loop_ci": section}


# --- baseline ------------------------------------------------------------------------------------


def make_baseline(metrics: Mapping, floor: float = DEFAULT_FLOOR) -> dict:
    """The baseline document: the floor and every gated number with its sample size."""
    numbers = gated_numbers(metrics)
    if not numbers:
        raise ValueError("no gated numbers found (expected 'uci', 'danger' or "
                         "'closed_loop_ci' sections)")
    rows = []
    for (group, model, key), g in sorted(numbers.items()):
        row = {"group": group, "model": model, "key": key, "value": round(g.value, 6)}
        row.update({k: v for k, v in (("n", g.n), ("se", g.se)) if v is not None})
        if g.per_class:
            row["per_class"] = True
        rows.append(row)
    return {"tolerance_floor": floor, "rows": rows}


def baseline_numbers(baseline: Mapping) -> dict[tuple[str, str, str], Gated]:
    if "rows" not in baseline:
        raise ValueError("baseline has no 'rows' (an older format): regenerate it with "
                         "`python -m pipeline baseline --update`")
    return {(r["group"], r["model"], r["key"]): Gated(float(r["value"]), r.get("n"), r.get("se"),
                                                      bool(r.get("per_class")))
            for r in baseline["rows"]}


# --- comparison ----------------------------------------------------------------------------------


def _reason(name: str, known_failures: Mapping[str, str]) -> str:
    for pattern, reason in known_failures.items():
        if fnmatch.fnmatchcase(name, pattern):
            return reason
    return ""


def compare(metrics: Mapping, baseline: Mapping,
            known_failures: Mapping[str, str] | None = None,
            groups: Iterable[str] | None = None,
            exclude: Iterable[str] = ()) -> list[GateRow]:
    """Every row of the baseline and of the metrics, compared; ``groups`` (prefixes such as
    "danger/") limits both sides to the sections a caller recomputed, ``exclude`` drops
    sections it did not."""
    current, base = gated_numbers(metrics), baseline_numbers(baseline)
    if groups is not None:
        prefixes = tuple(groups)
        current = {k: v for k, v in current.items() if k[0].startswith(prefixes)}
        base = {k: v for k, v in base.items() if k[0].startswith(prefixes)}
    if exclude := tuple(exclude):
        current = {k: v for k, v in current.items() if not k[0].startswith(exclude)}
        base = {k: v for k, v in base.items() if not k[0].startswith(exclude)}
    floor = float(baseline.get("tolerance_floor", DEFAULT_FLOOR))
    known = dict(known_failures or {})
    rows = []
    for key in sorted(set(current) | set(base)):
        b, c = base.get(key), current.get(key)
        ref = b or c
        name = "/".join(key)
        rows.append(GateRow(
            *key, baseline=b.value if b else None, current=c.value if c else None,
            n=ref.n, tolerance=tolerance(ref.value, ref.n, ref.se, floor),
            per_class=ref.per_class, reason=_reason(name, known)))
    return rows


def changed(rows: Iterable[GateRow]) -> list[GateRow]:
    """Rows whose status is not "ok" (known failures included, so they stay visible)."""
    return [r for r in rows if r.status != "ok"]


def failures(rows: Iterable[GateRow]) -> list[GateRow]:
    return [r for r in rows if r.status in FAILING]


def unused_known_failures(rows: Iterable[GateRow], known_failures: Mapping[str, str]) -> list[str]:
    """Patterns that match no failing row any more: the model was fixed, drop the entry."""
    names = [r.name for r in rows if r.status == "known failure"]
    return [p for p in known_failures if not any(fnmatch.fnmatchcase(n, p) for n in names)]


def known_failures_from(params: Mapping) -> dict[str, str]:
    """``[gate.known_failures]`` of a parsed params.toml: {pattern: reason}."""
    gate = params.get("gate", {})
    unknown = set(gate) - {"known_failures"}
    if unknown:
        raise ValueError(f"[gate]: unknown key {sorted(unknown)[0]!r}; known keys: known_failures")
    known = gate.get("known_failures", {})
    for pattern, reason in known.items():
        if not isinstance(reason, str) or not reason.strip():
            raise ValueError(f"[gate.known_failures] {pattern!r}: give the reason as text")
    return dict(known)


def format_rows(rows: Iterable[GateRow]) -> str:
    fmt = lambda v: f"{v:9.4f}" if v is not None else f"{'-':>9}"  # noqa: E731
    lines = [f"{'row':<58} {'n':>6} {'baseline':>9} {'current':>9} {'delta':>8} {'tol':>6}  "
             "status"]
    for r in rows:
        delta = f"{r.delta:+8.4f}" if r.delta is not None else f"{'-':>8}"
        n = str(r.n) if r.n is not None else "-"
        note = f" ({r.reason})" if r.reason and r.status == "known failure" else ""
        lines.append(f"{r.name:<58} {n:>6} {fmt(r.baseline)} {fmt(r.current)} {delta} "
                     f"{r.tolerance:6.3f}  {r.status}{note}")
    return "\n".join(lines)


def to_json(rows: Iterable[GateRow]) -> str:
    return json.dumps([r.as_dict() for r in rows], indent=1)
