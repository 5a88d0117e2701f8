"""UCI wall following page: validation of the Bayesian networks and k-NN, the study's tables."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pipeline.io.artifacts import read_json
from pipeline.io.uci import ACTIONS
from pipeline.viz.pages.base import FamilyPage
from pipeline.viz.report import figure, note, pct, table

INPUTS = ("uci_validation", "bayesnet_models", "knn_models", "uci_ingest_report",
          "uci_coarse_check")
HEADLINE = "blocked_10fold"
#: Models whose per-sample tables are shown in the original study's layout.
STUDY_MODELS = ("bn_hill_climb_bic", "kth_set_knn_discretised", "kth_set_knn")


def headline_numbers(validation: Mapping[str, Any], coarse: Mapping[str, Any]) -> dict:
    """Every accuracy as ``<config>/<model>/<protocol>``; the leak of shuffled folds as
    ``leak/<config>/<model>`` (shuffled minus blocked); the coarse coding's reproduction."""
    out: dict[str, float | None] = {}
    for config, models in validation["uci"].items():
        for model, protocols in models.items():
            for protocol, r in protocols.items():
                out[f"{config}/{model}/{protocol}"] = r.get("accuracy")
            shuffled = protocols.get("stratified_10fold", {}).get("accuracy")
            blocked = protocols.get(HEADLINE, {}).get("accuracy")
            if shuffled is not None and blocked is not None:
                out[f"leak/{config}/{model}"] = shuffled - blocked
    for n in ("4", "2"):
        check = coarse.get(f"published_{n}", {})
        if check.get("rows"):
            out[f"coarse_coding/published_{n}_rows_identical"] = (
                check.get("rows_identical", 0) / check["rows"])
    return out


def _labels(validation: Mapping[str, Any]) -> dict[str, str]:
    return {name: spec.get("label") or name for name, spec in validation["models"].items()}


def _summary(validation: Mapping[str, Any], labels: Mapping[str, str]) -> str:
    configs = validation["order"]["configs"]
    models = [m for m in validation["order"]["models"]
              if any(m in validation["uci"].get(c, {}) for c in configs)]
    rows, css = [], []
    for model in models:
        row, row_css = [labels.get(model, model)], [""]
        for config in configs:
            result = validation["uci"].get(config, {}).get(model, {})
            for protocol in ("stratified_10fold", HEADLINE):
                value = result.get(protocol, {}).get("accuracy")
                row.append(pct(value))
                row_css.append("" if value is None or protocol != HEADLINE
                               else "good" if value >= 0.97 else "bad" if value < 0.9 else "")
        rows.append(row)
        css.append(row_css)
    header = ["model"] + [f"{c} sensors, {p}" for c in configs
                          for p in ("shuffled 10-fold", "blocked 10-fold")]
    return (
        note("Blocked 10-fold is the honest number: each test fold is a contiguous stretch of "
             "the log, with 1 s of samples either side left out of training. Shuffled folds put "
             "a test sample's near-identical 9 Hz neighbours into training, and flatter "
             "memorising models (k-NN above all). On 24 sensors the Bayesian networks (and the "
             "coarse-coded k-NN) see the four arcs of the simplified distances, computed from "
             "the 24 readings; green: blocked accuracy ≥ 97 %, red: below 90 %.")
        + table(header, rows, classes=css)
    )


def _full_table(validation: Mapping[str, Any], labels: Mapping[str, str]) -> str:
    header = ["config", "model", "protocol", "accuracy", "± fold std", "n test", "macro-F1",
              *[f"recall {a}" for a in ACTIONS], "fit s", "predict rows/s"]
    rows = []
    for config, models in validation["uci"].items():
        for model, protocols in models.items():
            for protocol, r in protocols.items():
                rows.append([config, labels.get(model, model), protocol, pct(r["accuracy"]),
                             pct(r.get("accuracy_std")), r["n_test"], r.get("macro_f1"),
                             *[pct(r["per_class_recall"].get(a)) for a in ACTIONS],
                             r.get("fit_s"), r.get("predict_rows_per_s")])
    return table(header, rows, left=3)


def _study_tables(validation: Mapping[str, Any], labels: Mapping[str, str]) -> str:
    parts = [note("The original study tested on 5 samples per partition or fold (15 in all) "
                  "and reported 93.3 % for its Bayesian network. Each row: the evidence "
                  "(distances in metres), the action the robot took, the model's prediction "
                  "and its belief in it. The blocked 10-fold accuracy on the full log stands "
                  "beside it.")]
    for config in validation["order"]["configs"]:
        models = validation["uci"].get(config, {})
        for model in STUDY_MODELS:
            if model not in models:
                continue
            blocked = models[model].get(HEADLINE, {})
            for protocol in ("static", "dynamic"):
                result = models[model].get(protocol)
                if not result or "samples" not in result:
                    continue
                samples = result["samples"]
                names = list(samples[0]["evidence"]) if samples else []
                shown = names if len(names) <= 6 else names[:6]
                rows = [[s["fold"] + 1, s["sample"], *[f"{s['evidence'][n]:.3f}" for n in shown],
                         s["expected"], f"{s['predicted']} ({100 * s['belief']:.1f} %)",
                         "✓" if s["expected"] == s["predicted"] else "✗"] for s in samples]
                more = f" (first 6 of {len(names)} sensors shown)" if len(names) > 6 else ""
                parts.append(
                    f"<h3>{config} sensors — {labels.get(model, model)} — {protocol}: "
                    f"{pct(result['accuracy'])} on {result['n_test']} samples; blocked 10-fold "
                    f"on all {blocked.get('n_test', '–')}: {pct(blocked.get('accuracy'))}</h3>"
                    f"{more}"
                    + table(["partition" if protocol == "static" else "fold", "sample",
                             *shown, "expected behaviour", "predicted behaviour (belief)", ""],
                            rows, left=2))
    return "\n".join(parts)


def _networks(models: Mapping[str, Any], files: dict[str, bytes]) -> str:
    from pipeline.viz import figures  # matplotlib: only when the page is built

    parts = [note("Final networks, learned on the whole log (the cut points too). Node labels "
                  "give the number of free CPT parameters. On 24 sensors the network sees the "
                  "four coarse-coded arcs.")]
    for config in sorted(models, key=lambda c: -int(c)):  # 24, 4, 2 as everywhere else
        for variant, entry in models[config].items():
            model = entry["model"]
            target = model["params"]["target_name"]
            name = f"network_{config}_{variant}.png"
            files[name] = figures.network_graph(
                model["edges"], [*model["feature_names"], target], entry["cpt_sizes"], target,
                f"{config} sensors, {variant}: training accuracy "
                f"{100 * entry['training_accuracy']:.1f} %")
            cuts = entry["state_labels"]
            parts.append(
                f"<h3>{config} sensors — {variant}</h3>" + figure(f"figures/{name}", name)
                + table(["variable", "states (metres)", "free CPT parameters"],
                        [[v, ", ".join(cuts.get(v, ACTIONS)), entry["cpt_sizes"].get(v)]
                         for v in [*model["feature_names"], target]])
                + note(f"Posterior table over {', '.join(model['relevant_evidence'])}: "
                       f"{model['posterior_table']['shape']} cells."))
    return "\n".join(parts)


def _knn(knn_dir) -> str:
    meta = read_json(knn_dir / "models.json")
    rows = [[config, ", ".join(c["model_features"]), c["n_training_samples"],
             ", ".join(f"{k}: {v}" for k, v in c["class_counts"].items()),
             pct(c["training_accuracy"])] for config, c in meta["configs"].items()]
    return table(["config", "features", "training samples", "class counts",
                  "training accuracy"], rows, left=4)


def _intro(ingest: Mapping[str, Any], coarse: Mapping[str, Any]) -> str:
    p4, p2 = coarse.get("published_4", {}), coarse.get("published_2", {})
    return note(
        "UCI Wall-Following Robot Navigation data (SCITOS G5, 24 sonars, 9 Hz, 4 laps "
        "clockwise; Freire, Barreto, Veloso, Varela 2009; CC BY 4.0). "
        + "; ".join(f"{n}-sensor file: {r['rows']} rows, {r['skipped_rows']} skipped"
                    for n, r in ingest.items())
        + f". Coarse coding reproduces the published 4-sensor file in "
        f"{p4.get('rows_identical', 0)} of {p4.get('rows', '–')} rows and the 2-sensor file in "
        f"{p2.get('rows_identical', 0)} of {p2.get('rows', '–')}.")


def build(inputs: Mapping[str, Any]) -> FamilyPage:
    from pipeline.viz import figures  # matplotlib: only when the page is built

    validation = inputs["uci_validation"]
    labels = _labels(validation)
    files: dict[str, bytes] = {}
    accuracy = {c: {m: {p: r["accuracy"] for p, r in ps.items()} for m, ps in ms.items()}
                for c, ms in validation["uci"].items()}
    files["accuracy.png"] = figures.accuracy_bars(accuracy, ["stratified_10fold", HEADLINE],
                                                  labels)
    confusion = []
    for config, models in validation["uci"].items():
        name = f"confusion_{config}.png"
        files[name] = figures.confusion_grid(
            {m: r[HEADLINE]["confusion_matrix"] for m, r in models.items() if HEADLINE in r},
            ACTIONS, labels, f"{config} sensors, blocked 10-fold (counts; colour = row share)")
        confusion.append(figure(f"figures/{name}", name))
    sections = {
        "Confusion matrices (blocked 10-fold)": "".join(confusion),
        "Every model × configuration × protocol": _full_table(validation, labels),
        "The original study's tables (static and dynamic protocols, 15 samples)":
            _study_tables(validation, labels),
        "Bayesian networks (final, fitted on the whole log)":
            _networks(inputs["bayesnet_models"], files),
        "k-th-set k-NN models": _knn(inputs["knn_models"]),
    }
    return FamilyPage(
        headline=_summary(validation, labels) + figure("figures/accuracy.png",
                                                       "accuracy per model"),
        details=sections, figures=files,
        metrics=headline_numbers(validation, inputs["uci_coarse_check"]),
        intro=_intro(inputs["uci_ingest_report"], inputs["uci_coarse_check"]))
