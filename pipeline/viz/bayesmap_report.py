"""The Bayesian-maps section of the report: an HTML fragment (figures inline as SVG, so the
fragment is one string with no files beside it) and the headline metrics, from the
``bayes_maps`` artifact. The lead wires it into the report; nothing here writes files.
"""

from __future__ import annotations

import html
import io
from collections.abc import Iterable, Sequence
from typing import Any

MEASURES = {
    "ball_pushing": "ball within ±45° ahead and ≤ 12 cm from the body",
    "wall_left": "nearest wall on the left (30°–150°) at 25–45 cm, from first reaching it",
    "wall_right": "nearest wall on the right (30°–150°) at 25–45 cm, from first reaching it",
    "avoidance": "steps without contact (success: no contact at all)",
}


def _table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_fmt(v))}</td>" for v in row) + "</tr>"
                   for row in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1e-3 and v != 0 else f"{v:.3f}".rstrip("0").rstrip(".")
    return str(v)


def _pct(v: float) -> str:
    return f"{100 * v:.0f} %"


def _png(fig) -> bytes:
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    # No date or software stamp: the same curve gives the same bytes.
    fig.savefig(buffer, format="png", dpi=120, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    return buffer.getvalue()


#: The report's figure of the time-step curve (the site stores it under figures/).
DT_CURVE_PNG = "bayesmap_dt_curve.png"


#: One run of each BM_prox behaviour (the stage's first run of each).
TRAJECTORIES_PNG = "bayesmap_prox_trajectories.png"


def bayesmap_figures(result: dict) -> dict[str, bytes]:
    """PNG figures the fragment shows, by file name."""
    dt = result["bm_prox"]["dt"]
    figures = {DT_CURVE_PNG: mi_curve_png(dt["curve"], dt["chosen_dt_s"])}
    if result["bm_prox"].get("trajectories"):
        figures[TRAJECTORIES_PNG] = trajectories_png(result["bm_prox"]["trajectories"])
    return figures


def trajectories_png(trajectories: dict) -> bytes:
    """One panel per behaviour: the room's walls, the robot centre's path coloured by time
    (start: a circle), the ball's path for ball pushing, and the run's measure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, len(trajectories), figsize=(2.6 * len(trajectories), 2.6))
    for ax, (name, t) in zip(np.atleast_1d(axes), trajectories.items(), strict=True):
        for x0, y0, x1, y1 in t["walls"]:
            ax.plot([x0, x1], [y0, y1], "k-", lw=1.0)
        xy = np.asarray(t["xy"])
        ax.scatter(xy[:, 0], xy[:, 1], c=np.arange(len(xy)), cmap="viridis", s=1.5, lw=0)
        ax.plot(*xy[0], "o", mfc="none", mec="C3", ms=5)
        if t.get("ball"):
            ball = np.asarray(t["ball"])
            ax.plot(ball[:, 0], ball[:, 1], "-", color="C3", lw=0.8, label="ball")
            ax.legend(fontsize=6, loc="lower right")
        ok = "success" if t["success"] else "failure"
        ax.set_title(f"{name}: {ok}, {100 * t['fraction']:.0f} %", fontsize=7)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
    return _png(fig)


def mi_curve_png(curve: Sequence[dict], chosen_dt: float) -> bytes:
    """I(L_t+dt; A | L_t) against dt, bias-corrected and plug-in, the chosen dt and the two
    published values (100 ms in the text, 900 ms in a figure caption)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dt = [r["dt_s"] for r in curve]
    fig, ax = plt.subplots(figsize=(5.5, 3.0))
    ax.plot(dt, [r["cmi_bits"] for r in curve], "o-", label="Miller–Madow corrected")
    ax.plot(dt, [r["cmi_plugin_bits"] for r in curve], ".--", lw=0.8, label="plug-in")
    ax.axvline(chosen_dt, color="k", lw=1.0, label=f"chosen dt = {chosen_dt:g} s")
    for x, name in ((0.1, "paper text"), (0.9, "paper caption")):
        ax.axvline(x, color="grey", ls=":", lw=1.0)
        ax.text(x, 0.02, name, rotation=90, fontsize=7, color="grey", va="bottom")
    ax.set_xlabel("dt (s)")
    ax.set_ylabel("I(L_t+dt; A | L_t) (bits)")
    ax.grid(lw=0.3, alpha=0.6)
    ax.legend(fontsize=7)
    return _png(fig)


def _bm_prox_html(bm: dict) -> tuple[str, dict]:
    sm, dt, pred, chk = bm["sensor_model"], bm["dt"], bm["prediction"], bm["pgmpy_check"]
    metrics = {"bm_prox.localisation.prox_accuracy": sm["prox_accuracy"],
               "bm_prox.localisation.dir_accuracy_prox_1_2": sm["dir_accuracy_prox_1_2"],
               "bm_prox.dt_s": dt["chosen_dt_s"],
               "bm_prox.pgmpy_max_abs_diff": max(chk["max_abs_diff_perception"],
                                                 chk["max_abs_diff_known_location"])}
    rows = []
    for name, b in bm["behaviours"].items():
        metrics[f"bm_prox.{name}.success_rate"] = b["success_rate"]
        metrics[f"bm_prox.{name}.fraction_mean"] = b["fraction_mean"]
        acquired = "–"
        if "acquired_wall" in b:
            acquired = (f"{b['acquired_wall']}/{b['n_runs']}, then "
                        f"{_pct(b['fraction_mean_once_acquired'])}")
        rows.append((name, MEASURES.get(name, ""), f"{b['successes']}/{b['n_runs']}",
                     _pct(b["fraction_mean"]), acquired, b["runs_with_contact"]))
    parts = [
        "<h3>BM_prox: the proximity map</h3>",
        "<p>Location (Dir, Prox) of the nearest obstacle, 12 × 3 values; action Rot ∈"
        f" {{−1, 0, +1}}. Sensor model: one Gaussian per sensor per location from"
        f" {sm['n_train']} readings at known placements; on {sm['n_test']} fresh placements"
        f" Prox is right {_pct(sm['prox_accuracy'])}"
        f" of the time and Dir {_pct(sm['dir_accuracy_prox_1_2'])} at Prox 1–2 (at Prox 0, 44 cm,"
        f" nothing is in the sensors' range, so Dir cannot be told: overall"
        f" {_pct(sm['accuracy'])}).</p>",
        f"<p><b>Time step.</b> dt = {dt['chosen_dt_s']:g} s, the maximum of the conditional"
        f" mutual information I(L_t+dt; A | L_t) over the random-behaviour log (rule:"
        f" {html.escape(dt['rule'])}). The paper's text gives 100 ms and a figure caption 900 ms;"
        f" at 100 ms the robot hardly moves between steps, so the prediction is nearly a Dirac"
        f" and the map's questions barely depend on the action.</p>",
        f'<figure><img src="figures/{DT_CURVE_PNG}" alt="I(L_t+dt; A | L_t) against dt">'
        "<figcaption>the time step chosen by conditional mutual information</figcaption>"
        "</figure>",
        f"<p>Prediction term: {html.escape(pred['kind'])} per (location, action) from"
        f" {pred['n_pairs']} transitions ({pred['cells_seen']}/{pred['cells']} (location,"
        f" action) cases seen){_jump_note(pred)}. Checks: the counted CPT equals pgmpy's learner to"
        f" {pred['cpt_max_abs_diff_vs_pgmpy_learner']:.1e}; the behaviours' table answers equal"
        f" pgmpy variable elimination on the same DiscreteBayesianNetwork to"
        f" {metrics['bm_prox.pgmpy_max_abs_diff']:.1e} over {chk['n_queries']} queries"
        f" (pgmpy {chk['pgmpy_query_ms']:.2f} ms a query, the table"
        f" {chk['table_answer_us']:.0f} µs).</p>",
        "<p>Behaviours by inversion, the action drawn from P(Rot | p, goal) and held for dt,"
        " measured on the true poses. The paper reports these behaviours qualitatively (no rates"
        " to compare).</p>",
        _location_note(bm.get("location")),
        "<p><b>Ball pushing</b> asks for Dir 0 at Prox 2 as published, and from a ball seen"
        " off the axis also for progress within one dt: nearer to ahead and still near"
        " (|Dir_t+dt| &lt; |Dir_t|, Prox_t+dt ≥ 1), a goal over (L_t, L_t+dt). The published"
        " goal alone is out of one dt's reach from a ball abeam, and the answer came from the"
        " Gaussians' far tails: one learned map said \"drive straight\" (1.00) with the ball"
        " abeam and drove past it. " + _ball_object_note(sm.get("ball")) + "</p>",
        _wall_following_note(bm.get("wall_following")),
        _avoidance_note(bm.get("decision")),
        _table(("behaviour", "measure", "successful runs", "mean fraction",
                "wall reached, then", "runs touching"), rows),
        (f'<figure><img src="figures/{TRAJECTORIES_PNG}" alt="one run of each behaviour">'
         "<figcaption>the first run of each behaviour: the robot centre's path coloured by time"
         " (start: circle), the ball's path in red; the title gives the run's measure"
         "</figcaption></figure>" if bm.get("trajectories") else ""),
        _map_seeds_html(bm.get("map_seeds") or {}, bm["behaviours"]),
    ]
    return "\n".join(parts), metrics


def _ball_object_note(ball: dict | None) -> str:
    if not ball:
        return ("What still fails at 60 s: the ball pushed into the room's wall rolls along it"
                " to beside the robot (≈ 50°), the robot meets the wall and, the wall now the"
                " nearest obstacle dead ahead at Prox 2, holds the goal — the map cannot tell a"
                " ball from a wall.")
    return ("The location holds the object, (Dir, Prox, O) with O ∈ {wall, ball}: a second"
            f" sensor model P(Px | Dir Prox, O = ball) from {ball['n_train']} readings at"
            " placements around the ball (a ball lights fewer sensors than a wall: at Prox 2"
            " ahead 2 above 100 against 6); on fresh placements within range (Prox 1–2)"
            f" P(O | p) takes the ball for the ball {_pct(ball['object_accuracy_ball_prox_1_2'])}"
            f" and a wall for a wall {_pct(ball['object_accuracy_wall_prox_1_2'])} of the time,"
            f" and the ball's Dir is right {_pct(ball['dir_accuracy_prox_1_2'])}. Ball pushing"
            " asks its question about the ball, P(Rot | p, O = ball, goal). Without the object,"
            " a ball pushed into the room's wall rolled along it to beside the robot (≈ 50°) and"
            " the wall, the nearest obstacle dead ahead at Prox 2, held the goal: the robot"
            " pushed the wall (at 60 s with the maps of seeds 0–4, 20, 19, 17, 16 and 20 of 20,"
            " measured before the object was added: params.toml). The runs push in a"
            " 10 × 5 m hall, more floor ahead than a run can push the ball across: in a"
            " 4 × 4 m room every 60-s run pinned the ball at the far wall at 34–40 s, and"
            " what failed then was the robot pinned with the ball beside it, closer than any"
            " placement, where neither sensor model fits and the robot turns left and right"
            " (18, 19, 19, 20, 20 of 20 with the maps of seeds 0–4, measured in that room:"
            " params.toml).")


def _jump_note(pred: dict) -> str:
    if pred.get("jump_dir") is None or pred["kind"] != "gaussian":
        return ""
    return (f"; a transition in which Dir jumps by {pred['jump_dir']} bins or more within dt"
            " (another obstacle became the nearest: a corner, the box) is kept out of the"
            " Gaussian, as its own histogram — a few such jumps made the Gaussians of some learned"
            " maps so broad that wall following lost the wall at corners")


def _map_seeds_html(seeds: dict, behaviours: dict) -> str:
    """Successful runs of every behaviour with the map learned under other seeds."""
    if not seeds:
        return ""
    names = list(behaviours)
    rows = [("this map", *(f"{behaviours[b]['successes']}/{behaviours[b]['n_runs']}"
                            for b in names))]
    rows += [(f"seed {k}", *(f"{r[b]['successes']}/{r[b]['n_runs']}" for b in names))
             for k, r in seeds.items()]
    return ("<p><b>Other learned maps.</b> The whole map (sensor model, random behaviour, dt,"
            " prediction term) learned again under other seeds, every behaviour run again from"
            " the same starts:</p>"
            + _table(("map", *names), rows))


def _location_note(loc: dict | None) -> str:
    if not loc or not (loc["tie_out_of_range"] or loc["filter"]):
        return ""
    parts = []
    if loc["tie_out_of_range"]:
        parts.append("Prox 0 (44 cm) is beyond every sensor's range, so its 12 Dir share one"
                     " sensor Gaussian.")
    if loc["filter"]:
        which = ", ".join(loc.get("filter_behaviours", ())) or "no behaviour"
        parts.append(f"For {html.escape(which)}, P(L_t | p_1..t) is filtered: the last"
                     " posterior carried through the"
                     " prediction term and the action held for dt is the next prior (a uniform"
                     f" {_pct(loc['filter_mix'])} mixed in), checked on pgmpy with it as P(L_t)."
                     " A wall follower that loses its wall keeps where it went and turns back,"
                     " where a reading out of range had \"located\" it from noise.")
    return "<p><b>Location.</b> " + " ".join(parts) + "</p>"


def _avoidance_note(dec: dict | None) -> str:
    if not dec:
        return ""
    parts = []
    if dec.get("avoidance_goal") == "progress":
        parts.append("<b>Obstacle avoidance</b> asks for a safe place (Prox 0; Prox 1 off the"
                     " axis, |Dir| ≥ 2; Prox 2 only behind, |Dir| ≥ 4) or progress away within"
                     " one dt (the obstacle farther, or turned away from: |Dir| up at the same"
                     " Prox), a goal over (L_t, L_t+dt). The goal over L_t+dt alone answered"
                     " 0.33 / 0.34 / 0.33 with a wall dead ahead at Prox 1 (a safe place out of"
                     " one dt's reach) and counted a wall abeam at Prox 2 safe while the robot"
                     " drifted into it.")
    # The wall followers' own rule is in the wall-following note.
    which = [b for b in dec.get("argmax_behaviours") or [] if not b.startswith("wall_")]
    if which:
        parts.append(f"{html.escape(', '.join(which))} takes the most probable action when an"
                     f" obstacle is within range (current Prox ≥ {dec['argmax_min_prox']};"
                     f" answers within {dec.get('argmax_tie', 0.0):g} of the best tie, the held"
                     " action kept among them) and draws it in open space as published:"
                     " drawn near an obstacle, a 0.1 chance of turning into it, or a left then a"
                     " right of a 0.5 / 0.5 answer, were the contacts left.")
    return "<p>" + " ".join(parts) + "</p>" if parts else ""


def _wall_following_note(wf: dict | None) -> str:
    if not wf:
        return ""
    seek = ("They start with a seeking phase: until a wall is first perceived (current Prox ≥ 1)"
            " they ask P(Rot | p, L_t+dt = L_t) — keep the surroundings as they are, i.e. drive"
            " on, a goal over (L_t, L_t+dt), checked on pgmpy like the others — instead of their"
            " own goal. Out of range every Dir reads alike, and the one-step question for"
            " Dir −2 at Prox 1 from a flat Dir posterior made the robot circle on the spot"
            " (half the runs never reached a wall). Once a wall has been seen, a wall lost at a"
            " corner is turned round by the follower's own goal."
            if wf["seek"] else "No seeking phase (wall_seek = false).")
    if wf.get("goal") == "progress":
        seek += (" Their goal is the published cell or progress towards it within one dt (the"
                 " Dir offset to the target and |Prox − 1| no larger, one smaller), a goal over"
                 " (L_t, L_t+dt): the cell alone is out of one dt's reach from most places, and"
                 " the answer came from the Gaussians' tails (the left follower, a wall lost at"
                 " Dir −4 out of range, turned away from it, 0.75).")
    if wf.get("argmax_min_prox") is not None:
        seek += (f" They take the most probable action (from current Prox"
                 f" ≥ {wf['argmax_min_prox']}; ties as for avoidance): drawn, the seeking answer"
                 " (0.76 / 0.12 / 0.12) was a random walk that could miss every wall for 30 s,"
                 " and 0.1–0.25 draws turning off a wall at the edge of range lost it.")
    return (f"<p><b>Wall following</b> starts 0.45–{wf['start_max_m']:g} m from the"
            f" nearest wall, runs of {wf['steps'] / 10:g} s. {seek}</p>")


EXPLAIN = {
    "E": "E0–E2 put the lamp ahead, ahead-right and right: Lum peaks at 4, 3 and 2, one sector"
         " apart, so wall-following wobble moves observations into the neighbour's peak (the"
         " paper's 70 % has the same cause; our 16 sensors are symmetric, the Koala has only two"
         " on its right). Accumulated over the run the wobble averages out.",
    "EF": "F (the robot in the board's shadow) gets no lamp and no mirror image: only the"
          " hall's dark grey walls (10 % reflected, matte) light its sensors, 3–4 counts on the"
          " brightest, below the sensor noise (σ 6), from the lit hall wall on the robot's right"
          " (Lum 1–3), where E1 and E2 see their lamp. A single Lum 0..7 carries a direction"
          " and no brightness, so it cannot tell F's dim glow from E2's lamp: F wins only the"
          " observations that fall outside the E types' peaks, and E2 loses to F the ones of"
          " its own that fall there: the paper's E2 (45 %, confused with F) has the same"
          " cause. The paper's 86 % for F needs brightness to say something: with the dark"
          " value (\"drawn, Lum with a dark value\"; Lum 8 below the darkness level, far above"
          " the hall's light) F is recognised almost always and E2 is not confused with it."
          " Accumulated over the run, F is recognised with the published Lum 0..7 too: its"
          " broad Lum histogram is unlike every E type's peak.",
    "H": "H0's low wall leaves the robot lit (Lum peaks at 2, like E2); H1's tall wall, taller"
         " than the lamp, puts it in deep shadow (the hall's walls, lit above the wall only,"
         " give its sensors under a count: Lum is noise, uniform). A uniform Lum falls in"
         " H0's peak about one observation in eight, and H0's observations just off its peak"
         " go to H1, so single observations miss where the paper's did not (100 % / 100 %);"
         " with the dark value H1 is always dark and H0 never, and both are recognised"
         " (nearly) always; whole runs separate them either way, and so does the evidence"
         " accumulated over the run.",
    "I": "The robot between a spot lamp and the board: the lamp stands across the hall against"
         " its far wall, ahead-right of the stretch followed, aimed at the board ahead of the"
         " robot, so the board's reflection points are nearer the beam's axis than the robot."
         " The reflections are what the paper describes: a mirror image of the lamp for the"
         " white board (specular 0.9), a weaker one for the blue boxes (0.6), a Lambertian glow"
         " for carpet. An isotropic lamp is always brighter than its image (farther, and dimmed"
         " by the surface): the paper's white board perceived as the strongest source needs a"
         " beam that favours the board. The lamp has the E lamps' power concentrated in its"
         " beam (on-axis 7.98, not a free brightness). The previous placement (the lamp 3.8 m"
         " away, ahead, aimed at the board's far end, a third of that power) had two faults, found"
         " from the Lum histograms: the light reaching the robot was at the sensors' noise"
         " (brightest reading 4–58 against noise σ 6 where make-all runs drive; carpet's below"
         " the dark level 99 % of the time), and the lamp (22° right) and its image (31° left)"
         " were both in front, where the ±10° sensors see both and read Lum 4: white and blue"
         " gave the same Lum (their image is in the same place, and it won at every pose for"
         " both), carpet's noise made it recognisable by darkness. Now, along a make-all run's"
         " stretch (x 3.0–4.6), the lamp is 29–46° to the right (Lum 3) and its image 37–54°"
         " to the left (Lum 5), the brightest reading 30–450 against noise σ 6, and"
         " (noise-free) the white board's image is the main source at every pose (Lum 5, or"
         " 4), blue's at 81 % beside the lamp"
         " (Lum 3, 4 and 5: a second light), carpet's never (Lum 3–4). I1 lies between I0 and"
         " I2 by construction, as in the paper. Farther along the board the lamp and the"
         " image separate (the table along the board below): full-size runs, which go farther,"
         " confuse I0 and I2 less than make-all's. The"
         " placement was chosen by those descriptions (which source is strongest, from the"
         " light model) and checked on tuning seeds, not on the test placements.",
    "I02": "Not a published experiment: I0 and I2 alone, the published situation (its I1, a"
           " flat single Gaussian, never won), on the same observations as group I — what"
           " recognising I1 costs them per step (below).",
}


def _confusion_table(types: Sequence[str], m: Sequence[Sequence[int]]) -> str:
    rows = []
    for t, row in zip(types, m, strict=True):
        total = max(sum(row), 1)
        rows.append((t, *[f"{100 * v / total:.0f} %" for v in row]))
    return _table(("truth \\ recognised", *types), rows)


def _recognition_html(rec: dict) -> tuple[str, dict]:
    metrics: dict[str, float] = {}
    p = rec["params"]
    parts = ["<h3>Environment recognition (BM_prox drives, BM_light observes)</h3>",
             f"<p>BM_prox follows the board on its left (FWLeft) in each environment type;"
             f" Lum is observed every {p['lum_every'] / 10:g} s ({p['observations_per_run']}"
             f" observations a run, {p['train_runs']} training"
             + (f", {p['tune_runs']} tuning" if "tune_runs" in p else "")
             + f" and {p['test_runs']} test runs per type, each set from its own seed). Rates"
             " per observation: the type drawn from P(Env | Lum, FWLeft) (the published rule),"
             " its argmax, and per run from all its observations. <b>Accumulated</b>: the"
             " published recogniser observes Lum over the behaviour; at each observation k the"
             " type is drawn from P(Env | Lum_1..k, FWLeft) ∝ Π_j P(Lum_j | FWLeft, Env)^(1/τ),"
             " a product of the per-observation likelihoods tempered by τ (successive"
             " observations of one run repeat each other: the placement and where the light is"
             " along the board carry over), τ chosen on the tuning runs by the mean log"
             " probability of the true type (never on the test runs).</p>"]
    if "recording" in rec:
        r = rec["recording"]
        parts.append(f"<p>A rerun recording of one test run in {html.escape(r['environment'])}"
                     f" (group {html.escape(r['group'])}): the Koala's IR ring, the location"
                     " belief P(Dir, Prox), the action distribution, the behaviour and the"
                     " recognised Env with P(Env | Lum so far) over time — written by stage"
                     " record from this stage's trace (reports/recordings/bayes_recognition_"
                     f"{html.escape(r['environment'])}.rrd, on the recordings page).</p>")
    for group, res in rec["groups"].items():
        types = res["types"]
        published = rec["published"].get(group, {})
        rows = []
        dark = res.get("dark")
        g, h = res["gaussian"], res["histogram"]
        acc = g.get("accumulated")
        dark_acc = dark.get("accumulated") if dark else None
        for i, t in enumerate(types):
            rows.append((t, _pct(published[t]) if t in published else "–",
                         _pct(g["drawn"]["rates"][i]), _pct(g["argmax"]["rates"][i]),
                         _pct(h["argmax"]["rates"][i]), _pct(g["per_run"]["rates"][i]),
                         _pct(acc["drawn"]["rates"][i]) if acc else "–",
                         _pct(acc["argmax"]["rates"][i]) if acc else "–",
                         _pct(dark["drawn"]["rates"][i]) if dark else "–",
                         _pct(dark_acc["drawn"]["rates"][i]) if dark_acc else "–"))
            metrics[f"recognition.{group}.{t}.drawn"] = g["drawn"]["rates"][i]
            metrics[f"recognition.{group}.{t}.argmax"] = g["argmax"]["rates"][i]
            if acc:
                metrics[f"recognition.{group}.{t}.accumulated_drawn"] = acc["drawn"]["rates"][i]
            if dark:
                metrics[f"recognition.{group}.{t}.dark_drawn"] = dark["drawn"]["rates"][i]
            if dark_acc:
                metrics[f"recognition.{group}.{t}.dark_accumulated_drawn"] = (
                    dark_acc["drawn"]["rates"][i])
        taus = (f" (τ = {acc['tau']:g}" + (f"; dark value τ = {dark_acc['tau']:g}"
                                           if dark_acc else "") + ")") if acc else ""
        parts += [f"<h4>Group {html.escape(group)}: {', '.join(types)}</h4>",
                  _table(("type", "published", "drawn (Gaussian)", "argmax (Gaussian)",
                          "argmax (histogram)", "per run (Gaussian)",
                          "accumulated, drawn (Gaussian)", "accumulated, argmax (Gaussian)",
                          "drawn, Lum with a dark value",
                          "accumulated, drawn, dark value"), rows),
                  "<p>Confusion (Gaussian term, drawn per observation: the published rule):</p>",
                  _confusion_table(types, g["drawn"]["confusion"])]
        if acc:
            parts += [f"<p>Confusion (Gaussian term, accumulated over the run, drawn){taus}:</p>",
                      _confusion_table(types, acc["drawn"]["confusion"])]
        if dark and group in ("EF", "H"):
            parts += ["<p>Confusion with the dark value (histogram term, drawn):</p>",
                      _confusion_table(types, dark["drawn"]["confusion"])]
        parts.append(f"<p>{html.escape(EXPLAIN.get(group, ''))}</p>")
        if group == "I" and "light_sources" in rec:
            parts.append(_light_sources_html(rec["light_sources"]))
    if "steadiness" in rec:
        parts.append(_steadiness_html(rec["steadiness"], p))
    from pipeline.viz.bayesmap_gaps import gaps_html

    gaps, gap_metrics = gaps_html(rec)
    if gaps:
        parts.append(gaps)
        metrics |= gap_metrics
    if "dark_fraction" in rec:
        level = p.get("dark_level", "–")
        parts.append("<p><b>Lum with a dark value.</b> Lum 8 when no light sensor reads above"
                     f" {_fmt(level)} (noise alone stays below about 20): observations that dark —"
                     + ", ".join(f"{html.escape(e)} {_pct(v)}"
                                 for e, v in rec["dark_fraction"].items())
                     + ". In a board's shadow only the hall's dark grey walls light the"
                     " sensors, below the sensor noise, and the published Lum (the brightest of"
                     " 16 noisy near-zeros) is a broad bump (F) or a uniform draw (H1) over the"
                     " eight directions: F and H1 can then win only the observations that"
                     " fall outside the other types' peaks. The paper's 86 % (F) and 100 % (H1)"
                     " say its darkness was recognisable — a real sensor ring reads a fixed"
                     " pattern in the dark (each sensor its own dark level), which makes the"
                     " argmax repeatable; the dark value states that explicitly.</p>")
    return "\n".join(parts), metrics


def _follower_loop(p: dict, behaviour: str = "wall_left") -> str:
    """How the recognition runs' follower decided, from the settings the stage wrote."""
    dec = p.get("decision") or {}
    goal = "the progress goal" if p.get("wall_goal") == "progress" else "the cells goal"
    where = ("the location filtered" if behaviour in dec.get("filter_behaviours", [])
             else "the location unfiltered")
    act = ("the most probable action" if behaviour in dec.get("argmax_min_prox", {})
           else "the action drawn")
    placed = ", placed beside the board" if p.get("placed_start") else ""
    return f"{goal}, {where}, {act}{placed}"


def _steadiness_html(steady: dict, p: dict) -> str:
    """How steadily BM_prox followed the board in the test runs (the published errors came
    from orientation fluctuations while wall following)."""
    rows = [(e, _pct(v["in_band_fraction"]), f"{v['heading_std_deg']:.1f}°",
             f"{v['heading_abs_mean_deg']:.1f}°", f"{v['distance_mean_m']:.3f} m",
             _pct(v["turning_fraction"])) for e, v in steady.items()]
    loop = (("the exported map's controller" if p.get("prox_loop") == "model" else
             "the published loop") + f" ({_follower_loop(p)})")
    return (f"<p><b>How steady the follower is</b> (test runs; BM_prox drives with {loop}):"
            " the share of steps with the board on the left within the band, the heading's"
            " spread and mean deviation from the board's direction, the mean distance, the"
            " share of steps turning.</p>"
            + _table(("type", "in band", "heading s.d.", "|heading|", "distance",
                      "turning"), rows))


def _light_sources_html(sources: dict) -> str:
    """What the light sensors see in I0–I2: the check that the surfaces differ."""
    rows = [(e, _pct(v["direct"]), _pct(v["mirror"]), _pct(v["diffuse"]),
             _pct(v["mirror_wins"]), " ".join(str(c) for c in v["lum_counts"]))
            for e, v in sources.items()]
    return ("<p>What the light sensors see (noise-free, 11 poses along the board from the"
            " start): the brightest sensor's light split by source, and how often the mirror"
            " image outshines the lamp on it. The surfaces differ as the issue describes them"
            " — white the mirror image, blue a weaker image beside the lamp, carpet the lamp"
            " alone; the lamp is on the robot's right and its image on the left, so Lum shows"
            " which source is the strongest.</p>"
            + _table(("type", "lamp directly", "mirror image", "diffuse walls",
                      "poses where the image outshines the lamp", "Lum 0..7 (poses)"), rows))


def _light_html(light: dict) -> tuple[str, dict]:
    p, learn = light["params"], light["learning"]
    ph, pp = light["behaviours"]["phototaxis"], light["behaviours"]["photophobia"]
    metrics = {"bm_light.phototaxis.reached_rate": ph["reached"] / ph["n_runs"],
               "bm_light.photophobia.light_behind_fraction": pp["light_behind_fraction_mean"]}
    if pp.get("light_behind_fraction_active") is not None:
        metrics["bm_light.photophobia.light_behind_fraction_active"] = (
            pp["light_behind_fraction_active"])

    def active(b: dict) -> str:
        f = b.get("light_behind_fraction_active")
        return "–" if f is None else _pct(f)

    def driven(b: dict) -> str:
        f = b.get("light_behaviour_fraction_mean")
        return "–" if f is None else _pct(f)

    rows = [("phototaxis (goal Lum 4, light ahead)",
             f"lamp within {p['reach_m']:g} m: {ph['reached']}/{ph['n_runs']}",
             f"{ph['distance_gain_m_mean']:+.2f} m", driven(ph), active(ph),
             _pct(ph["light_behind_fraction_mean"]), ph["runs_with_contact"]),
            ("photophobia (goal Lum 0, light behind)", "–",
             f"{pp['distance_gain_m_mean']:+.2f} m", driven(pp), active(pp),
             _pct(pp["light_behind_fraction_mean"]), pp["runs_with_contact"])]
    lo, hi = p.get("start_distance_m", [1.5, None])
    band = f"{lo:g}–{hi:g} m" if hi is not None else f"≥ {lo:g} m"
    parts = ["<h3>BM_light: the light map</h3>",
             f"<p>Lum = the sector (8 × 45°, 4 ahead, 0 behind) of the brightest of the 16 light"
             f" sensors. Prediction term P(Lum_t+dt | Lum_t Rot), dt = {p['light_dt']:g} s, a"
             f" Gaussian over the change of Lum, learned from {learn['samples']} transitions while"
             " BM_prox's obstacle avoidance drove. The light behaviours answer only while"
             " BM_prox sees nothing near (Prox 0); otherwise obstacle avoidance drives."
             f" {p['runs']} runs of {p['steps'] / 10:g} s from random starts {band} from the"
             " lamp (a start the lamp can be reached from in time), the same starts for both"
             " behaviours and for every learned BM_prox: they are drawn from a stream of their"
             " own, not from the one the model's action draws use (before, any change to BM_prox"
             " moved the starts, and with them photophobia's number). The paper gives no rates"
             " for these behaviours.</p>",
             "<p>Photophobia's headline is the time with the light behind (bearing beyond"
             " ±135°; chance 25 %) <em>while photophobia drives</em>: the behaviour is defined"
             " only when nothing is near, and a robot that has fled to the far wall spends the"
             " rest of the run in obstacle avoidance, which turns it regardless of the light."
             " The whole-run fraction beside it is what the combined system does; it depends on"
             " how soon the room's walls are reached.</p>",
             _table(("behaviour", "reached", "mean change of distance to the lamp",
                     "time the light behaviour drives", "light behind while it drives",
                     "light behind (whole run)", "runs touching"), rows)]
    return "\n".join(parts), metrics


PUBLISHED_ARENA = {  # Diard et al. 2010, Tables 1-2 (dt = 900 ms): rows E0, E1, E2, J
    "FWLeft": [[71, 2, 0, 7], [10, 309, 12, 5], [0, 21, 193, 4], [0, 4, 12, 149]],
    "FWRight": [[93, 8, 0, 4], [0, 263, 5, 6], [0, 1, 196, 15], [12, 3, 10, 183]],
}


def _arena_html(arena: dict) -> tuple[str, dict]:
    types, behs = arena["types"], arena["behaviours"]
    counts = arena["transition_counts"]
    g = arena["goal_reaching"]
    metrics = {"bm_arena.goal_success_rate": g["success_rate"],
               "bm_arena.switches_per_minute": g["switches_per_minute"]}
    if g["median_time_s"] is not None:
        metrics["bm_arena.goal_median_time_s"] = g["median_time_s"]
    parts = ["<h3>BM_arena: the large-scale map</h3>",
             f"<p>Env ∈ {{{', '.join(types)}}} recognised from Lum (forgetting posterior), Beh ∈"
             f" {{FWLeft, FWRight}}, dt = {arena['params']['dt']:g} s. "
             + ("The recogniser is P(Lum | Beh, Env), one table per behaviour, learned with the"
                " board on the robot's left and, heading the other way, on its right: a type is"
                " a place (a board and where the lamp is), and the same place passed the other"
                " way looks different (the lamp ahead under FWLeft is behind under FWRight)."
                if arena["params"].get("per_behaviour") else
                "Under FWRight the view is mirrored before recognition, so a type is the"
                " light's place relative to the wall followed.")
             + " Transition counts, ours beside the paper's (rows Env_t, columns"
             " Env_t+dt):</p>"]
    for b, beh in enumerate(behs):
        rows = [(t, *[f"{counts[i][b][j]} | {PUBLISHED_ARENA[beh][i][j]}"
                      for j in range(len(types))]) for i, t in enumerate(types)]
        parts += [f"<p>{beh} (ours | published)</p>", _table(("Env_t", *types), rows)]
    pol = arena["policy"]
    rows = [(t, *[f"{pol[i][j][0]:.2f} / {pol[i][j][1]:.2f}" for j in range(len(types))])
            for i, t in enumerate(types)]
    parts += ["<p>Behaviour chosen, P(FWLeft) / P(FWRight | Env_t, Env_t+dt = goal) (rows"
              " Env_t, columns goal):</p>", _table(("Env_t \\ goal", *types), rows),
              f"<p>Goal reaching from {g['n_runs']} random starts near a wall"
              + (", the behaviour asked with the type uncertain, P(Beh | Lum so far, goal) ∝"
                 " Σ P(Env_t | Lum) P(goal | Env_t Beh)"
                 if arena["params"].get("decide_on") == "posterior" else "")
              + f" (goal types in"
              f" turn, the goal recognised {arena['params'].get('confirm', 3)} decisions in a"
              f" row): {g['successes']}/{g['n_runs']} reached, median"
              f" {_fmt(g['median_time_s']) if g['median_time_s'] is not None else '–'} s;"
              f" {g['switches_per_minute']:.2f} behaviour switches a minute, the behaviour"
              f" {html.escape(SWITCH_RULE_NAMES.get(g.get('rule', 'hysteresis'), ''))}. "
              + _arena_types_note(arena) + "</p>"]
    if "transition_counts_prev" in arena:
        parts.append(_previous_type_html(arena))
    if len(arena.get("switch_rules", {})) > 1:
        parts.append(_switch_rules_html(arena))
    return "\n".join(parts), metrics


def _previous_type_html(arena: dict) -> str:
    """The learned P(Env_t+dt | Env_t Env_prev Beh) as counts, the rows met in the log."""
    types, behs = arena["types"], arena["behaviours"]
    c = arena["transition_counts_prev"]
    rows = []
    for e, t in enumerate(types):
        for p, tp in enumerate(types):
            cells = [c[e][p][b] for b in range(len(behs))]
            if any(sum(x) for x in cells):
                rows.append((t, tp, *[" ".join(str(v) for v in x) for x in cells]))
    return ("<p>The location (Env_t, Env_prev), Env_prev the last recognised type before the"
            " current one (unconfirmed): counts of Env_t+dt (in the order"
            f" {', '.join(types)}) from the same random-behaviour log, the pairs met; a pair"
            " rarely met falls back on the first-order row (Dirichlet prior of"
            f" {arena['params'].get('prev_prior', 2.0):g} pseudo-counts).</p>"
            + _table(("Env_t", "Env_prev", *[f"{b}: Env_t+dt counts" for b in behs]), rows))


SWITCH_RULE_NAMES = {
    "hysteresis": "asked every decision, the other behaviour when it beats the current one by"
                  " the hysteresis margin",
    "type_change": "committed until the recognised type changes (the new type held for the"
                   " goal's confirmation count), then asked again with the hysteresis margin",
    "dwell": "a started behaviour held for the expected residence time in its type (from the"
             " learned transitions), then asked every decision with the hysteresis margin",
    "first_passage": "committed until the recognised type changes (held for the goal's"
                     " confirmation count), then asked which behaviour, held, reaches the goal"
                     " type sooner (expected first-passage time from the learned transitions),"
                     " the other one only when faster by the margin (passage_margin)",
    "previous_type": "the first-passage question on the location (Env_t, Env_prev), the"
                     " previous recognised type part of the place (P(Env_t+dt | Env_t Env_prev"
                     " Beh) from the same log), asked when first_passage asks and at once when"
                     " the goal is left unconfirmed (the goal passed)",
    "turn_back": "first_passage, and when the goal is left unconfirmed and the goal type lasts"
                 " less than the confirmation under the current behaviour by the learned"
                 " transitions (passed, not a flicker), the other behaviour at once, held to"
                 " the end of the run (turning back once)",
    "held_left": "FWLeft from the start, never asked (no map)",
    "held_right": "FWRight from the start, never asked (no map)",
}


def _switch_rules_html(arena: dict) -> str:
    """The switching rules side by side on the same starts and goals."""
    rows = []
    for rule, g in arena["switch_rules"].items():
        rows.append((rule + (" (used)" if rule == arena["params"].get("switch_rule") else ""),
                     SWITCH_RULE_NAMES.get(rule, ""),
                     f"{g['successes']}/{g['n_runs']}",
                     _fmt(g["median_time_s"]) if g["median_time_s"] is not None else "–",
                     f"{g['switches_per_minute']:.2f}",
                     (f"{g['switches_goal_next']} / {g['switches_after_goal']} of"
                      f" {g['switches']}" if "switches_goal_next" in g else "–")))
    res = arena.get("residence_s")
    note = ""
    if res is not None:
        note = (" Expected residence times from the learned transitions, dt / (1 − P(stay)):"
                + ", ".join(f" {html.escape(t)} {res[i][0]:.1f} / {res[i][1]:.1f} s"
                            for i, t in enumerate(arena["types"]))
                + " (FWLeft / FWRight): the recognised type changes every few seconds, so a"
                " rule that asks at every decision (every"
                f" {arena['params']['dt']:g} s) answers the recogniser's wobble.")
    return ("<p>Switching between behaviours, the same starts, goals and first behaviour"
            " under each rule (the first answer, at t = 0 before the robot moves, is not"
            " counted as a switch). P(Beh | Env_t, goal) is a function of Env_t: while the"
            " type is unchanged the question has the same answer, and a new answer is the"
            " recogniser's noise — the published system, asking every 900 ms, dithered."
            " Asked only when a new type has been recognised for the goal's confirmation count"
            " (type_change), the one-step question still switches about three times a minute,"
            " and not on the recogniser's flicker, which the confirmation filters: nearly all"
            " of its switches are answers with the goal a next type under the other behaviour"
            " (last column), most of them after the robot had passed the goal without"
            " confirming it (E1 lasts about a second, the confirmation three decisions) — the"
            " robot turns back and forth over the goal — the others at a type that recurs"
            " elsewhere on the loop (the chain over types alone cannot tell the two places"
            " apart). The first-passage question (which behaviour, held, reaches the goal type"
            " sooner by the learned transitions) keeps the way round once chosen; the goals it"
            " misses are the E1 goals it passes."
            + note + _held_note(arena) + "</p>"
            + _table(("rule", "what", "goal reached", "median time (s)",
                      "switches a minute",
                      "switches: the goal a next type / after the goal was passed"), rows))


def _held_note(arena: dict) -> str:
    g = arena["switch_rules"].get("held_left", {})
    if "either_held" not in g:
        return ""
    return (f" FWLeft or FWRight held from the start (no map) reaches the goal in"
            f" {g['either_held']} of the {g['n_runs']} runs: a rule that chose once, at t = 0,"
            " and always chose right could reach no more; more needs turning back.")


def _arena_types_note(arena: dict) -> str:
    if not arena["params"].get("per_behaviour"):
        return ("In our arena both behaviours meet the types in the same cyclic order"
                " (E0 → E1 → E2 → J), so the learned policy is close to even and goals are"
                " reached by going round.")
    pol = arena["policy"]
    n = len(arena["types"])
    decided = sum(max(pol[i][j]) >= 0.75 for i in range(n) for j in range(n) if i != j)
    return (f"{decided} of the {n * (n - 1)} (current, goal) pairs with a different goal choose"
            " one behaviour with probability ≥ 0.75: the robot goes round one way or the other"
            " by where it wants to be, as in the paper's tables. (With the old mirrored view,"
            " a type is the lamp's place relative to the wall followed, both behaviours meet"
            " the types in the same cyclic order and the choices stay close to even.)")


def bayesmap_fragment(result: dict, recognition: dict | None = None,
                      light: dict | None = None, arena: dict | None = None
                      ) -> tuple[str, dict[str, float]]:
    """(HTML fragment, {metric name: value}) of the ``bayes_maps`` artifact and, when given,
    the ``bayes_recognition``, ``bayes_light`` and ``bayes_arena`` ones."""
    html_bm, metrics = _bm_prox_html(result["bm_prox"])
    if light is not None:
        html_light, light_metrics = _light_html(light)
        html_bm += "\n" + html_light
        metrics |= light_metrics
    if recognition is not None:
        html_rec, rec_metrics = _recognition_html(recognition)
        html_bm += "\n" + html_rec
        metrics |= rec_metrics
    if arena is not None:
        html_arena, arena_metrics = _arena_html(arena)
        html_bm += "\n" + html_arena
        metrics |= arena_metrics
    return f'<section id="bayes-maps"><h2>Bayesian maps</h2>\n{html_bm}\n</section>', metrics
