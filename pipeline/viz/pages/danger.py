"""Danger-state page: classifiers of the five states on real laser logs, blocked folds."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pipeline.viz.pages.base import FamilyPage
from pipeline.viz.report import figure, note, pct, table

INPUTS = ("danger_validation", "danger_summary")
#: The forecasts of the state ahead, with the reference each is judged against.
FORECASTS = {"early_warning": "persistence", "early_warning_escalated": "persistence",
             "early_warning_ordinal": "persistence",
             "early_warning_ordinal_worst": "persistence_worst",
             "early_warning_ordinal_floor": "persistence",
             "early_warning_ordinal_worst_floor": "persistence_worst"}


def headline_numbers(validation: Mapping[str, Any]) -> dict:
    """``<variant>/<model>/accuracy``, ``.../min_recall_present`` and ``.../recall/<state>``
    (None where a state never occurs in the logs: no recall to measure)."""
    out: dict[str, float | None] = {}
    for variant, models in validation["variants"].items():
        for model, r in models.items():
            out[f"{variant}/{model}/accuracy"] = r.get("accuracy")
            out[f"{variant}/{model}/min_recall_present"] = r.get("min_recall_present")
            for state, value in r.get("per_class_recall", {}).items():
                out[f"{variant}/{model}/recall/{state}"] = value
            if variant in FORECASTS or variant.startswith("persistence"):
                for state, value in r.get("per_class_precision", {}).items():
                    out[f"{variant}/{model}/precision/{state}"] = value
    return out


def _forecast_table(validation: Mapping[str, Any], names: list[str]) -> str:
    """Each forecast beside its reference: recall and precision per state, green where the
    recall is above the reference's, red where below."""
    variants = validation["variants"]
    header = ["forecast", "label", "model", "n"]
    for n in names:
        header += [f"recall {n.replace('_', ' ')}", f"precision {n.replace('_', ' ')}"]
    rows, css = [], []
    for variant, reference in FORECASTS.items():
        if variant not in variants or reference not in variants:
            continue
        ref_model, ref = next(iter(variants[reference].items()))
        label = "worst state up to the horizon" if variant.endswith("_worst") else \
            "state at the horizon"
        entries = [(variant, m, r, False) for m, r in variants[variant].items()]
        for shown, model, r, is_reference in [*entries, (reference, ref_model, ref, True)]:
            row = [shown, label, validation["labels"].get(model, model), r["n_test"]]
            marks = ["", "", "", ""]
            for n in names:
                recall, base = r["per_class_recall"].get(n), ref["per_class_recall"].get(n)
                row += [pct(recall), pct(r["per_class_precision"].get(n))]
                mark = ""
                if not is_reference and recall is not None and base is not None:
                    mark = "good" if recall > base else ("bad" if recall < base else "")
                marks += [mark, ""]
            rows.append(row)
            css.append(marks)
    return table(header, rows, left=3, classes=css)


def _per_log_table(validation: Mapping[str, Any], names: list[str]) -> str:
    rows = []
    for variant in (*FORECASTS, "persistence", "persistence_worst"):
        for model, r in validation["variants"].get(variant, {}).items():
            for log, one in r.get("per_log", {}).items():
                rows.append([variant, validation["labels"].get(model, model), log,
                             one["n_test"], *[f"{pct(one['per_class_recall'].get(n))} / "
                                              f"{pct(one['per_class_precision'].get(n))}"
                                              for n in names]])
    return table(["forecast", "model", "log", "n",
                  *[f"{n.replace('_', ' ')}: recall / precision" for n in names]], rows, left=3)


def _rule_table(validation: Mapping[str, Any]) -> str:
    rows = []
    for variant in FORECASTS:
        for r in validation["variants"].get(variant, {}).values():
            for k, fold in enumerate(r.get("folds", [])):
                inner = fold["inner"]
                floor = inner.get("floor_margin")
                rows.append([variant, k, ", ".join(f"{t:g}" for t in fold["thresholds"]),
                             ", ".join(f"{t:g}" for t in fold.get("stay", fold["thresholds"])),
                             f"{inner['worst_margin']:+.3f}",
                             "" if floor is None else f"{floor:+.3f}"])
    return table(["forecast", "outer fold", "thresholds (avoidance needed, dangerous)",
                  "stay thresholds (rows at the level now)", "worst margin on its inner folds",
                  "worst recall − persistence's on its inner folds"], rows, left=1)


def _bound_table(validation: Mapping[str, Any], names: list[str]) -> str:
    """Per ordinal forecast, the rule of the same grid chosen on its test rows' own labels: an
    upper bound on any honest choice of thresholds (not a forecast)."""
    rows = []
    for variant in FORECASTS:
        for r in validation["variants"].get(variant, {}).values():
            bound = r.get("rule_bound")
            if bound is None:
                continue
            rows.append([variant, ", ".join(f"{t:g}" for t in bound["thresholds"]),
                         ", ".join(f"{t:g}" for t in bound["stay"]),
                         *[pct(bound["recall"].get(n)) for n in names],
                         f"{bound['floor_margin']:+.3f}", f"{bound['goal_margin']:+.3f}"])
    if not rows:
        return ""
    return (note("Not forecasts: per ordinal forecast, the rule of the same threshold grid "
                 "chosen on the out-of-fold probabilities of the test rows with their own "
                 "labels (same objective). No rule chosen honestly on inner folds can do "
                 "better, so a target this misses is out of reach of the rule family with "
                 "these probabilities (issue 11a).")
            + table(["forecast", "thresholds", "stay thresholds",
                     *[f"recall {n.replace('_', ' ')}" for n in names],
                     "worst recall − persistence's", "worst recall − goal"], rows, left=1))


def _terminal_note(validation: Mapping[str, Any], horizon: float) -> str:
    info = validation.get("terminal_ahead")
    if not info:
        return ""
    logs = "; ".join(f"{log}: {x['n_terminal_scans']} terminal scans in {x['duration_s']:.2f} s "
                     f"of log, {x['n_forecast_rows']} rows with a scan {horizon:g} s ahead"
                     for log, x in info["logs"].items()) or "no log has terminal scans"
    return note(f"'terminal' {horizon:g} s ahead: {info['n_targets']} forecast rows have it "
                f"as the state at the horizon ({info['n_targets_worst']} as the worst state up "
                f"to it), so its recall cannot be measured on these logs ({logs}).")


def _recall_table(validation: Mapping[str, Any], names: list[str], kind: str) -> str:
    """Per-class ``kind`` ("recall" or "precision") of every variant and model; the headline
    columns (smallest recall over the states present, accuracy) first."""
    rows, css = [], []
    for variant, models in validation["variants"].items():
        for model, r in models.items():
            rows.append([variant, validation["labels"].get(model, model),
                         pct(r["min_recall_present"]), pct(r["accuracy"]), r["n_test"],
                         *[pct(r[f"per_class_{kind}"].get(n)) for n in names]])
            ok = r["min_recall_present"] is not None and r["min_recall_present"] >= 0.95
            css.append(["", "", "good" if ok else "bad", *[""] * (2 + len(names))])
    return table(["variant", "model", "min recall (present states)", "accuracy", "n",
                  *[f"{kind} {n.replace('_', ' ')}" for n in names]],
                 rows, left=2, classes=css)


def build(inputs: Mapping[str, Any]) -> FamilyPage:
    from pipeline.viz import figures  # matplotlib: only when the page is built

    validation, summary = inputs["danger_validation"], inputs["danger_summary"]
    names = list(summary["state_names"])
    freq_rows = [[log, info["n_scans"], *[info["state"][n]["count"] for n in names]]
                 for log, info in summary["logs"].items()]
    freq_rows.append(["all logs", sum(r[1] for r in freq_rows),
                      *[summary["all"][n]["count"] for n in names]])
    files: dict[str, bytes] = {}
    confusion = []
    for variant, models in validation["variants"].items():
        name = f"danger_confusion_{variant}.png"
        files[name] = figures.confusion_grid(
            {m: r["confusion_matrix"] for m, r in models.items()}, names,
            validation["labels"], f"danger states, {variant} (counts; colour = row share)")
        confusion.append(figure(f"figures/{name}", name))
    headline = (
        note("Rare states make accuracy meaningless — a model that always says 'safe' scores "
             "high and never warns — so the headline is the smallest per-class recall over the "
             f"states present, on blocked folds in time within every log ({validation['n_folds']}"
             f" folds, {validation['gap_scans']} scans left out of training either side of a "
             "test block). Green: ≥ 95 %.")
        + _recall_table(validation, names, "recall")
        + note("stacked: a class-balanced logistic regression on the side models' "
               "probabilities, trained on their out-of-fold answers from inner folds blocked "
               "per log like the outer ones. (Contiguous blocks of the whole table held the "
               "one short log with every terminal scan out at once: the inner side models "
               "never saw terminal, its rows looked safe to the meta-model, and balancing "
               "then called ~4,900 safe scans terminal, with terminal recall 0 on the "
               "Bayesian networks.) Its cost: a linear meta-model with balanced classes "
               "turns some 'both sides avoidance needed' scans into 'dangerous' in one fold "
               "(stacked decision trees; the precision table shows it).")
        + note(f"early_warning predicts the state {validation['horizon_s']} s ahead from the "
               "current and recent scans and their trend (range rate, time to contact and "
               "the extrapolated distance per part, the current state, the commands); its "
               "models learn the change from the current state. early_warning_escalated "
               "raises those forecasts to the kinematic forecast (each part's nearest "
               "reading extrapolated at its closing rate, the labeller's thresholds) where "
               "that says dangerous or worse. persistence (the state stays as it is) is the "
               "reference every forecast has to beat, state by state; the per-class "
               "precision is under the details.")
        + note("early_warning_ordinal (issue 11): per level, P(state ahead ≥ avoidance "
               "needed / dangerous) by gradient-boosted trees on the trend, robust range "
               "rates, the ego-motion forecast (the current scan moved by the robot's own "
               "speed and turn rate) and each level's boundary distance (the log of the "
               "smallest part distance over that part's threshold, ≤ 0 exactly at the level: "
               "now, 0.2 and 0.5 s back, its slopes, its recent minimum, and of the moved "
               "scan); it warns at the highest level whose probability reaches "
               "its threshold, and a state dangerous or worse now persists. The thresholds "
               "are chosen per fold on inner blocked folds of the training set only (the "
               "worst margin over: recall minus persistence's per state, recall minus the "
               "goal per level), trading precision for recall. Forecast folds leave "
               f"{validation.get('forecast_gap_s', '?')} s out of training either side of a "
               "test block (history + horizon). The target is judged on the state at the "
               "horizon (the label of every row above); the horizon-aware label, the worst "
               "state of the scans up to the horizon, is reported beside it with its own "
               "persistence. Avoidance needed has a second, 'stay' threshold for rows in it "
               "now, so the state changes only where the model is confident of a change "
               "(persistence in between). The _floor forecasts are the same fits with the "
               "rule chosen for no state below persistence on the inner folds first, the "
               "goals second. 'Not in view' can only be tied: the rule never forecasts a "
               "change into it (a scan with no return in the front 180°, whose few "
               "transitions the ego-motion forecast does not foresee either). "
               "Green/red: recall above/below the reference's.")
        + _forecast_table(validation, names)
        + _terminal_note(validation, validation["horizon_s"]))
    return FamilyPage(
        intro=note("Five states per scan from the front 180° of the laser (inner 45° and outer "
                   "45° per side; thresholds in params.toml), after a published design for a "
                   "wayfinding robot (360° LDS), on the bundled real logs (CARMEN, leg_tracker)."),
        headline=headline,
        details={"Per-class precision": _recall_table(validation, names, "precision"),
                 "Early warning per log (each real log on its own)":
                 _per_log_table(validation, names),
                 "Early warning: the decision rule chosen per fold": _rule_table(validation),
                 "Early warning: the best rule in hindsight (an upper bound, not a forecast)":
                 _bound_table(validation, names),
                 "Label frequencies (scans per state and log)":
                 table(["log", "scans", *names], freq_rows),
                 "Confusion matrices": "".join(confusion)},
        figures=files, metrics=headline_numbers(validation))
