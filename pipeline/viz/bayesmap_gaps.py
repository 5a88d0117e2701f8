"""The recognition section's explanation of the per-step gaps (issue 9): why the published
per-step rule (the type drawn from P(Env | Lum) at each observation) falls short of the paper's
rates here, measured from the ``bayes_recognition`` artifact alone — every number below is the
stage's output, none typed in.

* I0 and I2 beside I1: the recogniser knowing only {I0, I2} (group ``I02``, the published
  situation: its I1 never won), the posterior mass I1 takes from each, and where (Lum value, x
  along the board) the per-step confusions happen.
* The dark steps (F, H1): what the Gaussian over Lum does with a uniform Lum, against the
  histogram and the dark value; and what F's term costs E2 (the paper's E2 at 45 %).
* The window rule: the type drawn from the last few observations' posterior, beside the
  per-step one, and its expected hit rate against the window's length.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from typing import Any


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    from pipeline.viz.bayesmap_report import _table as table

    return table(header, rows)


def _pct(v: float | None) -> str:
    return "–" if v is None else f"{100 * v:.0f} %"


def _p(v: float) -> str:
    return f"{v:.2f}"


def _col(m: Sequence[Sequence[float]], types: Sequence[str], truth: str, other: str) -> float:
    return m[types.index(truth)][types.index(other)]


def _rate(res: dict, t: str, *path: str) -> float:
    x: Any = res
    for key in path:
        x = x[key]
    return x["rates"][res["types"].index(t)] if "rates" in x else x[res["types"].index(t)]


def _i_pair_html(rec: dict, metrics: dict[str, float]) -> str:
    """I0 and I2 with and without I1 in the recogniser."""
    groups, published = rec["groups"], rec["published"]
    tri, pair = groups["I"], groups["I02"]
    types, w = tri["types"], tri["gaussian"]["window"]["window"]
    rows, sentences = [], []
    exp3 = tri["gaussian"]["drawn"]["expected"]
    for t in ("I0", "I2"):
        i3, i2 = types.index(t), pair["types"].index(t)
        taken = _col(exp3, types, t, "I1")
        metrics[f"recognition.I.{t}.i1_mass"] = taken
        rows.append((t, _pct(published["I"].get(t)),
                     _pct(tri["gaussian"]["drawn"]["rates"][i3]),
                     _pct(tri["gaussian"]["drawn"]["expected_rates"][i3]), _pct(taken),
                     _pct(pair["gaussian"]["drawn"]["rates"][i2]),
                     _pct(pair["gaussian"]["drawn"]["expected_rates"][i2]),
                     _pct(pair["histogram"]["drawn"]["rates"][i2]),
                     _pct(pair["dark"]["drawn"]["rates"][i2]),
                     _pct(pair["gaussian"]["argmax"]["rates"][i2]),
                     _pct(tri["gaussian"]["window"]["drawn"]["rates"][i3]),
                     _pct(pair["gaussian"]["window"]["drawn"]["rates"][i2])))
    # Where the per-step confusions happen: the Lum value losing each type the most mass,
    # without I1 (what is left when I1 never wins).
    by_lum3, by_lum2 = tri["gaussian"]["by_lum"], pair["gaussian"]["by_lum"]
    bx2 = pair["gaussian"].get("by_x")
    for t, other in (("I0", "I2"), ("I2", "I0")):
        i2 = pair["types"].index(t)
        counts = by_lum2["counts"][i2]
        total = max(sum(counts), 1)
        lost = [c * (1.0 - by_lum2["posterior"][i2][lum]) for lum, c in enumerate(counts)]
        worst = max(range(len(lost)), key=lambda lum: lost[lum])
        text = (f"Knowing {{I0, I2}}, {t} loses {_pct(sum(lost) / total)} of its posterior mass"
                f" to {other}, {_pct(lost[worst] / total)} at Lum {worst}"
                f" ({_pct(counts[worst] / total)} of {t}'s observations, P({t} | Lum {worst}) ="
                f" {_p(by_lum2['posterior'][i2][worst])})")
        if bx2:
            rates = [(r, j) for j, r in enumerate(bx2["expected"][i2]) if r is not None]
            (lo, jl), (hi, jh) = min(rates), max(rates)
            e = bx2["edges"]
            text += (f"; along the board from {_pct(lo)} at x {e[jl]:.1f}–{e[jl + 1]:.1f} m to"
                     f" {_pct(hi)} at x {e[jh]:.1f}–{e[jh + 1]:.1f} m")
        sentences.append(text)
    lum_rows = []
    n_lum = len(by_lum3["counts"][0])
    for lum in range(n_lum):
        seen = [by_lum3["counts"][i][lum] for i in range(len(types))]
        if not any(seen):
            continue
        lum_rows.append((str(lum), *[_pct(c / max(sum(by_lum3["counts"][i]), 1))
                                     for i, c in enumerate(seen)],
                         *[_p(by_lum3["posterior"][i][lum]) for i in range(len(types))],
                         *[_p(by_lum2["posterior"][i][lum])
                           for i in range(len(pair["types"]))]))
    x_rows = []
    bx3 = tri["gaussian"].get("by_x")
    if bx3 and bx2 and bx3["edges"] == bx2["edges"]:
        edges = bx3["edges"]
        for j in range(len(edges) - 1):
            cells = []
            for t in types:
                i3 = types.index(t)
                cells += [str(bx3["counts"][i3][j]), _pct(bx3["expected"][i3][j])]
                if t in pair["types"]:
                    cells.append(_pct(bx2["expected"][pair["types"].index(t)][j]))
                mode = bx3["lum_mode"][i3][j]
                cells.append("–" if mode is None else str(mode))
            x_rows.append((f"{edges[j]:.1f}–{edges[j + 1]:.1f}", *cells))
    out = [
        "<h4>Why I0 and I2 fall short per step: I1 recognised</h4>",
        "<p>The published recogniser never recognised I1 (a flat single Gaussian always lost),"
        " so I0 and I2 competed with each other alone. Ours does recognise I1, whose Lum (the"
        " lamp and a second source) lies between I0's and I2's. Below, the same test"
        " observations with the recogniser knowing only {I0, I2} (group I02, the published"
        " situation) beside I0–I2; <i>expected</i> is the drawn rule's hit rate without the"
        " draws' noise (the mean posterior of the true type), <i>mass I1 takes</i> the mean"
        f" P(I1 | Lum) over the type's observations; window: the last {w} observations"
        " (below).</p>",
        _table(("type", "published", "drawn, I0–I2", "expected, I0–I2", "mass I1 takes",
                "drawn, {I0, I2}", "expected, {I0, I2}", "drawn, {I0, I2} (histogram)",
                "drawn, {I0, I2} (dark value)", "argmax, {I0, I2}",
                f"window {w}, I0–I2", f"window {w}, {{I0, I2}}"), rows),
        "<p>Where the rest goes: " + html.escape(". ".join(sentences)) + ". Per Lum value"
        " (Gaussian term, test observations): each type's share of its observations at that"
        " Lum, and P(Env | Lum) knowing I0–I2 and knowing {I0, I2}:</p>",
        _table(("Lum", *[f"{t} obs." for t in types], *[f"P({t}), I0–I2" for t in types],
                *[f"P({t}), {{I0, I2}}" for t in pair["types"]]), lum_rows)]
    if x_rows:
        head = []
        for t in types:
            head += [f"{t} obs.", f"{t} expected, I0–I2"]
            if t in pair["types"]:
                head.append(f"{t} expected, {{I0, I2}}")
            head.append(f"{t} most frequent Lum")
        out += ["<p>Along the board (the robot's x at each test observation, bins of"
                f" {rec['params'].get('x_bin_m', 0.4):g} m), the per-step expected hit"
                " rate:</p>", _table(("x (m)", *head), x_rows)]
    return "\n".join(out)


def _dark_html(rec: dict, metrics: dict[str, float]) -> str:
    """F and H1 in full shadow: the Gaussian, the histogram and the dark value; F's cost to E2."""
    groups, published = rec["groups"], rec["published"]
    parts, rows = [], []
    for group, dark_type in (("EF", "F"), ("H", "H1")):
        if group not in groups:
            continue
        res = groups[group]
        types = res["types"]
        i = types.index(dark_type)
        g = res["gaussian"]
        mean = sum(lum * p for lum, p in enumerate(g["table"][i]))
        std = sum((lum - mean) ** 2 * p for lum, p in enumerate(g["table"][i])) ** 0.5
        rows.append((f"{dark_type} ({group})", _pct(published[group].get(dark_type)),
                     _pct(g["drawn"]["rates"][i]), _pct(g["drawn"]["expected_rates"][i]),
                     _pct(res["histogram"]["drawn"]["rates"][i]),
                     _pct(res["dark"]["drawn"]["rates"][i]),
                     _pct(g["window"]["drawn"]["rates"][i]),
                     f"{mean:.1f} ± {std:.1f}",
                     " ".join(str(lum) for lum in range(len(g["table"][i]))
                              if g["by_lum"]["posterior"][i][lum] >= 0.5)))
        counts = g["by_lum"]["counts"][i]
        share = [c / max(sum(counts), 1) for c in counts]
        wins = [lum for lum in range(len(share)) if g["by_lum"]["posterior"][i][lum] >= 0.5]
        parts.append(
            f"{dark_type}'s Lum in full shadow is the argmax of noise: each of the"
            f" {len(share)} values holds {_pct(min(share))}–{_pct(max(share))} of its test"
            f" observations. The single Gaussian fitted to it ({mean:.1f} ± {std:.1f}) puts"
            f" {_pct(sum(g['table'][i][lum] for lum in wins))} of its probability on the Lum"
            f" values it wins per step ({' '.join(map(str, wins))}), which hold"
            f" {_pct(sum(share[lum] for lum in wins))} of its observations; the rest lies"
            " under the lit types' peaks, where it loses its own observations and takes a"
            " share of every lit one. The histogram term (the uniform Lum as it is) gives"
            f" {dark_type} {_pct(res['histogram']['drawn']['expected_rates'][i])} per step"
            f" (expected) against the Gaussian's {_pct(g['drawn']['expected_rates'][i])}, the"
            f" dark value {_pct(res['dark']['drawn']['expected_rates'][i])}")
    f_rows = []
    if "E" in groups and "EF" in groups:
        e, ef = groups["E"], groups["EF"]
        for t in e["types"]:
            taken = _col(ef["gaussian"]["drawn"]["expected"], ef["types"], t, "F")
            metrics[f"recognition.EF.{t}.f_mass"] = taken
            f_rows.append((t, _pct(published["EF"].get(t)),
                           _pct(_rate(e, t, "gaussian", "drawn")),
                           _pct(_rate(ef, t, "gaussian", "drawn")), _pct(taken),
                           _pct(_col(ef["dark"]["drawn"]["expected"], ef["types"], t, "F"))))
    out = ["<h4>The dark steps: F and H1 per step, Gaussian against the dark value</h4>",
           _table(("type", "published", "drawn (Gaussian)", "expected (Gaussian)",
                   "drawn (histogram)", "drawn (dark value)", "window, drawn (Gaussian)",
                   "its Gaussian: Lum mean ± std", "Lum it wins per step (Gaussian)"), rows),
           "<p>" + html.escape(". ".join(parts)) + ". A uniform Lum says little about"
           " darkness whatever the term: one observation is recognisable as dark only when"
           " darkness has a value of its own (the dark value).</p>"]
    if f_rows:
        out += ["<p>E2 against F (the paper: E2 45 % beside F, confused with it). F's term"
                " takes a share of every E type's mass per step, not E2's alone; with the dark"
                " value it takes none:</p>",
                _table(("type", "published (with F)", "drawn, E0–E2", "drawn, E0–E2 and F",
                        "mass F takes (Gaussian)", "mass F takes (dark value)"), f_rows)]
    return "\n".join(out)


def _window_html(rec: dict, metrics: dict[str, float]) -> str:
    """The window rule beside the per-step and the accumulated ones; its curve."""
    groups, published = rec["groups"], rec["published"]
    any_res = next(iter(groups.values()))["gaussian"]["window"]
    w, windows = any_res["window"], [c["window"] for c in any_res["curve"]]
    rows, curve_rows = [], []
    for group, res in groups.items():
        g = res["gaussian"]
        for i, t in enumerate(res["types"]):
            metrics[f"recognition.{group}.{t}.window_drawn"] = g["window"]["drawn"]["rates"][i]
            rows.append((group, t, _pct(published.get(group, {}).get(t)),
                         _pct(g["drawn"]["rates"][i]), _pct(g["window"]["drawn"]["rates"][i]),
                         _pct(g["window"]["argmax"]["rates"][i]),
                         _pct(res["dark"]["window"]["drawn"]["rates"][i]),
                         _pct(g["accumulated"]["drawn"]["rates"][i])))
            curve_rows.append((group, t, *[_pct(c["expected_rates"][i])
                                           for c in g["window"]["curve"]]))
    fixed = rec["params"].get("window_tau", 0)
    tempering = (f"each likelihood raised to 1/τ with τ = {fixed:g}"
                 + (" (the window's observations taken as independent, the per-step rule's"
                    " assumption)" if fixed == 1 else "") if fixed else
                 "each likelihood raised to 1/τ, τ chosen on the tuning runs by the mean log"
                 " probability of the true type, as the accumulated rule's")
    return "\n".join([
        f"<h4>The window rule: the type drawn from the last {w} observations</h4>",
        f"<p>Beside the published per-step rule, a stated rule of its own: at each observation"
        f" the type is drawn from P(Env | Lum_k-{w - 1}..k) ∝ Π P(Lum_j | Env)^(1/τ) over the"
        f" last {w} observations ({w * rec['params']['lum_every'] / 10:g} s; the run so far"
        f" while shorter), {tempering}. Unlike the accumulated rule it forgets, so it follows a"
        " change of type (the arena). The window's length was chosen on the placements of"
        " seed 1 (the report's are seed 0's).</p>",
        _table(("group", "type", "published (per step)", "per step, drawn",
                f"window {w}, drawn", f"window {w}, argmax", f"window {w}, drawn (dark value)",
                "accumulated, drawn"), rows),
        "<p>Expected hit rate (Gaussian term, the drawn rule without the draws' noise) against"
        " the window's length in observations (1: per step):</p>",
        _table(("group", "type", *[str(n) for n in windows]), curve_rows)])


def gaps_html(rec: dict) -> tuple[str, dict[str, float]]:
    """(HTML, {metric: value}) of the per-step gaps' explanation; empty parts are left out
    (a recognition run with only some of the groups)."""
    metrics: dict[str, float] = {}
    groups = rec["groups"]
    if not all("window" in res["gaussian"] for res in groups.values()):
        return "", metrics  # an artifact from before the window rule
    parts = []
    if "I" in groups and "I02" in groups:
        parts.append(_i_pair_html(rec, metrics))
    if "EF" in groups or "H" in groups:
        parts.append(_dark_html(rec, metrics))
    parts.append(_window_html(rec, metrics))
    return "\n".join(parts), metrics
