"""The E4 (colour-dependent turning) part of the NARMAX page: the published and our 21-term
polynomials, their ERR table, the blocked folds by run and the closed-loop turn signs."""

from __future__ import annotations

from html import escape
from typing import Any

from pipeline.viz.report import table

PUBLISHED = {"green": 0.97651, "red": 0.98837, "cramers_v": 0.96}


def published_equation() -> str:
    from pipeline.models.narmax.published import COLOUR_TURNING

    def term(factors: tuple[str, ...]) -> str:
        if len(factors) == 2 and factors[0] == factors[1]:
            return f"·{factors[0]}²"
        return "".join(f"·{f}" for f in factors)

    return "ω = " + " ".join(f"{'−' if c < 0 else '+'}{abs(c):.3f}{term(f)}"
                             for f, c in COLOUR_TURNING)


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f} %"


def colour_section(models: dict[str, Any], closed: dict[str, Any]) -> str:
    """HTML of E4: equations, ERR table, validation, closed loop beside the published."""
    val = models["validation"]
    ours, pub = val["omega"]["one_step"], val["published_polynomial"]["one_step"]
    rows = []
    for name, r in closed["results"].items():
        rows.append([name, _pct(r["green"]["turn_share"]), _pct(r["red"]["turn_share"]),
                     f"{r['cramers_v']:.2f}",
                     f"{r['green']['n_success']}/{r['green']['n_runs']}, "
                     f"{r['red']['n_success']}/{r['red']['n_runs']}"])
    rows.append(["published (study)", _pct(PUBLISHED["green"]), _pct(PUBLISHED["red"]),
                 f"{PUBLISHED['cramers_v']:.2f}", "–"])
    return "".join([
        "<h3>E4 colour-dependent turning (red → right, green → left)</h3>",
        "<p class='note'>The colour index c (1 green, 2 red) of the nearest obstacle is read "
        "from the laser intensities in the scan tables (simulated by surface colour: "
        f"green {models['bands']['green']:g}, red {models['bands']['red']:g} ± "
        f"{models['tolerance']:g}), held while nothing coloured is in view. "
        f"{models['n_runs']} demonstration runs ({', '.join(models['demos'])}), "
        f"{models['n_samples']} scans; degree 2 in u1..u11 and c, "
        f"{len(models['term_table'])} terms; v clamped at {models['v']} m/s in the loop.</p>",
        f"<p>published: {escape(published_equation())}<br>"
        f"ours: {escape(models['equation'])}<br>"
        f"plain greedy FROLS: {escape(models['greedy_equation'])}</p>",
        table(["term", "coefficient", "ERR (%)"],
              [[r["term"], f"{r['coefficient']:+.3f}", f"{100 * r['err']:.2f}"]
               for r in models["term_table"]]),
        f"<p>Blocked folds by run (never one run on both sides): normalised RMSE of ω "
        f"{ours['nrmse']:.3f} (R² {ours['r2']:.3f}); the published polynomial on the same "
        f"held-out scans {pub['nrmse']:.3f} (R² {pub['r2']:.3f}). Term selection on the "
        "same folds: " + ", ".join(
            f"{name} {m['nrmse']:.3f}" for name, m in models.get("refinement_folds", {}).items())
        + " (none = greedy FROLS, prune = superset + backward elimination, iofr = iterative "
        "OFR).</p>",
        f"<p>Closed loop: {closed['n_runs']} runs per colour room, {closed['n_steps']} steps "
        f"of {closed['dt']} s, the same starts for every controller.</p>",
        table(["controller", "ω > 0 at green", "ω < 0 at red", "Cramér's V",
               "runs without collision (green, red)"], rows, left=1),
        "<p class='note'>The published polynomial as printed gives ω > 0 at red in free "
        "space (all sectors 1.5 m, c = 2: ω = +0.151), so it cannot turn right there on "
        "our sector scale; mirrored (u1 = leftmost) it does no better. Its inputs were "
        "probably scaled differently from what the study prints.</p>",
    ])


def colour_numbers(models: dict[str, Any], closed: dict[str, Any]) -> dict[str, float]:
    r = closed["results"]["narmax"]
    runs = r["green"]["n_runs"] + r["red"]["n_runs"]
    return {"e4/green/omega_positive": r["green"]["turn_share"],
            "e4/red/omega_negative": r["red"]["turn_share"],
            "e4/cramers_v": r["cramers_v"],
            "e4/clean_runs": (r["green"]["n_success"] + r["red"]["n_success"]) / runs,
            "e4/omega_nrmse": models["validation"]["omega"]["one_step"]["nrmse"]}
