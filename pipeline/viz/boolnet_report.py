"""Report fragment of the Boolean-network sweep: an HTML section and its headline metrics,
shown beside the published anchors. The lead wires it into the report site; nothing here
reads files: it takes the ``boolnet_sweep`` artifact (a dict) and the figures' folder name."""

from __future__ import annotations

from html import escape

from pipeline.viz.report import figure, table

#: Published numbers (fitness on 0..1; see shared notes/boolnet-published.md).
PUBLISHED = {
    "best_fitness_no_noise": 0.92,
    "best_fitness_noise": 0.90,
    "braccini_n100_p079_median_best": 0.87,
    "braccini_n100_p079_frac_ge_0_7": 0.78,
}
GOAL = {"remeasured_median": 0.87, "remeasured_frac_ge_0_7": 0.85}


def headline_metrics(sweep: dict) -> dict:
    """Numbers for metrics.json: per re-evaluation setting, recorded vs re-measured champion
    fitness (median, fraction ≥ 0.7, best), the noise inflation, and the sizes they came from."""
    out = {"preset": sweep["preset"], "n_runs": sweep["n_runs"], "n_tests": sweep["n_tests"],
           "n_nodes": sweep["n_nodes"], "published": dict(PUBLISHED), "goal": dict(GOAL)}
    for key, h in sweep["summary"]["headline"].items():
        out[key] = {
            "recorded_median": h["recorded"]["median"],
            "recorded_frac_ge_0_7": h["recorded"]["frac_ge_0_7"],
            "remeasured_median": h["remeasured"]["median"],
            "remeasured_frac_ge_0_7": h["remeasured"]["frac_ge_0_7"],
            "best_recorded": h["best_recorded"],
            "inflation_median": h["inflation_median"],
            "n_generalisation": h["n_generalisation"],
            "generalisation_median": h["generalisation_median"],
        }
    return out


def _best_table(best: list[dict]) -> str:
    if not best:
        return ""
    rows = [[b["process"].replace("_", " "), b["bias"], b["reevaluate"], b["recorded"],
             b["remeasured"], b["n_nodes"], b["derrida"], b.get("derrida_exact", ""),
             b["free_cycle"], b["free_both_wheels_on"], b.get("free_attractors", "")]
            for b in best]
    return ("<p class=\"note\">Best champions (by re-measured fitness), analysed offline: "
            "Derrida value (≈ 1 critical; ours sampled from 200 state pairs, and boolforge's "
            "exact value), and the attractor reached with every sensor bit 0 (free space): cycle "
            "length and the share of its steps with both wheels on; last, the number of "
            "free-space attractors boolforge finds from 200 random states (a lower bound).</p>"
            + table(["process", "bias", "re-eval p", "recorded", "re-measured", "nodes",
                     "Derrida", "Derrida exact (boolforge)", "free-space cycle",
                     "both wheels on", "free-space attractors (boolforge)"], rows))


def fragment(sweep: dict, figures_dir: str = "boolnet") -> tuple[str, dict]:
    """(HTML fragment, headline metrics) for the sweep artifact."""
    metrics = headline_metrics(sweep)
    cells = sweep["summary"]["cells"]
    rows = [[c["reevaluate"], c["process"].replace("_", " "), c["bias"], c["n_runs"],
             c["final_median"], c["best_median"], c["recorded_median"], c["remeasured_median"],
             c["remeasured_frac_ge_0_7"]] for c in cells]
    head_rows = []
    for key, h in sweep["summary"]["headline"].items():
        head_rows.append([key.replace("_", " "), h["recorded"]["median"],
                          h["recorded"]["frac_ge_0_7"], h["remeasured"]["median"],
                          h["remeasured"]["frac_ge_0_7"], h["best_recorded"],
                          h["inflation_median"]])
    reevals = sorted({c["reevaluate"] for c in cells})
    plots = "".join(
        figure(f"{figures_dir}/{value}_reeval{r:g}.png", f"{value} fitness, re-evaluation {r:g}")
        for r in reevals for value in ("recorded", "remeasured", "final", "best"))
    growth = (figure(f"{figures_dir}/size_growth.png", "incremental network size")
              if sweep["summary"]["size_growth_median"] else "")
    reduced = (" (reduced: the published runs have 50 runs × 30 tests)"
               if sweep["preset"] != "full" else "")
    intro = (
        f"<p class=\"note\">Random Boolean networks (N = {sweep['n_nodes']}, K = 3) drive "
        f"foot-bots in the thesis arena ({escape(sweep['arena'])}, noise {sweep['noise']:g}); "
        f"{sweep['n_runs']} runs × {sweep['n_tests']} tests of {sweep['test_steps']} steps per "
        f"(process, bias, re-evaluation) — preset <b>{escape(sweep['preset'])}</b>"
        f"{reduced}. "
        "<i>Recorded</i> is the champion's fitness as the adaptation kept it; <i>re-measured</i> "
        "is the same champion on fresh tests. Published: best about "
        f"{PUBLISHED['best_fitness_no_noise']} without noise, {PUBLISHED['best_fitness_noise']} "
        f"with noise; Braccini et al. (N = 100, p = 0.79) median best "
        f"{PUBLISHED['braccini_n100_p079_median_best']}, "
        f"{100 * PUBLISHED['braccini_n100_p079_frac_ge_0_7']:.0f} % of runs ≥ 0.7 (recorded). "
        f"Goal with re-evaluation: re-measured median ≥ {GOAL['remeasured_median']}, ≥ "
        f"{100 * GOAL['remeasured_frac_ge_0_7']:.0f} % of runs ≥ 0.7.</p>")
    html = (intro
            + table(["setting", "recorded median", "recorded ≥ 0.7", "re-measured median",
                     "re-measured ≥ 0.7", "best recorded", "inflation (median)"], head_rows)
            + table(["re-eval p", "process", "bias", "runs", "final", "best", "recorded",
                     "re-measured", "re-measured ≥ 0.7"], rows, left=2)
            + _best_table(sweep["summary"].get("best_networks", []))
            + plots + growth)
    return html, metrics
