"""Numbers of a Boolean-network sweep: per (re-evaluation, process, bias) the final, best,
recorded and re-measured fitness, and the published-style headline fractions."""

from __future__ import annotations

from collections import defaultdict

import numpy as np


def _stats(values: list[float]) -> dict[str, float]:
    v = np.asarray(values, np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"median": float("nan"), "q1": float("nan"), "q3": float("nan"),
                "max": float("nan"), "frac_ge_0_7": float("nan")}
    return {"median": float(np.median(v)), "q1": float(np.quantile(v, 0.25)),
            "q3": float(np.quantile(v, 0.75)), "max": float(v.max()),
            "frac_ge_0_7": float(np.mean(v >= 0.7))}


def _recorded(robot: dict) -> float:
    """The reported champion's recorded fitness: the archive's when the run kept one
    (``recorded_reported``), else the last champion's record."""
    value = robot.get("recorded_reported")
    return robot["champion_fitness"][-1] if value is None else value


def summarise(robots: list[dict], threshold: float = 0.9) -> dict:
    """``final`` = the last test's fitness, ``best`` = the best test seen, ``recorded`` = the
    champion's recorded fitness at the end, ``remeasured`` = the champion on fresh tests,
    ``generalisation`` = the champion in the generalisation arena (reported for champions
    whose recorded fitness is ≥ ``threshold``)."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in robots:
        groups[(r["reevaluate"], r["process"], r["bias"])].append(r)
    cells = []
    for (reeval, process, bias), rows in sorted(groups.items()):
        values = {"final": [r["fitness"][-1] for r in rows],
                  "best": [max(r["fitness"]) for r in rows],
                  "recorded": [_recorded(r) for r in rows],
                  "remeasured": [r["remeasured"] for r in rows],
                  "n_nodes": [r["n_nodes"][-1] for r in rows]}
        row = {"reevaluate": reeval, "process": process, "bias": bias, "n_runs": len(rows)}
        for name, vals in values.items():
            s = _stats(vals)
            row[f"{name}_median"], row[f"{name}_max"] = s["median"], s["max"]
            row[f"{name}_frac_ge_0_7"] = s["frac_ge_0_7"]
        cells.append(row)
    by_reeval: dict[float, list[dict]] = defaultdict(list)
    for r in robots:
        by_reeval[r["reevaluate"]].append(r)
    headline = {}
    for reeval, rows in sorted(by_reeval.items()):
        recorded = [_recorded(r) for r in rows]
        remeasured = [r["remeasured"] for r in rows]
        good = [r for r in rows if _recorded(r) >= threshold]
        headline[f"reeval_{reeval:g}"] = {
            "recorded": _stats(recorded), "remeasured": _stats(remeasured),
            "inflation_median": float(np.median(np.subtract(recorded, remeasured))),
            "best_recorded": float(max(recorded)),
            "n_generalisation": len(good),
            "generalisation_median": (float(np.median([r["generalisation"] for r in good]))
                                      if good else float("nan")),
        }
    growth = defaultdict(list)
    for r in robots:
        if r["process"] in ("incremental", "incremental_from_9"):
            start = "" if r["process"] == "incremental" else "from_9_"
            growth[f"{start}reeval_{r['reevaluate']:g}"].append(r["n_nodes"])
    size_growth = {k: np.median(np.asarray(v), axis=0).tolist() for k, v in growth.items()}
    return {"cells": cells, "headline": headline, "size_growth_median": size_growth,
            "generalisation_threshold": threshold}
