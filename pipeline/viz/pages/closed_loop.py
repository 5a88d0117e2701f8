"""Closed and open loop page: the trained controllers drive simulated robots; models replayed
on recorded logs; the simulated demonstrations."""

from __future__ import annotations

from collections.abc import Mapping
from html import escape
from typing import Any

from pipeline.io.artifacts import read_json
from pipeline.viz.pages.base import FamilyPage
from pipeline.viz.report import figure, note, pct, table

INPUTS = ("closed_loop", "open_loop", "demo_logs")
RULE = "scripted_rule"  # the demonstrator: learned controllers are judged against it


def headline_numbers(closed: Mapping[str, Any], open_loop: Mapping[str, Any]) -> dict:
    """``<controller>/<scenario>/success_rate``, ``.../in_band_median``,
    ``.../in_band_gap_to_rule`` (the rule's median in-band fraction minus the controller's)
    and ``.../collisions_median``; ``open_loop/<model>/<log>/agreement``."""
    out: dict[str, float | None] = {}
    results = closed["results"]
    for name, scenarios in results.items():
        for scenario, entry in scenarios.items():
            s = entry["summary"]
            key = f"{name}/{scenario}"
            out[f"{key}/success_rate"] = s.get("success_rate")
            band = (s.get("metrics", {}).get("wall_in_band_fraction") or {}).get("median")
            out[f"{key}/in_band_median"] = band
            rule = (results.get(RULE, {}).get(scenario, {}).get("summary", {})
                    .get("metrics", {}).get("wall_in_band_fraction") or {}).get("median")
            if name != RULE and band is not None and rule is not None:
                out[f"{key}/in_band_gap_to_rule"] = rule - band
            out[f"{key}/collisions_median"] = (s.get("metrics", {}).get("collisions")
                                               or {}).get("median")
    for name, logs in open_loop.get("results", {}).items():
        for log_name, r in logs.items():
            out[f"open_loop/{name}/{log_name}/agreement"] = r.get("agreement")
    return out


def _median(metrics: Mapping[str, Any], key: str) -> str:
    q = metrics.get(key) or {}
    if q.get("median") is None:
        return "–"
    return f"{q['median']:.2f} [{q['q1']:.2f}, {q['q3']:.2f}]"


def _closed_table(closed: Mapping[str, Any]) -> str:
    order = closed["order"]
    rows, css = [], []
    for scenario in order["scenarios"]:
        for name in order["controllers"]:
            entry = closed["results"].get(name, {}).get(scenario)
            if entry is None:
                continue
            s, m = entry["summary"], entry["summary"]["metrics"]
            rows.append([scenario, name, f"{s['n_success']}/{s['n_runs']}",
                         f"{100 * s['success_rate']:.0f} % ({100 * s['success_ci'][0]:.0f}–"
                         f"{100 * s['success_ci'][1]:.0f} %)", _median(m, "wall_in_band_fraction"),
                         _median(m, "laps"), _median(m, "collisions"),
                         _median(m, "contact_time_s"), _median(m, "wall_distance_mean"),
                         _median(m, "distance_m"), _median(m, "fitness")])
            css.append(["", "", "", "good" if s["success_rate"] >= 0.95 else
                        "bad" if s["success_rate"] < 0.5 else "", *[""] * 7])
    return table(["scenario", "controller", "successes", "success rate (95 % CI)",
                  "time in band", "laps", "collisions", "time in contact (s)",
                  "left wall distance (m)", "distance (m)", "fitness F"], rows, left=2,
                 classes=css)


def _trajectories(closed: Mapping[str, Any]) -> str:
    order = closed["order"]
    return "".join(
        "<div>" + "".join(figure(f"closed_loop/{name}_{scenario}.png",
                                 f"{name} in {scenario}", css="half")
                          for name in order["controllers"]
                          if scenario in closed["results"].get(name, {})) + "</div>"
        for scenario in order["scenarios"])


def _open_loop(open_loop: Mapping[str, Any]) -> str:
    rows = []
    for name, logs in open_loop["results"].items():
        for log_name, r in logs.items():
            worst = r["longest_disagreements"][:3]
            rows.append([name, log_name, r["n"], pct(r["agreement"]),
                         r["n_disagreement_stretches"],
                         "; ".join(f"{w['start_s']:.1f} s for {w['samples']} samples: logged "
                                   f"{w['logged']}, model {w['predicted']}" for w in worst)])
    return (note("The stored models replayed on recorded logs: the real UCI log (in sample: the "
                 "models and their cut points were fitted on it), and a simulated demonstration "
                 f"({escape(open_loop['recording'])}) read back through the MCAP ingest. "
                 "Agreement is the share of samples where the model's action equals the logged "
                 "one.")
            + table(["model", "log", "samples", "agreement", "disagreement stretches",
                     "longest disagreements"], rows, left=2)
            + figure("open_loop/agreement_uci.png", "agreement over time"))


def _demos(folder) -> str:
    demos = read_json(folder / "demos.json")
    rows = [[name, d["controller"], d["scenario"], d["sensor"], d.get("robot", "scitos_g5"),
             d["n_steps"], d["distance_m"], d["collisions"], d["contact_time_s"]]
            for name, d in demos.items()]
    return (note("Scripted demonstrators (\"the programmer driving\") in simulated scenarios "
                 "where no real log exists, each written as a ROS 2 MCAP log that the ingest "
                 "reads like any real log (listed on the recordings page).")
            + table(["demo", "controller", "scenario", "sensor", "robot", "steps",
                     "distance (m)", "collisions", "time in contact (s)"], rows, left=5))


def build(inputs: Mapping[str, Any]) -> FamilyPage:
    closed = inputs["closed_loop"]
    headline = (
        note("Each controller drives simulated SCITOS-like robots (24-sonar ring, 9 Hz, "
             f"{closed['n_steps']} steps) from random start poses, the same poses for every "
             f"controller. Success = at least {closed['min_laps']} clockwise laps with no "
             "collision. uci_room is built like the room of the UCI log; second_room is another "
             "shape with people walking — a place the controllers were not trained for. "
             "Medians [quartiles] over the runs; green: ≥ 95 % success, red: below 50 %.")
        + _closed_table(closed))
    return FamilyPage(
        headline=headline,
        details={"Trajectories of every run": _trajectories(closed),
                 "Open loop: models replayed on recorded logs": _open_loop(inputs["open_loop"]),
                 "Simulated demonstrations": _demos(inputs["demo_logs"])},
        metrics=headline_numbers(closed, inputs["open_loop"]))
