"""The wayfinding section of the report: HTML, PNG figures, headline numbers.

``wayfinding_section(classifiers, live, policies, closed) -> (html, figures, numbers)``; the
figures are ``{name: PNG bytes}`` linked as ``figures/<name>``.
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from typing import Any

import numpy as np

from pipeline.viz.report import details, figure, note, pct, table
from pipeline.viz.wayfinding_loop_report import comparison_table, loop_numbers, loop_targets

KINDS = ("static", "moving", "both")
STATES = ("avoidance_needed", "dangerous", "terminal")


def _png(fig) -> bytes:
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    return buffer.getvalue()


def learning_curves(policies: Mapping[str, Any]) -> bytes:
    """Per obstacle kind: mean return and success rate of the robots handed to the policy,
    per training batch (ε decaying)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ret, succ) = plt.subplots(1, 2, figsize=(10, 3.5))
    for kind in KINDS:
        curve = policies["policies"][kind]["curve"]
        x = np.arange(1, len(curve) + 1)
        ret.plot(x, [c["mean_return"] for c in curve], marker="o", label=kind)
        succ.plot(x, [c["success_rate"] for c in curve], marker="o", label=kind)
    ret.set(xlabel="training batch", ylabel="mean return", title="return per handed-over robot")
    succ.set(xlabel="training batch", ylabel="success rate", ylim=(0, 1.05),
             title="back on the path, no collision")
    succ.legend(fontsize=8)
    return _png(fig)


def lead_times(live: Mapping[str, Any]) -> bytes:
    """Warning lead before contact of every collision trajectory, against the 0.5 s target."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [r for r in live["runs"] if r["trajectory"] == "collision"]
    labels = [f"{r['person_speed']:g} m/s {r['angle_deg']:g}° {r['side'][0]} "
              f"v{r['patrol_speed']:g}" for r in runs]
    leads = [r["lead_s"] if r["lead_s"] is not None else 0.0 for r in runs]
    fig, ax = plt.subplots(figsize=(10, 3.2))
    ax.bar(range(len(runs)), leads, color=["tab:green" if v >= live["warn_lead_s"] else "tab:red"
                                          for v in leads])
    ax.axhline(live["warn_lead_s"], color="black", lw=1, ls="--")
    ax.set_xticks(range(len(runs)), labels, rotation=70, fontsize=6)
    ax.set(ylabel="warning before contact (s)", title="collision trajectories: first fused "
           "'avoidance needed' or worse, before contact")
    return _png(fig)


def _max_q(step: Mapping[str, Any]) -> float:
    """The largest known Q-value of a step the policy acted on (NaN otherwise: the follower
    drove, or the shield chose on a row training never visited, stored as null)."""
    known = [q for q in step["q"] if q is not None and np.isfinite(q)]
    return max(known) if step["action"] >= 0 and known else np.nan


def timeline(closed: Mapping[str, Any], scenario: str, people: str) -> bytes | None:
    """Run 0 of the learned loop: fused state, who drives, the policy's action and its best
    Q-value over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = closed["results"][scenario][people].get("learned_policies", {}).get("timeline", [])
    if not steps:
        return None
    t = [s["t"] for s in steps]
    fig, (a, b) = plt.subplots(2, 1, figsize=(10, 4), sharex=True)
    a.step(t, [s["state"] for s in steps], where="post", label="fused state")
    a.step(t, [s["mode"] for s in steps], where="post", label="policy drives")
    a.set(ylabel="state / mode", title=f"{scenario}, {people} people, run 0: the loop over "
          "time")
    a.legend(fontsize=7)
    b.step(t, [s["action"] for s in steps], where="post", color="tab:purple", label="action")
    b.plot(t, [_max_q(s) for s in steps], color="tab:orange", label="max Q")
    b.set(xlabel="t (s)", ylabel="action id / Q")
    b.legend(fontsize=7)
    return _png(fig)


def headline_numbers(classifiers, live, policies, closed) -> dict[str, float | None]:
    numbers: dict[str, float | None] = {}
    for kind, value in classifiers["kind"]["per_class_recall"].items():
        numbers[f"kind/{kind}_recall"] = value
    for state in STATES:
        numbers[f"danger/{state}_recall"] = classifiers["danger"]["per_class_recall"][state]
        numbers[f"live_test/recall/{state}"] = live["per_state_recall"][state]
    numbers["live_test/collisions_flagged_early"] = live["collision"]["share_flagged_early"]
    numbers["live_test/min_lead_s"] = live["collision"]["min_lead_s"]
    numbers["live_test/safe_warned"] = live["safe_warned"]
    numbers["live_test/moving_share_unsafe_sides"] = live["moving_share_unsafe_sides"]
    for kind in KINDS:
        ev = policies["evaluation"][kind]
        numbers[f"policy/{kind}/success_rate"] = ev["policy"]["success_rate"]
        numbers[f"policy/{kind}/collision_rate"] = ev["policy"]["collision_rate"]
        numbers[f"policy/{kind}/path_following_collision_rate"] = \
            ev["path_following"]["collision_rate"]
    numbers.update(loop_numbers(closed))
    return numbers


#: The issue's targets beyond the summary rows (reports/targets.toml holds one screen):
#: (metric key, what, goal, better); the closed loop's come from wayfinding_loop_report.
ISSUE_TARGETS = (
    ("kind/static_recall", "static vs moving: recall 'static' (blocked folds by run)", 0.95,
     "higher"),
    ("kind/moving_recall", "static vs moving: recall 'moving' (blocked folds by run)", 0.95,
     "higher"),
    ("live_test/recall/avoidance_needed", "live test: recall 'avoidance needed'", 0.9, "higher"),
    ("live_test/recall/dangerous", "live test: recall 'dangerous'", 0.9, "higher"),
    ("live_test/collisions_flagged_early", "live test: collisions flagged ≥ 0.5 s ahead", 1.0,
     "higher"),
)


def targets_table(numbers: Mapping[str, float | None], targets=ISSUE_TARGETS) -> str:
    rows = []
    for key, what, goal, better in targets:
        value = numbers.get(key)
        ok = None if value is None else (value >= goal if better == "higher" else value <= goal)
        rows.append([what, pct(goal), pct(value), "–" if ok is None else
                     ("meets" if ok else "below" if better == "higher" else "above")])
    return table(["the issue's target", "goal", "ours", ""], rows)


def planner_note(closed: Mapping[str, Any]) -> str:
    """The planner's settings, shared by every controller (older artifacts lack them)."""
    p = closed.get("planner")
    if not p:
        return ""
    return (f" Every controller follows the same A* plans: the grid inflated by "
            f"{p['inflate_m']:.3f} m, and cells nearer than {p['clearance_m']:.2f} m to a static "
            f"surface cost up to {1 + p['clearance_weight']:g}× their length, so a path keeps "
            "that clearance where the map allows (a surface passed that far off never comes "
            "within 'avoidance needed' of the inner 45° cone: 1 m × sin 45°)."
            + (f" Map-aware hand-off: a side called static counts only readings nearer than the "
               f"static map predicts (by more than {p['map_tolerance_m']:g} m), and the scripted "
               "layer sees only those; mapped clutter is the planner's."
               if p.get("map_aware") else "")
            + (f" Learned policies: a replan also avoids the readings off the map within "
               f"{p['replan_seen_m']:g} m (a person standing on the path; the map alone if "
               "that closes the way)" if p.get("replan_seen_m") else "")
            + (f"; a shield vetoes a command whose {p['shield_s']:g} s arc would bring the body "
               f"within {p['shield_m']:g} m of a scan point (and nearer than now): the best "
               "unblocked primitive drives instead (pipeline/planning/shield.py)."
               if p.get("shield") else ("." if p.get("replan_seen_m") else "")))


def wayfinding_section(classifiers, live, policies, closed) -> tuple[str, dict, dict]:
    figures = {"wayfinding_learning_curves.png": learning_curves(policies),
               "wayfinding_live_lead_times.png": lead_times(live)}
    for scenario, kinds in closed["results"].items():
        for people in kinds:
            png = timeline(closed, scenario, people)
            if png is not None:
                figures[f"wayfinding_timeline_{scenario}_{people}.png"] = png
    numbers = headline_numbers(classifiers, live, policies, closed)
    live_rows = [[s, live["support"][s], pct(live["per_state_recall"][s])]
                 for s in ("in_view_safe", *STATES)]
    c = live["collision"]
    html = "\n".join([
        targets_table(numbers, ISSUE_TARGETS + loop_targets(closed)),
        "<h3>Closed loop: path following alone, with the scripted safety layer, with the "
        "learned policies</h3>", comparison_table(closed),
        note(f"{closed['sizes']['runs']} runs per scenario, kind of people and controller, of "
             f"at most {closed['sizes']['max_s']:g} s (make all; 50 runs of 120 s at full "
             "size: python -m stages.wayfinding_closed_loop --full), the same starts for every "
             "controller and kind of people. Reactive people steer round robots by social "
             "forces; non-reactive ones walk their paths blind (the worst case). The scripted "
             "layer is issue 11's (pipeline/sim/safety.py): slowed at 'avoidance needed', stop "
             "and yield at 'dangerous', then turn away. Collided: runs with any contact before "
             "the goal; min gap: robot body to a person's, negative = overlap."
             + planner_note(closed)),
        "<h3>The live test the study could not pass</h3>",
        table(["true state", "scans", "recall of the fused laser models"], live_rows),
        note(f"{live['n_encounters']} encounters (safe, near miss, collision × speeds × angles × "
             f"sides × patrol speeds). Collision trajectories flagged ≥ {live['warn_lead_s']} s "
             f"before contact: {c['flagged_early']} of {c['n_contact']} (shortest lead "
             f"{c['min_lead_s']} s). Safe trajectories warned: {pct(live['safe_warned'])}. "
             "Classification time per scan: make bench (bench/bench_wayfinding.py)."),
        figure("figures/wayfinding_live_lead_times.png", "warning lead times"),
        details("Static or moving: the classifier per side", table(
            ["class", "recall (blocked folds by run)"],
            [[k, pct(v)] for k, v in classifiers["kind"]["per_class_recall"].items()]) + note(
            f"{classifiers['kind']['n_static']} static and {classifiers['kind']['n_moving']} "
            "moving unsafe sides (state avoidance needed or dangerous), "
            f"{classifiers['n_runs']} runs, {classifiers['n_folds']} folds by run; scan "
            f"differences against {classifiers['lags']} steps back, odometry-compensated."
            + (f" Moving when the forest's P(moving) reaches a cut chosen on inner folds by run "
               f"of each training fold (the smaller recall maximised; folds' cuts "
               f"{', '.join(f'{c:.2f}' for c in classifiers['kind']['fold_cuts'])}; the loop's "
               f"{classifiers['kind']['moving_cut']:.2f})"
               if classifiers["kind"].get("threshold") == "inner" else ""))),
        details("Avoidance policies (tabular Q-learning)", table(
            ["kind", "greedy success", "greedy collisions", "path following: collisions"],
            [[k, pct(policies["evaluation"][k]["policy"]["success_rate"]),
              pct(policies["evaluation"][k]["policy"]["collision_rate"]),
              pct(policies["evaluation"][k]["path_following"]["collision_rate"])]
             for k in KINDS]) + figure("figures/wayfinding_learning_curves.png",
                                       "learning curves")
            + note(f"{policies['sizes']['episodes']} batches of {policies['sizes']['robots']} "
                   f"robots per policy (make all); actions: {', '.join(policies['actions'])}.")),
        details("The loop over time (run 0, learned policies)", "".join(
            figure(f"figures/{name}", name) for name in figures if "timeline" in name)),
    ])
    return html, figures, numbers
