"""Wall followers among people page: the danger-aware safety layer, reactive and
non-reactive people, success by reaching the route's end (stage replay_people)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pipeline.viz.pages.base import FamilyPage
from pipeline.viz.report import note, pct, table

INPUTS = ("people_closed_loop",)
NUMBERS = ("success_rate", "no_person_collision_rate", "hit_while_stopped", "caused",
           "hit_while_moving_away")


#: Why the UCI rule turns round in corridor_people (the mechanism; the rows give the counts).
CORRIDOR = (
    " In corridor_people the UCI rule "
    "turns round in front of people by its own rule, not by the layer: it turns sharp "
    "right (0.1 m/s, 1 rad/s) whenever its front sonars read under 0.9 m — a person "
    "walking at it does — and in a 2 m corridor the opposite wall then keeps the front "
    "under 0.9 m until the robot faces back, where that wall is on its left and it "
    "follows it home (the rule is the real log's demonstrator, so it is not tuned here).")


def headline_numbers(people: Mapping[str, Any]) -> dict:
    """``<scenario>/<controller>[+safety]/<people>/<number>`` for each of :data:`NUMBERS`:
    success rate (route's end reached, no collision), share of runs without touching a
    person, and the people collisions (summed over runs) while stopped (unavoidable), driving
    towards the person (caused) and moving away from it."""
    return {f"{scenario}/{variant}/{n}": entry[n]
            for scenario, variants in people["results"].items()
            for variant, entry in variants.items() for n in NUMBERS}


def _table(people: Mapping[str, Any]) -> str:
    rows, css = [], []
    for scenario, variants in people["results"].items():
        for variant, e in variants.items():
            controller, kind = variant.split("/")
            lo, hi = e["success_ci"]
            rows.append([scenario, controller, kind, f"{pct(e['success_rate'])} "
                         f"({100 * lo:.0f}–{100 * hi:.0f} %)", pct(e["route_complete_rate"]),
                         pct(e.get("turned_round_rate", 0.0)),
                         pct(e["no_person_collision_rate"]), e["hit_while_stopped"],
                         e["hit_while_moving_away"], e["caused"], e["wall_collisions"],
                         f"{e['median_progress_m']:.1f}",
                         _seconds(e["median_overridden_s"]),
                         _seconds(e.get("median_forecast_only_s"))])
            css.append(["", "", "", "good" if e["success_rate"] >= 0.9 else
                        "bad" if e["success_rate"] < 0.5 else "", *[""] * 10])
    return table(["scenario", "controller", "people", "success (95 % CI)", "route's end reached",
                  "turned round (went back ≥ 1 m along the route)",
                  "runs without touching a person", "person hit the stopped robot",
                  "person caught the robot moving away", "robot drove into a person",
                  "wall collisions", "median progress (m)",
                  "median time overridden (s)", "of it by the forecast alone (s)"], rows,
                 left=3, classes=css)


def _seconds(value: float | None) -> str:
    return "–" if value is None else f"{value:.0f}"


def _people_or_room(people: Mapping[str, Any]) -> str:
    """Per scenario and controller run with and without people: the people's cost, read from
    the rows (the room alone, with reactive people, and how often it turned round)."""
    lines = []
    for scenario, variants in people["results"].items():
        for name in sorted({v.split("/")[0] for v in variants}):
            alone, among = variants.get(f"{name}/none"), variants.get(f"{name}/reactive")
            if alone is None or among is None:
                continue
            lines.append(
                f"{scenario}, {name}: {pct(alone['success_rate'])} without people "
                f"({alone['wall_collisions']} wall contacts), {pct(among['success_rate'])} "
                f"among reactive people (turned round in {pct(among['turned_round_rate'])})")
    if not lines:
        return ""
    corridor = "corridor_people" in people["results"]
    return note(
        "The people or the room? " + "; ".join(lines) + "." + (CORRIDOR if corridor else ""))


def _scenario_policy(people: Mapping[str, Any]) -> str:
    """The layer's settings that differ per scenario ([replay_people.scenario_policy])."""
    parts = []
    for scenario, fields in (people.get("scenario_policy") or {}).items():
        creep = fields.get("yield_speed", 0.0)
        text = ", ".join(f"{k} = {v}" for k, v in fields.items())
        if creep:
            text += (f" (while it yields to a mover the robot drives straight on at {creep} m/s "
                     "instead of standing, unless dangerous or a moving hit is within "
                     f"{fields.get('creep_person_m', 0.0)} m)")
        parts.append(f"{scenario}: {text}")
    return (" In " + "; in ".join(parts) + ".") if parts else ""


def build(inputs: Mapping[str, Any]) -> FamilyPage:
    people = inputs["people_closed_loop"]
    policy = people["policy"]
    forecast = people.get("forecast_s", 0.5)
    text = note(
        f"{people['n_runs']} runs per row. Success = the end of the scenario's route reached "
        "within the run (" + ", ".join(f"{s}: {n * people['dt']:.0f} s" for s, n in
                                       people["scenarios"].items())
        + ") with no collision at all. Reactive people steer round robots, each other, walls "
        "and pillars by social forces (Helbing & Molnár); non-reactive ones walk their scripted "
        "paths whatever is in the way (a person who does not look); 'none': the same room "
        "without its people (is it the people or the room?). '_dagger': the DAgger-trained "
        "model (stage dagger). '+safety': the controller runs behind the danger-aware safety "
        "layer — an LDS-360 laser 0.2 m ahead of the centre, each side's danger state by the "
        "danger labeller's geometry (the thresholds the danger classifiers learn, applied "
        "exactly; no fitted classifier runs in the loop); at 'avoidance needed' (v, ω) × "
        f"{policy['slow_factor']} (1 = not slowed: a wall follower is always there, and "
        "slowing it cost the rule 2 of 20 runs), at 'dangerous' stop, yield "
        f"{policy['yield_s']} s, then turn away at {policy['turn_rate']} rad/s, at 'terminal' "
        f"also back off at {policy['reverse_speed']} m/s, held {policy['hold_s']} s after the "
        "danger clears." + _scenario_policy(people)
        + f" '+forecast': the layer also acts on the state {forecast} s ahead — "
        "each part's nearest reading extrapolated at the speed what it sees closes in (range "
        "rate, the earlier scan turned by the robot's own rotation, less the robot's own "
        "speed), i.e. where things will be if the robot stands still; 'time overridden by the "
        "forecast alone' counts the steps it stopped for a danger not yet there. "
        "Collisions with people (contact events, a person standing against the robot can "
        "count several) are split by who moved: the robot stopped (|v| ≤ 0.02 m/s: it could "
        "not have avoided it), the robot moving away from the person (caught from behind or "
        "the side), or the robot driving towards the person (caused).")
    return FamilyPage(headline=text + _people_or_room(people) + _table(people),
                      metrics=headline_numbers(people))
