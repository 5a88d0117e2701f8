"""Family page: Bayesian Maps (Koala-like robot, 16 IR sensors): BM_prox behaviours by
inversion, the time step by mutual information, BM_light, environment recognition, BM_arena.

The sections come from ``pipeline/viz/bayesmap_report.py``; this module picks the numbers the
summary's rows read (recognition rates with the type drawn from the posterior, as published).
"""

from __future__ import annotations

from collections.abc import Mapping
from statistics import mean
from typing import Any

from pipeline.viz.pages.base import FamilyPage, Number

INPUTS = ("bayes_maps", "bayes_recognition", "bayes_light", "bayes_arena")


def _drawn(recognition: Mapping[str, Any], group: str, kind: str) -> float | None:
    res = recognition["groups"].get(group)
    if res is None or kind not in res["types"]:
        return None
    return res["gaussian"]["drawn"]["rates"][res["types"].index(kind)]


def headline_numbers(recognition: Mapping[str, Any], arena: Mapping[str, Any],
                     flat: Mapping[str, float]) -> dict[str, Number]:
    e_rates = [r for t in ("E0", "E1", "E2") if (r := _drawn(recognition, "E", t)) is not None]
    numbers: dict[str, Number] = {
        "recognition/E": mean(e_rates) if e_rates else None,
        "recognition/F": _drawn(recognition, "EF", "F"),
        "recognition/I1": _drawn(recognition, "I", "I1"),
        "arena/goal_success_rate": arena["goal_reaching"]["success_rate"],
    }
    numbers.update({key.replace(".", "/"): value for key, value in flat.items()})
    return numbers


def build(inputs: Mapping[str, Any]) -> FamilyPage:
    from pipeline.viz.bayesmap_report import bayesmap_figures, bayesmap_fragment

    html, flat = bayesmap_fragment(inputs["bayes_maps"], recognition=inputs["bayes_recognition"],
                                   light=inputs["bayes_light"], arena=inputs["bayes_arena"])
    return FamilyPage(
        headline=html, figures=bayesmap_figures(inputs["bayes_maps"]),
        metrics=headline_numbers(inputs["bayes_recognition"], inputs["bayes_arena"], flat),
        intro="Bayesian Maps on a simulated Koala-like robot (16 infrared sensors reading "
              "proximity and light), after Diard, Bessière and Mazer.")
