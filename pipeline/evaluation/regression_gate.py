"""The accuracy regression gate: current metrics against the committed baseline.

The baseline holds only accuracies (the numbers users rely on); timings are not gated. Updating
it is a deliberate command, never a side effect of running the pipeline.
"""

from __future__ import annotations

from dataclasses import dataclass

DEFAULT_TOLERANCE = 0.005  # half a percentage point


@dataclass(frozen=True)
class GateRow:
    config: str
    model: str
    protocol: str
    baseline: float | None
    current: float | None

    @property
    def delta(self) -> float | None:
        if self.baseline is None or self.current is None:
            return None
        return self.current - self.baseline

    def status(self, tolerance: float) -> str:
        if self.current is None:
            return "MISSING"
        if self.baseline is None:
            return "new"
        if self.current < self.baseline - tolerance:
            return "DROP"
        return "ok" if self.current <= self.baseline + tolerance else "better"


#: Danger-classifier numbers that are gated: a rare state missed is the failure that matters.
DANGER_KEYS = ("accuracy", "min_recall_present")


def accuracies(metrics: dict) -> dict[tuple[str, str, str], float]:
    """Gated numbers from a metrics or baseline document: UCI (config, model, protocol) ->
    accuracy, and danger ("danger/<variant>", model, key) -> accuracy and min recall."""
    out = {
        (config, model, protocol): float(entry["accuracy"] if isinstance(entry, dict) else entry)
        for config, models in metrics.get("uci", {}).items()
        for model, protocols in models.items()
        for protocol, entry in protocols.items()
    }
    for variant, models in metrics.get("danger", {}).get("variants", {}).items():
        for model, entry in models.items():
            for key in DANGER_KEYS:
                if entry.get(key) is not None:
                    out[(f"danger/{variant}", model, key)] = float(entry[key])
    if not out:
        raise ValueError("no gated numbers found (expected 'uci' and/or 'danger' sections)")
    return out


def make_baseline(metrics: dict, tolerance: float = DEFAULT_TOLERANCE) -> dict:
    out: dict = {"tolerance": tolerance, "uci": {}, "danger": {"variants": {}}}
    for (group, model, key), value in sorted(accuracies(metrics).items()):
        if group.startswith("danger/"):
            variants = out["danger"]["variants"]
            variants.setdefault(group[len("danger/"):], {}).setdefault(model, {})[key] = \
                round(value, 6)
        else:
            out["uci"].setdefault(group, {}).setdefault(model, {})[key] = round(value, 6)
    return {k: v for k, v in out.items() if v not in ({}, {"variants": {}})}


def compare(metrics: dict, baseline: dict) -> list[GateRow]:
    current, base = accuracies(metrics), accuracies(baseline)
    keys = sorted(set(current) | set(base))
    return [GateRow(*key, base.get(key), current.get(key)) for key in keys]


def failures(rows: list[GateRow], tolerance: float) -> list[GateRow]:
    return [r for r in rows if r.status(tolerance) in ("DROP", "MISSING")]


def format_rows(rows: list[GateRow], tolerance: float, only_changes: bool = False) -> str:
    lines = [f"{'group':<22} {'model':<26} {'protocol':<18} {'baseline':>9} {'current':>9} "
             f"{'delta':>8}  status (tolerance {tolerance:.3f})"]
    for r in rows:
        status = r.status(tolerance)
        if only_changes and status == "ok":
            continue
        fmt = lambda v: f"{v:9.4f}" if v is not None else f"{'-':>9}"  # noqa: E731
        delta = f"{r.delta:+8.4f}" if r.delta is not None else f"{'-':>8}"
        lines.append(f"{r.config:<22} {r.model:<26} {r.protocol:<18} {fmt(r.baseline)} "
                     f"{fmt(r.current)} {delta}  {status}")
    return "\n".join(lines)
