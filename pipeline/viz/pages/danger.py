"""Danger-state page: classifiers of the five states on real laser logs, blocked folds."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pipeline.viz.pages.base import FamilyPage
from pipeline.viz.report import figure, note, pct, table

INPUTS = ("danger_validation", "danger_summary")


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
    return out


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
        + note(f"early_warning predicts the state {validation['horizon_s']} s ahead from the "
               "current and recent scans and their trend (range rate, time to contact and "
               "the extrapolated distance per part, the current state, the commands); its "
               "models learn the change from the current state. early_warning_escalated "
               "raises those forecasts to the kinematic forecast (each part's nearest "
               "reading extrapolated at its closing rate, the labeller's thresholds) where "
               "that says dangerous or worse. persistence (the state stays as it is) is the "
               "reference every forecast has to beat, state by state; the per-class "
               "precision is under the details."))
    return FamilyPage(
        intro=note("Five states per scan from the front 180° of the laser (inner 45° and outer "
                   "45° per side; thresholds in params.toml), after a published design for a "
                   "wayfinding robot (360° LDS), on the bundled real logs (CARMEN, leg_tracker)."),
        headline=headline,
        details={"Per-class precision": _recall_table(validation, names, "precision"),
                 "Label frequencies (scans per state and log)":
                 table(["log", "scans", *names], freq_rows),
                 "Confusion matrices": "".join(confusion)},
        figures=files, metrics=headline_numbers(validation))
