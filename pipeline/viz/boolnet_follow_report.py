"""Report section of the robot-following stage (``boolnet_follow``): per published variant
the best (recorded) and re-measured champion fitness and how often re-measured champions are
on target, then the all-processes variant's cells and box plots. Takes the artifact (a dict);
reads no files."""

from __future__ import annotations

from html import escape

from pipeline.viz.report import figure, table

#: The thesis' chapter 4.3 (fitness on 0..100 there): on the "less static" prey every
#: process' median lies in [50, 60]; networks ≥ 70 in the small-obstacles arena score above 60.
PUBLISHED = {"less_static_median_best": 0.55, "generalisation_above": 0.60}


def _headline(summary: dict) -> dict:
    """The published rule's setting (no re-evaluation) when present, else the first one."""
    head = summary["headline"]
    return head.get("reeval_0", next(iter(head.values())))


def follow_metrics(follow: dict) -> dict[str, float]:
    """Numbers for metrics.json, keyed ``following/<variant>/<what>``."""
    out = {}
    for variant, s in follow["summary"].items():
        h = _headline(s)
        out[f"following/{variant}/median_best"] = h["recorded"]["median"]
        out[f"following/{variant}/remeasured_median"] = h["remeasured"]["median"]
        out[f"following/{variant}/remeasured_on_target"] = s["remeasured_following_median"]
    chosen = follow["summary"].get(follow["all_processes_variant"])
    if chosen is not None:
        out["following/generalisation_median"] = _headline(chosen)["generalisation_median"]
    return out


def fragment(follow: dict, figures_dir: str = "boolnet_follow") -> str:
    """HTML of the following section."""
    rows = []
    for variant, s in follow["summary"].items():
        h = _headline(s)
        processes = sorted({c["process"] for c in s["cells"]})
        rows.append([variant.replace("_", " "), ", ".join(p.replace("_", " ") for p in processes),
                     h["recorded"]["median"], h["best_recorded"], h["remeasured"]["median"],
                     s["remeasured_following_median"], h["n_generalisation"],
                     h["generalisation_median"]])
    chosen = follow["all_processes_variant"]
    cells = follow["summary"].get(chosen, {"cells": []})["cells"]
    cell_rows = [[c["process"].replace("_", " "), c["bias"], c["n_runs"], c["best_median"],
                  c["final_median"], c["remeasured_median"]] for c in cells]
    reduced = (" (reduced; published: 50 runs × 60 tests)" if follow["preset"] != "full"
               else "")
    intro = (
        f"<p class=\"note\">Robot following: 6 proximity blocks + 6 range-and-bearing sectors "
        f"(60°, line of sight) drive N = {follow['n_nodes']} networks; fitness F_avoid/3 + "
        f"2/3·F2 (F2 = a prey detected at ≥ the minimum distance; <i>equal weights</i>: the "
        f"first batches' 0.5/0.5); {follow['n_runs']} runs × {follow['n_tests']} tests of "
        f"{follow['test_steps']} steps, noise {follow['noise']:g}, preset "
        f"<b>{escape(follow['preset'])}</b>{reduced}. Variants in the published order. "
        f"<i>On target</i>: share of the re-measured tests' steps with F2 = 1. Published "
        f"(thesis, less static prey): every process' median {PUBLISHED['less_static_median_best']}"
        f" ± 0.05; networks ≥ 0.7 score above {PUBLISHED['generalisation_above']} among small "
        f"obstacles.</p>")
    plots = "".join(figure(f"{figures_dir}/{v}_{value}.png",
                           f"following, {v.replace('_', ' ')}: {value} fitness")
                    for v in follow["summary"] for value in ("best", "remeasured"))
    return (intro
            + table(["variant", "processes", "median best (recorded)", "best", "re-measured "
                     "median", "on target (median)", "runs ≥ 0.7", "small obstacles (median)"],
                    rows, left=2)
            + f"<p class=\"note\">{escape(chosen.replace('_', ' '))}: every process.</p>"
            + table(["process", "bias", "runs", "best", "final", "re-measured"], cell_rows)
            + plots)
