"""The wayfinding page's closed-loop part: the comparison of the three controllers per
scenario and kind of people, its metric rows, and the pooled numbers the issue's targets judge.

``closed["results"][scenario][people][controller]`` (``stages/wayfinding_closed_loop.py``);
a scenario without people has the single kind ``none``. Pooled numbers count runs over the
scenarios that have people (every scenario runs the same number of runs).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

from pipeline.viz.report import pct, table

SUMMARY_KEYS = ("goal_rate", "goal_without_collision_rate", "collision_rate",
                "person_collision_rate", "mean_collisions", "median_time_s",
                "median_min_gap_people_m", "median_path_ratio")
NO_PEOPLE = "none"


def variants(closed: Mapping[str, Any]) -> Iterator[tuple[str, str, str, Mapping]]:
    """(scenario, people kind, controller, result) for every run batch, in stage order."""
    order = list(closed.get("controllers", ()))
    for scenario, kinds in closed["results"].items():
        for people, controllers in kinds.items():
            # the stage's controller order (artifacts store their keys sorted)
            for controller in sorted(controllers, key=lambda c: (c not in order, order.index(c)
                                                                 if c in order else 0, c)):
                yield scenario, people, controller, controllers[controller]


def pooled(closed: Mapping[str, Any], people: str, controller: str) -> dict | None:
    """Over the scenarios with people, for one people kind and controller: the share of runs
    that reached the goal without a collision, that collided at all, and the mean contacts per
    run; None if no such runs were made."""
    runs = [r for _, kind, name, result in variants(closed)
            if kind == people and name == controller for r in result["runs"]]
    if not runs:
        return None
    n = len(runs)
    return {"n_runs": n,
            "goal_without_collision_rate": sum(r["reached"] and r["collisions"] == 0
                                               for r in runs) / n,
            "collision_rate": sum(r["collisions"] > 0 for r in runs) / n,
            "mean_collisions": sum(r["collisions"] for r in runs) / n}


def loop_numbers(closed: Mapping[str, Any]) -> dict[str, float | None]:
    """Per scenario / people / controller rows, and the pooled rows of the issue's targets."""
    numbers: dict[str, float | None] = {}
    for scenario, people, controller, result in variants(closed):
        for key in SUMMARY_KEYS:
            numbers[f"closed_loop/{scenario}/{people}/{controller}/{key}"] = result["summary"][key]
    reactive = pooled(closed, "reactive", "learned_policies")
    numbers["goal_reached/reactive_people"] = (reactive["goal_without_collision_rate"]
                                               if reactive else None)
    pairs = {c: pooled(closed, "non_reactive", c) for c in ("learned_policies", "scripted_safety")}
    for controller, p in pairs.items():
        numbers[f"collisions/non_reactive/{controller}/collision_rate"] = (
            p["collision_rate"] if p else None)
        numbers[f"collisions/non_reactive/{controller}/mean_collisions"] = (
            p["mean_collisions"] if p else None)
    learned, scripted = pairs["learned_policies"], pairs["scripted_safety"]
    # "fewer collisions" judged on the share of runs with any collision; a tie is not fewer
    numbers["collisions/non_reactive/learned_fewer_than_scripted"] = (
        None if learned is None or scripted is None
        else float(learned["collision_rate"] < scripted["collision_rate"]))
    return numbers


def loop_targets(closed: Mapping[str, Any]) -> tuple[tuple[str, str, float, str], ...]:
    """The issue's closed-loop targets as (metric key, what, goal, better): per scenario with
    reactive people, the pooled row, and the comparison with the scripted layer."""
    rows = [(f"closed_loop/{scenario}/reactive/learned_policies/goal_without_collision_rate",
             f"{scenario}, learned, reactive people: goal without collision", 0.95, "higher")
            for scenario, kinds in closed["results"].items() if "reactive" in kinds]
    rows += [(f"closed_loop/{scenario}/{NO_PEOPLE}/learned_policies/goal_without_collision_rate",
              f"{scenario} (no people), learned: goal without collision", 0.95, "higher")
             for scenario, kinds in closed["results"].items() if NO_PEOPLE in kinds]
    rows += [("goal_reached/reactive_people", "all scenarios with people, learned, reactive: "
              "goal without collision (pooled)", 0.95, "higher"),
             ("collisions/non_reactive/learned_fewer_than_scripted",
              "non-reactive people: learned policies collide in fewer runs than the scripted "
              "layer (1 = yes)", 1.0, "higher")]
    return tuple(rows)


def comparison_table(closed: Mapping[str, Any]) -> str:
    rows = []
    for scenario, people, controller, result in variants(closed):
        s = result["summary"]
        rows.append([scenario, people, controller, s["n_runs"], pct(s["goal_rate"]),
                     pct(s["goal_without_collision_rate"]), pct(s["collision_rate"]),
                     f"{s['mean_collisions']:.1f}", pct(s["person_collision_rate"]),
                     _num(s["median_time_s"]), _num(s["median_min_gap_people_m"]),
                     _num(s["median_path_ratio"]), _num(s["median_replans"])])
    return table(["scenario", "people", "controller", "runs", "goal", "goal, no collision",
                  "collided", "contacts / run", "hit a person", "median time to goal (s)",
                  "median min gap to people (m)", "path / planned", "replans"], rows, left=3)


def _num(value: float | None) -> str:
    return "–" if value is None else f"{value:.2f}"
