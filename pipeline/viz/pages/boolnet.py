"""Family page: Boolean-network controllers adapted online (ARGoS foot-bot, obstacle avoidance
and robot following).

The sections come from ``pipeline/viz/boolnet_report.py`` (avoidance sweep) and
``pipeline/viz/boolnet_follow_report.py`` (following, a folded section); this module picks
the numbers the summary's rows read. The published champion re-evaluation protocol is N = 100,
p = 0.79: its own stage (``boolnet_reeval``, ``pipeline/viz/boolnet_reeval_report.py``) fills
those rows when present; a sweep at another size fills its own keys, never those rows.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pipeline.viz.pages.base import FamilyPage, Number

INPUTS = ("boolnet_sweep", "boolnet_follow", "boolnet_reeval")


def headline_numbers(sweep: Mapping[str, Any]) -> dict[str, Number]:
    headline = sweep["summary"]["headline"]
    best = max(h["best_recorded"] for h in headline.values())
    numbers: dict[str, Number] = {
        "avoidance/best_fitness_noise" if sweep["noise"] > 0 else "avoidance/best_fitness": best,
    }
    for setting, h in headline.items():
        for kind in ("recorded", "remeasured"):
            numbers[f"{setting}/{kind}_median"] = h[kind]["median"]
            numbers[f"{setting}/{kind}_frac_ge_0_7"] = h[kind]["frac_ge_0_7"]
    reevaluated = headline.get("reeval_0.2")
    if sweep["n_nodes"] == 100 and reevaluated is not None:
        numbers["remeasured/median_best"] = reevaluated["remeasured"]["median"]
        numbers["remeasured/share_above_0_7"] = reevaluated["remeasured"]["frac_ge_0_7"]
    return numbers


def build(inputs: Mapping[str, Any]) -> FamilyPage:
    from pipeline.viz.boolnet_report import fragment

    sweep = inputs["boolnet_sweep"]
    html, _nested = fragment(sweep)
    metrics = headline_numbers(sweep)
    details = {}
    follow = inputs.get("boolnet_follow")
    if follow is not None:  # site fixtures of older runs have no following stage
        from pipeline.viz.boolnet_follow_report import follow_metrics
        from pipeline.viz.boolnet_follow_report import fragment as follow_fragment

        details["Robot following"] = follow_fragment(follow)
        metrics.update(follow_metrics(follow))
    reeval = inputs.get("boolnet_reeval")
    if reeval is not None:  # the protocol's own stage fills the re-measured rows
        from pipeline.viz.boolnet_reeval_report import fragment as reeval_fragment
        from pipeline.viz.boolnet_reeval_report import reeval_metrics

        details["Champion re-evaluation protocol (N = 100)"] = reeval_fragment(reeval)
        metrics.update(reeval_metrics(reeval))
    return FamilyPage(
        headline=html, metrics=metrics, details=details,
        intro=f"Random Boolean networks driving simulated foot-bots, adapted online; the "
              f"'{sweep['preset']}' sweep: N = {sweep['n_nodes']}, {sweep['n_runs']} runs × "
              f"{sweep['n_tests']} tests per cell, noise {sweep['noise']}.")
