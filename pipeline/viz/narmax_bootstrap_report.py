"""The E5 (bootstrapped route to a blue pillar) part of the NARMAX page: the fitted v_r and
ω_r over the learned sub-controllers, the sub-controllers found inside ω_r by fixing the
flags, the folds by run and the closed-loop count beside the published."""

from __future__ import annotations

from html import escape
from typing import Any

from pipeline.viz.report import table

PUBLISHED_V = "v_r = +0.100 − 0.100·d"
PUBLISHED_OMEGA = ("ω_r = +0.100·d + ω_w − o·ω_w + o·ω_o − o·c·ω_o + o·c·ω_t + d·o·ω_w − "
                   "d·o·ω_o + d·o·c·ω_o − d·o·c·ω_t")


def bootstrap_section(models: dict[str, Any], closed: dict[str, Any]) -> str:
    val = models["validation"]
    rows = [[name, f"{r['n_success']}/{r['n_runs']}",
             f"{100 * r['success_ci'][0]:.0f}–{100 * r['success_ci'][1]:.0f} %"]
            for name, r in closed["results"].items()]
    rows.append(["published (study)", "10/10", "–"])
    share = models["flag_share"]
    return "".join([
        "<h3>E5 bootstrapping: a route to a blue pillar over learned controllers</h3>",
        "<p class='note'>Inputs per logged scan: ω_o = the learned E3 polynomial, ω_t = the "
        "learned E4 polynomial, ω_w = seek the pillar (bearing of its returns), d = pillar "
        "within reach, o = an obstacle in the body's corridor ahead, c = 0 other, 1 green, "
        f"2 red (from the laser intensities). {models['n_runs']} demonstration runs, "
        f"{models['n_samples']} scans (d = 1 in {100 * share['d']:.0f} %, o = 1 in "
        f"{100 * share['o']:.0f} %). Deviation from the study: ω_w seeks the pillar only "
        "(seeking the nearest object ahead drove into the boxes that hide it).</p>",
        f"<p>published: {escape(PUBLISHED_V)}; {escape(PUBLISHED_OMEGA)}<br>"
        f"ours: {escape(models['equations']['v'])}<br>ours: "
        f"{escape(models['equations']['omega'])}</p>",
        "<p>Sub-controllers inside ω_r (flags fixed, <code>NarmaxRegressor.fix</code>):</p>",
        table(["switch", "v_r", "ω_r"],
              [[s["switch"], s["v"], s["omega"]] for s in models["sub_controllers"]], left=3),
        f"<p>Blocked folds by run: normalised RMSE of ω_r {val['omega']['one_step']['nrmse']:.3f}"
        f" (R² {val['omega']['one_step']['r2']:.3f}); v_r is exact "
        f"(RMSE {val['v']['one_step']['rmse']:.1e}).</p>",
        f"<p>Closed loop in {escape(closed['scenario'])}: reached within "
        f"{closed['reach_m']} m of the pillar in {closed['n_steps'] * closed['dt']:.0f} s "
        "without a collision, the same starts for both controllers.</p>",
        table(["controller", "reached", "Wilson 95 %"], rows, left=1),
    ])


def bootstrap_numbers(closed: dict[str, Any]) -> dict[str, float]:
    r = closed["results"]["narmax"]
    return {"e5/success_rate": r["n_success"] / r["n_runs"]}


PUBLISHED_C = ("v_c = v_r + 0.1·s; ω_c = −0.033 + 1.016·ω_r + 0.144·u4 − 0.088·u5 + 0.004·u6 − "
               "0.131·u7 + 0.014·u8 + 0.208·ω_r² − 0.026·u4² + 0.029·u5² + 0.062·u7² − "
               "0.025·u4·u8 + 0.394·s − 1.051·s·ω_r − 0.145·s·u4 − 0.060·s·u5 − 0.040·s·u6 + "
               "0.026·s·u7")


def doors_section(models: dict[str, Any], closed: dict[str, Any]) -> str:
    val = models["validation"]
    rows = [[name, f"{r['n_success']}/{r['n_runs']}",
             f"{sum(r['reached_pillar'])}/{r['n_runs']}", f"{sum(r['finished'])}/{r['n_runs']}",
             f"{sum(c == 0 for c in r['collisions'])}/{r['n_runs']}"]
            for name, r in closed["results"].items()]
    rows.append(["published (study)", "10/10", "–", "–", "–"])
    return "".join([
        "<h3>E6 extended bootstrapping: route, wait for the pillar to go, two doors</h3>",
        "<p class='note'>Inputs per logged scan: v_r, ω_r = the learned E5 polynomials, "
        "u1..u11, s = 1 once the pillar, having been reached, is out of view (it is taken "
        f"away at {closed['removed_s']:.0f} s). {models['n_runs']} demonstration runs, "
        f"{models['n_samples']} scans (s = 1 in {100 * models['s_share']:.0f} %); the "
        "demonstrator passes the doors by steering for the deepest opening ahead.</p>",
        f"<p>published: {escape(PUBLISHED_C)}<br>ours (sizes by BIC: "
        f"{len(models['term_tables']['v'])} and {len(models['term_tables']['omega'])} terms): "
        f"{escape(models['equations']['v'])}<br>ours: {escape(models['equations']['omega'])}"
        + ("" if "published_size" not in models else
           "<br>ours at the published sizes (superset + backward elimination, controller "
           "<code>narmax_published_size</code>): "
           f"{escape(models['published_size']['equations']['v'])}; "
           f"{escape(models['published_size']['equations']['omega'])}") + "</p>",
        "<p>Sub-controllers inside (s fixed): </p>",
        table(["state", "v_c", "ω_c"], [[k, v["v"], v["omega"]]
                                         for k, v in models["sub_controllers"].items()],
              left=3),
        f"<p>Blocked folds by run: normalised RMSE of v_c {val['v']['one_step']['nrmse']:.3f}, "
        f"of ω_c {val['omega']['one_step']['nrmse']:.3f}.</p>",
        f"<p>Closed loop in {escape(closed['scenario'])}, {closed['n_steps'] * closed['dt']:.0f}"
        f" s: completed = reached the pillar before it went, past x = {closed['finish_x']} m "
        "(both doors), no collision.</p>",
        table(["controller", "completed", "reached the pillar", "past the doors",
               "no collision"], rows, left=1),
        "<p class='note'>At the published size (17 terms for ω_c) the polynomial waits at "
        "the pillar but touches a post of the first door every time: the passage depends on "
        "where the posts are to a few centimetres, which 17 terms of 11 sector means do not "
        "resolve (30 and 45 terms by backward elimination did not either); the size BIC "
        "chooses does, at the cost of a far longer equation.</p>",
    ])


def doors_numbers(closed: dict[str, Any]) -> dict[str, float]:
    r = closed["results"]["narmax"]
    return {"e6/success_rate": r["n_success"] / r["n_runs"]}
