"""The NARMAX section of the report: an HTML fragment, its PNG figures, and headline metrics.

``narmax_section(models, validation, closed_loop) -> (html, figures, metrics)``; figures are
``{file name: PNG bytes}`` to be saved under the report's figures folder (the fragment links
them as ``figures/<name>``)."""

from __future__ import annotations

import io
from html import escape
from typing import Any

import numpy as np

from pipeline.viz.report import figure, table

SECTORS = [f"u{k}" for k in range(1, 12)]


def _png(fig) -> bytes:
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    return buffer.getvalue()


def region_figure(variant: dict[str, Any], title: str = "") -> bytes:
    """Centre profiles (one line per region, u1 right … u11 left) and the demonstration's
    trajectory coloured by region (the robot's "internal map")."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    colours = plt.cm.tab10(np.arange(len(variant["centres"])))
    for row, colour in zip(variant["centres"], colours, strict=True):
        left.plot(range(1, 12), [row[s] for s in SECTORS], marker="o", color=colour,
                  label=f"region {row['region']}")
    left.set(xlabel="sector (1 = rightmost, 11 = leftmost)", ylabel="centre: mean range (m)",
             title="k-means centres of the coarse-coded laser", xticks=range(1, 12))
    left.legend()
    traj = variant["trajectory"]
    regions = np.asarray(traj["region"])
    for r, colour in enumerate(colours):
        mask = regions == r
        right.scatter(np.asarray(traj["x"])[mask], np.asarray(traj["y"])[mask], s=4,
                      color=colour, label=f"region {'ABCDEFGH'[r]}")
    right.set(xlabel="x (m)", ylabel="y (m)", aspect="equal",
              title=f"{title} demonstration coloured by region")
    right.legend(markerscale=3)
    return _png(fig)


def _equation_rows(e1: dict[str, Any]) -> list[list[str]]:
    from pipeline.models.narmax.published import E1_REGIONS, E1_WALL

    def published(terms: dict[str, float], out: str) -> str:
        names = {"1": "", "uhat1": "·û1", "uhat2": "·û2"}
        text = " ".join(f"{'−' if c < 0 else '+'}{abs(c):.3f}{names[t]}"
                        for t, c in terms.items())
        return f"{out} = {text}"

    rows = []
    for region, label in E1_REGIONS.items():
        row = [f"{region} ({label})", published(E1_WALL[region]["v"], "v") + "; "
               + published(E1_WALL[region]["omega"], "ω")]
        for fitted in e1.values():
            eq = fitted["equations"].get(region, {})
            row.append((eq.get("v", "–") + "; " + eq.get("omega", "–")).replace("uhat", "û"))
        rows.append(row)
    return rows


def route_table(e2: dict[str, Any]) -> list[list[Any]]:
    """Published layout: one row per term, ERR (%) and coefficient per region (– = not
    selected)."""
    terms = ["1", *SECTORS]
    tables = e2["regions"]["term_tables"]
    rows = []
    for term in terms:
        row: list[Any] = [term]
        for region in tables:
            hit = [r for r in tables[region] if r["term"] == (term if term == "1"
                                                                else f"{term}(n)")]
            row += ([f"{100 * hit[0]['err']:.2f}", f"{hit[0]['coefficient']:+.3f}"] if hit
                    else [None, None])
        rows.append(row)
    return rows


def _count(result: dict[str, Any]) -> str:
    lo, hi = result["success_ci"]
    return f"{result['n_success']}/{result['n_runs']} ({100 * lo:.0f}–{100 * hi:.0f} %)"


def _closed_rows(closed: dict[str, Any]) -> list[list[str]]:
    from pipeline.models.narmax.published import CLOSED_LOOP

    rows = []
    for name, r in closed["e1"].items():
        rows.append(["E1 right-wall following (≥ 1 lap, no collision)", name, _count(r),
                     "followed the wall (no count)"])
    for name, r in closed.get("e2", {}).items():
        rows.append(["E2 route from 10 points (≥ 1 lap, on route, no collision)", name,
                     _count(r), "regions: followed from any start; single polynomial failed"])
    tests = [("E3 two boxes side by side", closed["e3_boxes"], "e3_boxes"),
             ("E3 left corner", closed["e3_corners"]["left"], "e3_left_corner"),
             ("E3 right corner", closed["e3_corners"]["right"], "e3_right_corner")]
    for label, results, key in tests:
        k, n = CLOSED_LOOP[key]
        for name, r in results.items():
            rows.append([label, name, _count(r), f"{k}/{n}"])
    return rows


def _closed_counts(closed: dict[str, Any]) -> dict[str, dict[str, int]]:
    tests = {"e1": closed["e1"], "e2": closed.get("e2", {}), "e3_boxes": closed["e3_boxes"],
             "e3_left_corner": closed["e3_corners"]["left"],
             "e3_right_corner": closed["e3_corners"]["right"]}
    return {f"{test}/{name}": {"n_success": r["n_success"], "n_runs": r["n_runs"]}
            for test, results in tests.items() for name, r in results.items()}


def _fold_rows(validation: dict[str, Any]) -> list[list[Any]]:
    rows = []
    for variant, res in validation["e1"].items():
        for out in ("v", "omega"):
            m = res[out]["one_step"]
            rows.append([f"E1 {variant}", out, "blocked time folds", m["nrmse"], m["r2"],
                         m["rmse"], "= one step"])
    for label, res in validation.get("e2", {}).items():
        m = res["omega"]["one_step"]
        rows.append([f"E2 route, {label}", "omega", "blocked time folds", m["nrmse"], m["r2"],
                     m["rmse"], "= one step"])
    m = validation["e3"]["omega"]["one_step"]
    rows.append(["E3", "omega", "folds by run", m["nrmse"], m["r2"], m["rmse"], "= one step"])
    real = validation.get("real")
    if real:
        for label in ("static", "arx"):
            one, free = real[label]["one_step"], real[label]["free_run"]
            rows.append([f"{real['log']} (real, {label})", "omega", "blocked time folds",
                         one["nrmse"], one["r2"], one["rmse"], free["nrmse"]])
    return rows


def narmax_section(models: dict[str, Any], validation: dict[str, Any],
                   closed: dict[str, Any]) -> tuple[str, dict[str, bytes], dict[str, Any]]:
    """(HTML fragment, figures, headline metrics) of the NARMAX experiments."""
    from pipeline.models.narmax.published import E3_AVOID

    figures = {"narmax_regions.png": region_figure(next(iter(models["e1"].values())), "E1")}
    if "e2" in models:
        figures["narmax_route_regions.png"] = region_figure(models["e2"]["regions"], "E2")
    e3 = models["e3"]
    published_e3 = "ω = " + " ".join(
        f"{'−' if c < 0 else '+'}{abs(c):.3f}{'' if t == '1' else '·' + t}"
        for t, c in E3_AVOID.items())
    imp = models["impostor_demo"]
    parts = [
        "<p class='note'>Simulated 4 Hz demonstrations (SCITOS-sized robot, Hokuyo 240°, "
        "11 sectors of 22° clipped at 1.5 m; u1 = rightmost), written as MCAP and ingested like "
        "real logs. Terms chosen by FROLS and ranked by ERR; E1 per k-means region.</p>",
        "<h3>E1 right-wall following: models per region (published beside ours)</h3>",
        table(["region", "published", *[f"ours: {v}" for v in models["e1"]]],
              _equation_rows(models["e1"]), left=2 + len(models["e1"])),
        figure("figures/narmax_regions.png", "k-means regions"),
        *([] if "e2" not in models else [
            "<h3>E2 route learning: ω per region (ERR %, coefficient), v clamped at "
            f"{models['e2']['v']} m/s</h3>",
            table(["term", *[f"{r} {c}" for r in models["e2"]["regions"]["term_tables"]
                             for c in ("ERR %", "coef")]], route_table(models["e2"])),
            f"<p>single polynomial for the whole route: "
            f"{escape(models['e2']['single']['equations']['A'])}</p>",
            figure("figures/narmax_route_regions.png", "E2 regions")]),
        "<h3>E3 obstacle avoidance (ERR table)</h3>",
        f"<p>published: {escape(published_e3)}<br>ours ({e3['n_runs']} runs, "
        f"{e3['n_samples']} scans): {escape(e3['equation'])}<br>"
        f"beyond the study, v learned as well: {len(e3['v_model']['terms'])} terms "
        f"(degree {e3['v_model']['params']['degree']}, "
        f"{escape(str(e3['v_model']['params']['criterion']))}), clipped to [0, {e3['v_max']}] "
        "m/s (controller <code>narmax_learned_v</code>; <code>narmax</code> clamps v at "
        f"{e3['v']} m/s as published)</p>",
        table(["term", "coefficient", "ERR (%)"],
              [[r["term"], f"{r['coefficient']:+.3f}", f"{100 * r['err']:.2f}"]
               for r in e3["term_table"]]),
        "<h3>Greedy FROLS and impostors (published 21-term colour polynomial, noise-free)</h3>",
        table(["selection", "true terms missed", "impostors taken", "max |coef error|"],
              [["greedy FROLS (21 terms)", ", ".join(imp["greedy"]["missed"]) or "none",
                ", ".join(imp["greedy"]["impostors"]) or "none",
                imp["greedy"]["max_coef_error"]],
               ["superset + backward elimination", ", ".join(imp["pruned"]["missed"]) or "none",
                ", ".join(imp["pruned"]["impostors"]) or "none",
                imp["pruned"]["max_coef_error"]],
               *([["iterative OFR (Guo et al. 2015)", ", ".join(imp["iofr"]["missed"]) or "none",
                   ", ".join(imp["iofr"]["impostors"]) or "none", imp["iofr"]["max_coef_error"]]]
                 if "iofr" in imp else [])]),
        f"<p class='note'>{imp['pruned']['n_candidates']} candidates; dropped as exact linear "
        f"combinations: {escape(', '.join(imp['pruned']['dropped_dependent']) or 'none')}. "
        "sysidentpy 0.9's FROLS picks the same impostors as our greedy pass (asserted in "
        "tests/models/test_narmax_sysidentpy.py).</p>",
        "<h3>Blocked cross-validation (normalised RMSE: 1.0 = no better than the mean)</h3>",
        table(["model", "output", "folds", "NRMSE one step", "R²", "RMSE", "NRMSE free run"],
              _fold_rows(validation), left=3),
        "<h3>Closed loop (success, Wilson 95 % interval) beside the published counts</h3>",
        table(["test", "controller", "ours", "published"], _closed_rows(closed), left=2),
    ]
    metrics = {
        "e1": {v: {o: validation["e1"][v][o]["one_step"]["nrmse"] for o in ("v", "omega")}
               for v in validation["e1"]},
        "e3_nrmse": validation["e3"]["omega"]["one_step"]["nrmse"],
        "closed_loop": _closed_counts(closed),
        "impostors_greedy": len(imp["greedy"]["missed"]),
        "impostors_pruned": len(imp["pruned"]["missed"]),
    }
    if validation.get("real"):
        metrics["real_log_nrmse"] = {label: validation["real"][label]["one_step"]["nrmse"]
                                     for label in ("static", "arx")}
    return "\n".join(parts), figures, metrics
