"""Family page: NARMAX polynomial controllers from demonstrations (k-means regions, FROLS, ERR).

The sections come from ``pipeline/viz/narmax_report.py``; this module flattens its numbers into
the keys ``reports/targets.toml`` reads (success rates over the closed-loop starts).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pipeline.viz.pages.base import FamilyPage, Number

INPUTS = ("narmax_models", "narmax_validation", "narmax_closed_loop", "narmax_colour_models",
          "narmax_colour_closed_loop", "narmax_bootstrap_models", "narmax_bootstrap_closed_loop",
          "narmax_doors_models", "narmax_doors_closed_loop")


def _rate(*results: Mapping[str, Any]) -> float:
    return sum(r["n_success"] for r in results) / sum(r["n_runs"] for r in results)


def headline_numbers(closed: Mapping[str, Any], validation: Mapping[str, Any]) -> dict[str, Number]:
    corners = closed["e3_corners"]
    numbers: dict[str, Number] = {
        "e3/boxes/success_rate": _rate(closed["e3_boxes"]["narmax"]),
        "e3/corners/success_rate": _rate(corners["left"]["narmax"], corners["right"]["narmax"]),
        "e3/boxes_learned_v/success_rate": _rate(closed["e3_boxes"]["narmax_learned_v"]),
        "e3/corners_learned_v/success_rate": _rate(corners["left"]["narmax_learned_v"],
                                                   corners["right"]["narmax_learned_v"]),
        "e3/omega_nrmse": validation["e3"]["omega"]["one_step"]["nrmse"],
    }
    for name, result in closed["e1"].items():
        numbers[f"e1/{name}/success_rate"] = _rate(result)
    for name, result in closed.get("e2", {}).items():
        numbers[f"e2/{name}/success_rate"] = _rate(result)
    return numbers


def build(inputs: Mapping[str, Any]) -> FamilyPage:
    from pipeline.viz.narmax_bootstrap_report import (
        bootstrap_numbers,
        bootstrap_section,
        doors_numbers,
        doors_section,
    )
    from pipeline.viz.narmax_colour_report import colour_numbers, colour_section
    from pipeline.viz.narmax_report import narmax_section

    html, figures, _nested = narmax_section(inputs["narmax_models"], inputs["narmax_validation"],
                                            inputs["narmax_closed_loop"])
    colour, colour_closed = inputs["narmax_colour_models"], inputs["narmax_colour_closed_loop"]
    boot, boot_closed = inputs["narmax_bootstrap_models"], inputs["narmax_bootstrap_closed_loop"]
    doors, doors_closed = inputs["narmax_doors_models"], inputs["narmax_doors_closed_loop"]
    return FamilyPage(
        headline=html + colour_section(colour, colour_closed)
        + bootstrap_section(boot, boot_closed) + doors_section(doors, doors_closed),
        figures=figures,
        metrics={**headline_numbers(inputs["narmax_closed_loop"], inputs["narmax_validation"]),
                 **colour_numbers(colour, colour_closed), **bootstrap_numbers(boot_closed),
                 **doors_numbers(doors_closed)},
        intro="Transparent polynomial controllers learned from simulated 4 Hz demonstrations, "
              "after the published Scitos G5 experiments (E1-E6).")
