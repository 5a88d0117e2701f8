"""Report section of the champion re-evaluation protocol (``boolnet_reeval``): per setting the
recorded and the re-measured champion fitness (median, share ≥ 0.7), the noise inflation, and
how the median record grows with the number of tests. Takes the artifact; reads no files."""

from __future__ import annotations

import numpy as np

from pipeline.viz.report import table

#: Braccini et al.'s raw data (N = 100, p = 0.79, 100 runs of 1,200 tests), recorded fitness.
PUBLISHED = {"median_best": 0.87, "frac_ge_0_7": 0.78}
GOAL = {"remeasured_median": 0.87, "remeasured_frac_ge_0_7": 0.85}
CHECKPOINTS = (30, 120, 300, 1200)  # tests: the thesis' N = 25 and N = 100 lengths, Braccini's


def record_after(robots: list[dict], reevaluate: float, n_tests: int) -> float | None:
    """Median champion record after ``n_tests`` tests (from the every-10th-test series)."""
    key = f"reeval_{reevaluate:g}"  # a variant's runs (their own setting) are not this one's
    series = [r["champion_every_10"] for r in robots
              if r["reevaluate"] == reevaluate and r.get("setting", key) == key]
    k = n_tests // 10 - 1
    if not series or k < 0 or any(len(s) <= k for s in series):
        return None
    return float(np.median([s[k] for s in series]))


def reeval_metrics(reeval: dict) -> dict[str, float]:
    """The protocol's numbers: the targets rows read the re-evaluated setting's."""
    out = {}
    for key, h in reeval["summary"]["headline"].items():
        for kind in ("recorded", "remeasured"):
            out[f"protocol/{key}/{kind}_median"] = h[kind]["median"]
            out[f"protocol/{key}/{kind}_frac_ge_0_7"] = h[kind]["frac_ge_0_7"]
    summary = reeval["summary"]
    for name, v in summary.get("variants", {}).items():  # full size: the variants' own rows
        for kind in ("recorded", "remeasured"):
            out[f"protocol/{name}/{kind}_median"] = v[kind]["median"]
            out[f"protocol/{name}/{kind}_frac_ge_0_7"] = v[kind]["frac_ge_0_7"]
    goal = reeval.get("goal_setting", "reeval_0.2")  # older artifacts: the (1+1)-online rule
    chosen = summary["headline"].get(goal, summary.get("variants", {}).get(goal))
    if chosen is not None:
        out["remeasured/median_best"] = chosen["remeasured"]["median"]
        out["remeasured/share_above_0_7"] = chosen["remeasured"]["frac_ge_0_7"]
    tables = summary.get("table_ceiling")
    if tables is not None:  # full size only: the best lookup table, re-measured
        out["table_ceiling/remeasured_median"] = tables["median_mean"]
        out["table_ceiling/remeasured_frac_ge_0_7"] = tables["frac_ge_0_7"]
    return out


def table_fragment(tables: dict) -> str:
    """The lookup-table search: per line its search score and its re-measurement."""
    labels = {1: "memoryless", 2: "one bit of memory"}
    rows = [[name.replace("_", " "), labels[line["memory_states"]], line["search_score"],
             line["median_mean"], line["mean"], line["frac_ge_0_7"], line["best_test"],
             line.get("generalisation_median")]
            for name, line in tables["lines"].items()]
    return (f"<p class=\"note\">Ceiling of the coupling: a batched (1+λ) search with "
            f"re-evaluation over lookup tables from the {tables['n_inputs']} input bits "
            f"(blocks of {tables['block']} sensors) to the two wheels ("
            f"4^{2 ** tables['n_inputs']} memoryless tables), {tables['generations']} "
            f"generations of {tables['robots']} robots ({tables['robot_tests']:,} tests of "
            f"{tables['test_steps']} steps), noise on; each line's final table re-measured "
            f"on {tables['remeasure_robots']} robots of an unseen seed × {tables['n_tests']} "
            f"fresh tests: best ({tables['best_line'].replace('_', ' ')}) median "
            f"{tables['median_mean']:.3f}, best single test {tables['best_test']:.3f}.</p>"
            + table(["search line", "controller", "search score", "re-measured median",
                     "re-measured mean", "robots ≥ 0.7", "best test",
                     f"{tables.get('generalisation_arena', 'generalisation')} median"], rows))


def _coupling(reeval: dict) -> str:
    """The sensor/wheel coupling and arena of the runs (older artifacts: the thesis')."""
    block = reeval.get("block", 4)
    inputs = "every sensor an input" if block == 1 else f"{24 // block} blocks of {block} sensors"
    return (f"Coupling: {inputs}, wheels {100 * reeval.get('speed', 0.15):g} cm/s, noise "
            f"{reeval.get('noise', 0.03):g}, {reeval.get('arena', 'arena_thesis')}, "
            f"{reeval.get('collision', 'stop')} on contact"
            f"{', a new champion re-run once' if reeval.get('rerun_winner') else ''}. ")


def variant_changes(settings: dict) -> str:
    """A variant's overrides in words."""
    words = {"reevaluate": lambda v: f"re-evaluation {v:g}",
             "combine": lambda v: "record = mean of its evaluations" if v == "mean"
             else "record replaced",
             "recovery_steps": lambda v: f"{v} unscored recovery steps",
             "collision": lambda v: f"{v} on contact",
             "friction": lambda v: f"friction {v:g}",
             "fitness_lag": lambda v: "readings scored with the last wheels" if v else "",
             "zero_state": lambda v: "nodes start at 0" if v else "",
             "confirm": lambda v: (f"a challenger kept once its mean beats the record over "
                                   f"{v} tests") if v > 1 else "",
             "restart_after": lambda v: (f"a random challenger after {v} tests without a "
                                         f"win") if v else "",
             "archive": lambda v: {"off": "", "mean": "an archive keeps the champion with "
                                   "the best mean of its evaluations",
                                   "remeasure": "an archive keeps the champion judged best "
                                   "on fresh tests"}[v],
             "archive_min_evals": lambda v: f"(once they are {v})",
             "archive_every": lambda v: f"judged every {v} tests",
             "archive_tests": lambda v: f"on {v} fresh test(s)",
             "archive_min_judged": lambda v: f"(once judged {v} times)" if v > 1 else "",
             "fallback": lambda v: (f"back to the archived network when {v:g} below it"
                                    if v >= 0 else ""),
             "remeasure_random": lambda v: "",
             "race_tests": lambda v: (f"a final race of {v} fresh tests among the archive's "
                                      f"top {settings.get('race_top', 5)}, the best "
                                      f"reported") if v else "",
             "race_top": lambda v: "",
             "race_trial": lambda v: (f"in runs of {v} from the start with the stored "
                                      f"state") if v else "",
             "reset_after": lambda v: (f"a new random network after {v} tests without a "
                                       f"win while the record is below "
                                       f"{settings.get('reset_below', 1.0):g}") if v else "",
             "reset_below": lambda v: "",
             "paired_with": lambda v: f"on the seeds of {v}" if v else "",
             "within_budget": lambda v: ("the search shortened to keep every test within "
                                         "the budget") if v else ""}
    archive = settings.get("archive", "off")
    skip = {"mean": ("archive_every", "archive_tests", "archive_min_judged"),
            "remeasure": ("archive_min_evals",)}.get(archive, (
        "archive_min_evals", "archive_every", "archive_tests", "archive_min_judged"))
    return ", ".join(w for k, v in settings.items() if k not in skip and (w := words[k](v)))


def _share(stats: dict | None) -> str:
    """"median (share ≥ 0.7)" of a stats block, – when absent."""
    if not stats:
        return "–"
    return f"{stats['median']:.3f} ({100 * stats['frac_ge_0_7']:.0f} %)"


def fragment(reeval: dict) -> str:
    rows = []
    for key, h in reeval["summary"]["headline"].items():
        p = float(key.removeprefix("reeval_"))
        rows.append([key.replace("_", " "), h["recorded"]["median"],
                     h["recorded"]["frac_ge_0_7"], h["remeasured"]["median"],
                     h["remeasured"]["frac_ge_0_7"], h["inflation_median"],
                     *[record_after(reeval["robots"], p, n) for n in CHECKPOINTS]])
    size = ("published size" if reeval["preset"] == "full"
            else "reduced (published: 100 runs × 1,200 tests)")
    intro = (
        f"<p class=\"note\">Braccini et al.'s protocol: N = {reeval['n_nodes']}, p = "
        f"{', '.join(f'{b:g}' for b in reeval['biases'])}, "
        f"{', '.join(p.replace('_', ' ') for p in reeval['processes'])}, {reeval['n_runs']} "
        f"runs × {reeval['n_tests']} tests of {reeval['test_steps']} steps per setting ({size}); "
        f"every final champion re-measured on {reeval['remeasure_tests']} fresh test(s). "
        f"{_coupling(reeval)}"
        f"Published (recorded, no re-evaluation): median {PUBLISHED['median_best']}, "
        f"{100 * PUBLISHED['frac_ge_0_7']:.0f} % ≥ 0.7. Goal with re-evaluation: re-measured "
        f"median ≥ {GOAL['remeasured_median']}, ≥ {100 * GOAL['remeasured_frac_ge_0_7']:.0f} % "
        f"≥ 0.7. Last columns: the median champion record after that many tests (– if the "
        f"runs are shorter).</p>")
    html = intro + table(["setting", "recorded median", "recorded ≥ 0.7", "re-measured median",
                          "re-measured ≥ 0.7", "inflation", *[f"record @{n}" for n in
                                                              CHECKPOINTS]], rows)
    variants = reeval["summary"].get("variants")
    if variants:  # the protocol's variants, beside the settings above
        html += (f"<p class=\"note\">Variants of the protocol (same runs, sizes and "
                 f"coupling, the changes listed); the goal rows read "
                 f"{reeval.get('goal_setting', 'reeval_0.2').replace('_', ' ')}.</p>"
                 + table(["variant", "changes", "runs", "recorded median", "recorded ≥ 0.7",
                          "re-measured median", "re-measured ≥ 0.7", "acceptances (median)",
                          "last champion re-measured (≥ 0.7)",
                          "from random starts (≥ 0.7)", "judge's tests per run",
                          "robot-tests per run, at most"],
                         [[name, variant_changes(v["settings"]), v["n_runs"],
                           v["recorded"]["median"], v["recorded"]["frac_ge_0_7"],
                           v["remeasured"]["median"], v["remeasured"]["frac_ge_0_7"],
                           v["n_accepted_median"], _share(v.get("remeasured_last")),
                           _share(v.get("remeasured_random")),
                           v.get("judged_tests_per_run", 0),
                           v.get("robot_tests_max", reeval["n_tests"]
                                 + v.get("judged_tests_per_run", 0))]
                          for name, v in variants.items()])
                 + "<p class=\"note\">With an archive, the run reports the best champion "
                   "it has seen (recorded: its record); the last champion of the same runs, "
                   "re-measured on the same fresh tests, beside it. A judged archive's fresh "
                   "tests are extra robot-tests (counted), on streams the re-measurement "
                   "never uses; a final race's too, and a variant within the budget "
                   "shortens its search so that search, judge and race together make at "
                   "most the protocol's tests (robot-tests per run).</p>")
    top = reeval["summary"].get("ceiling")
    if top:  # the yardstick: a hand-written reactive avoider measured the same way
        html += (f"<p class=\"note\">Yardstick: a hand-written reactive avoider (turn away "
                 f"when one of the {top['best_span']} sensors nearest the heading on a side "
                 f"fires), {top['n_robots']} robots measured like the champions on "
                 f"{top['n_tests']} fresh test(s): median {top['median_mean']:.3f}, best "
                 f"single test {top['best_test']:.3f}.</p>")
    tables = reeval["summary"].get("table_ceiling")
    if tables:  # beside the yardstick: the best controller a table search finds
        html += table_fragment(tables)
    spread = {k: v for k, v in reeval["summary"].get("remeasured_spread_median", {}).items()
              if v is not None}
    if spread:  # a small spread: a champion's score is steady, its record was a lucky spell
        html += ("<p class=\"note\">Median spread (standard deviation) of a champion's score "
                 "between its fresh tests: " + ", ".join(
                     f"{k.replace('_', ' ')} {v:.3f}" for k, v in spread.items()) + ".</p>")
    kinds = reeval["summary"].get("behaviour")
    if kinds:  # older artifacts have no traced test
        html += ("<p class=\"note\">What the champions do on one more fresh test: fitness ≥ 0.7 "
                 "(avoids); in contact over half the test (stuck: mostly both wheels on against "
                 "a wall, blind to the sensors); both wheels on under 30 % of the steps (not "
                 "driving: stopped or turning in place); the rest (other).</p>"
                 + table(["setting", "avoids", "stuck", "not driving", "other"],
                         [[k.replace("_", " "), v["avoids"], v["stuck"], v["not_driving"],
                           v["other"]] for k, v in kinds.items()]))
    return html
