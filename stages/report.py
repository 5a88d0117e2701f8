"""Stage report: reports/index.html with figures, and reports/metrics.json with every number."""

from __future__ import annotations

from dataclasses import dataclass
from html import escape

from pipeline.graph import Stage
from pipeline.io.artifacts import read_json
from pipeline.io.uci import ACTIONS
from pipeline.viz import figures
from pipeline.viz.closed_loop_report import closed_loop_section
from pipeline.viz.report import figure, page, pct, table

HEADLINE = "blocked_10fold"
#: Models whose per-sample tables are shown in the original study's layout.
STUDY_MODELS = ("bn_hill_climb_bic", "kth_set_knn_discretised", "kth_set_knn")
METRIC_KEYS = ("accuracy", "macro_f1", "per_class_recall", "per_class_precision", "n_test",
               "fit_s", "predict_rows_per_s", "accuracy_std", "fold_accuracy",
               "confusion_matrix", "labels")


@dataclass(frozen=True)
class Params:
    title: str = "Robot behaviour models"


def metrics_document(inputs: dict) -> dict:
    """Every number of the report; dicts in the params file's order (for display), although
    the JSON file itself is written with sorted keys."""
    validation = inputs["uci_validation"]
    order = validation["order"]
    uci = {
        config: {model: {protocol: {k: validation["uci"][config][model][protocol][k]
                                    for k in METRIC_KEYS}
                         for protocol in order["protocols"]}
                 for model in order["models"] if model in validation["uci"][config]}
        for config in order["configs"]
    }
    return {
        "uci": uci,
        "models": {name: validation["models"][name].get("label") or name
                   for name in order["models"]},
        "validation": {"seed": validation["seed"], "blocked_gap": validation["blocked_gap"]},
        "ingest": inputs["uci_ingest_report"],
        "coarse_coding": inputs["uci_coarse_check"],
        "bayesnet_training_accuracy": {
            config: {variant: m["training_accuracy"] for variant, m in variants.items()}
            for config, variants in inputs["bayesnet_models"].items()
        },
    }


def _summary(metrics: dict, labels: dict) -> str:
    configs = list(metrics["uci"])
    models = list(dict.fromkeys(m for c in configs for m in metrics["uci"][c]))
    rows, css = [], []
    for model in models:
        row, row_css = [labels.get(model, model)], [""]
        for config in configs:
            result = metrics["uci"][config].get(model, {})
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
        '<p class="note">Blocked 10-fold is the honest number: each test fold is a contiguous '
        "stretch of the log, with 1 s of samples either side left out of training. Shuffled "
        "folds put a test sample's near-identical 9 Hz neighbours into training, and flatter "
        "memorising models (k-NN above all). On 24 sensors the Bayesian networks (and the "
        "coarse-coded k-NN) see the four arcs of the simplified distances, computed from the 24 "
        "readings; green: blocked accuracy ≥ 97 %, red: below 90 %.</p>"
        + table(header, rows, classes=css)
    )


def _full_table(metrics: dict, labels: dict) -> str:
    header = ["config", "model", "protocol", "n test", "accuracy", "± fold std", "macro-F1",
              *[f"recall {a}" for a in ACTIONS], "fit s", "predict rows/s"]
    rows = []
    for config, models in metrics["uci"].items():
        for model, protocols in models.items():
            for protocol, r in protocols.items():
                rows.append([config, labels.get(model, model), protocol, r["n_test"],
                             pct(r["accuracy"]), pct(r["accuracy_std"]), r["macro_f1"],
                             *[pct(r["per_class_recall"][a]) for a in ACTIONS],
                             r["fit_s"], r["predict_rows_per_s"]])
    return table(header, rows, left=3)


def _study_tables(validation: dict, labels: dict) -> str:
    parts = ['<p class="note">The original study tested on 5 samples per partition or fold '
             "(15 in all) and reported 93.3 % for its Bayesian network. Each row: the evidence "
             "(distances in metres), the action the robot took, the model's prediction and its "
             "belief in it. The blocked 10-fold accuracy on the full log stands beside it.</p>"]
    for config in validation["order"]["configs"]:
        models = validation["uci"][config]
        for model in STUDY_MODELS:
            if model not in models:
                continue
            blocked = models[model].get(HEADLINE, {}).get("accuracy")
            for protocol in ("static", "dynamic"):
                result = models[model].get(protocol)
                if not result:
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
                    f"on all {sum(sum(r) for r in models[model][HEADLINE]['confusion_matrix'])}"
                    f": {pct(blocked)}</h3>{more}"
                    + table(["partition" if protocol == "static" else "fold", "sample",
                             *shown, "expected behaviour", "predicted behaviour (belief)", ""],
                            rows, left=2))
    return "\n".join(parts)


def _networks(models: dict, files: dict) -> str:
    parts = ['<p class="note">Final networks, learned on the whole log (the cut points too). '
             "Node labels give the number of free CPT parameters. On 24 sensors the network "
             "sees the four coarse-coded arcs.</p>"]
    for config in sorted(models, key=lambda c: -int(c)):  # 24, 4, 2 as everywhere else
        for variant, entry in models[config].items():
            model = entry["model"]
            name = f"network_{config}_{variant}.png"
            files[name] = figures.network_graph(
                model["edges"], [*model["feature_names"], model["params"]["target_name"]],
                entry["cpt_sizes"], model["params"]["target_name"],
                f"{config} sensors, {variant}: training accuracy "
                f"{100 * entry['training_accuracy']:.1f} %")
            cuts = entry["state_labels"]
            parts.append(
                f"<h3>{config} sensors — {variant}</h3>" + figure(f"figures/{name}", name)
                + table(["variable", "states (metres)", "free CPT parameters"],
                        [[v, ", ".join(cuts.get(v, ACTIONS)), entry["cpt_sizes"].get(v)]
                         for v in [*model["feature_names"], model["params"]["target_name"]]])
                + f"<p class='note'>Posterior table over {', '.join(model['relevant_evidence'])}"
                f": {model['posterior_table']['shape']} cells.</p>")
    return "\n".join(parts)


def _knn(knn_dir) -> str:
    meta = read_json(knn_dir / "models.json")
    rows = [[config, ", ".join(c["model_features"]), c["n_training_samples"],
             ", ".join(f"{k}: {v}" for k, v in c["class_counts"].items()),
             pct(c["training_accuracy"])] for config, c in meta["configs"].items()]
    return table(["config", "features", "training samples", "class counts",
                  "training accuracy"], rows, left=4)


def _danger(validation: dict, summary: dict, files: dict) -> str:
    names = list(summary["state_names"])
    freq_rows = [[log, info["n_scans"], *[info["state"][n]["count"] for n in names]]
                 for log, info in summary["logs"].items()]
    freq_rows.append(["all logs", sum(r[1] for r in freq_rows),
                      *[summary["all"][n]["count"] for n in names]])
    parts = [
        "<p class='note'>Five states per scan from the front 180° of the laser (inner 45° and "
        "outer 45° per side; thresholds in params.toml). Rare states make accuracy "
        "meaningless — a model that always says 'safe' scores high and never warns — so the "
        "headline is per-class recall, on blocked folds in time within every log "
        f"({validation['n_folds']} folds, {validation['gap_scans']} scans left out of training "
        "either side of a test block).</p>",
        "<h3>Label frequencies (scans)</h3>",
        table(["log", "scans", *names], freq_rows),
    ]
    rows, css = [], []
    for variant, models in validation["variants"].items():
        for model, r in models.items():
            recalls = [r["per_class_recall"][n] for n in names]
            rows.append([variant, validation["labels"].get(model, model), r["n_test"],
                         pct(r["accuracy"]), pct(r["min_recall_present"]),
                         *[pct(v) for v in recalls],
                         *[pct(r["per_class_precision"][n]) for n in names]])
            ok = r["min_recall_present"] >= 0.95
            css.append(["", "", "", "", "good" if ok else "bad", *[""] * (2 * len(names))])
    parts.append("<h3>Per-class recall and precision</h3>" + table(
        ["variant", "model", "n", "accuracy", "min recall (present states)",
         *[f"recall {n}" for n in names], *[f"precision {n}" for n in names]],
        rows, left=2, classes=css))
    parts.append(f"<p class='note'>early_warning predicts the state {validation['horizon_s']} s "
                 "ahead from the current and recent scans.</p>")
    for variant, models in validation["variants"].items():
        name = f"danger_confusion_{variant}.png"
        files[name] = figures.confusion_grid(
            {m: r["confusion_matrix"] for m, r in models.items()}, names,
            validation["labels"], f"danger states, {variant} (counts; colour = row share)")
        parts.append(figure(f"figures/{name}", name))
    return "\n".join(parts)


def _closed_loop(closed: dict) -> str:
    return closed_loop_section(closed)[0]


def _open_loop(open_loop: dict) -> str:
    rows = []
    for name, logs in open_loop["results"].items():
        for log_name, r in logs.items():
            worst = r["longest_disagreements"][:3]
            rows.append([name, open_loop.get("logs", {}).get(log_name, log_name), r["n"],
                         pct(r["agreement"]),
                         r["n_disagreement_stretches"],
                         "; ".join(f"{w['start_s']:.1f} s for {w['samples']} samples: logged "
                                   f"{w['logged']}, model {w['predicted']}" for w in worst)])
    return ("<p class='note'>The stored models replayed on recorded logs: the real UCI log, and "
            f"a simulated demonstration ({escape(open_loop['recording'])}) read back through the "
            "MCAP ingest. Agreement is the share of samples where the model's action equals "
            "the logged one. On the real log, the out-of-fold rows replay validate's blocked "
            "10-fold predictions (each sample answered by a model that never saw it or its "
            "neighbours); the rows marked IN-SAMPLE replay the stored model, fitted on that "
            "same log, and are no evidence of anything.</p>"
            + table(["model", "log", "samples", "agreement", "disagreement stretches",
                     "longest disagreements"], rows, left=2)
            + figure("open_loop/agreement_uci.png", "agreement over time"))


def _demos(folder) -> str:
    demos = read_json(folder / "demos.json")
    rows = [[name, d["controller"], d["scenario"], d["sensor"], d.get("robot", "scitos_g5"),
             d["n_steps"], d["distance_m"], d["collisions"], d["contact_time_s"]]
            for name, d in demos.items()]
    return ("<p class='note'>Scripted demonstrators (\"the programmer driving\") in simulated "
            "scenarios where no real log exists, each written as a ROS 2 MCAP log in "
            "<code>build/demos/</code> that the ingest reads like any real log.</p>"
            + table(["demo", "controller", "scenario", "sensor", "robot", "steps", "distance (m)",
                     "collisions", "time in contact (s)"], rows, left=5))


def run(inputs: dict, params: Params) -> dict:
    metrics = metrics_document(inputs)
    metrics["danger"] = {**inputs["danger_validation"], "frequencies": inputs["danger_summary"]}
    metrics["closed_loop"] = {
        name: {scenario: entry["summary"] for scenario, entry in scenarios.items()}
        for name, scenarios in inputs["closed_loop"]["results"].items()}
    labels = metrics["models"]
    files: dict[str, bytes] = {}
    accuracy = {c: {m: {p: r["accuracy"] for p, r in ps.items()} for m, ps in ms.items()}
                for c, ms in metrics["uci"].items()}
    files["accuracy.png"] = figures.accuracy_bars(accuracy, ["stratified_10fold", HEADLINE],
                                                  labels)
    confusion = []
    for config, models in metrics["uci"].items():
        name = f"confusion_{config}.png"
        files[name] = figures.confusion_grid(
            {m: r[HEADLINE]["confusion_matrix"] for m, r in models.items() if HEADLINE in r},
            ACTIONS, labels, f"{config} sensors, blocked 10-fold (counts; colour = row share)")
        confusion.append(figure(f"figures/{name}", name))
    ingest = metrics["ingest"]
    coarse = metrics["coarse_coding"]
    intro = (
        "<p class='note'>UCI Wall-Following Robot Navigation data (SCITOS G5, 24 sonars, 9 Hz, "
        "4 laps clockwise; Freire, Barreto, Veloso, Varela 2009; CC BY 4.0). "
        + "; ".join(f"{n}-sensor file: {r['rows']} rows, {r['skipped_rows']} skipped"
                    for n, r in ingest.items())
        + ". Coarse coding reproduces the published 4-sensor file in "
        f"{coarse['published_4'].get('rows_identical', 0)} of {coarse['published_4']['rows']} "
        f"rows and the 2-sensor file in {coarse['published_2'].get('rows_identical', 0)} of "
        f"{coarse['published_2']['rows']}.</p>"
    )
    sections = {
        "Headline: accuracy by configuration": _summary(metrics, labels)
        + figure("figures/accuracy.png", "accuracy per model"),
        "Confusion matrices (blocked 10-fold)": "".join(confusion),
        "Every model × configuration × protocol": _full_table(metrics, labels),
        "The original study's tables": _study_tables(inputs["uci_validation"], labels),
        "Bayesian networks": _networks(inputs["bayesnet_models"], files),
        "k-th-set k-NN models": _knn(inputs["knn_models"]),
        "Danger states (real laser logs)": _danger(inputs["danger_validation"],
                                                   inputs["danger_summary"], files),
        "Closed loop: the controllers drive simulated robots": _closed_loop(
            inputs["closed_loop"]),
        "Open loop: models replayed on recorded logs": _open_loop(inputs["open_loop"]),
        "Simulated demonstrations": _demos(inputs["demo_logs"]),
    }
    return {"report_html": page(params.title, sections, intro), "report_figures": files,
            "metrics": metrics}


STAGE = Stage(
    name="report",
    run=run,
    inputs=("uci_validation", "bayesnet_models", "knn_models", "uci_ingest_report",
            "uci_coarse_check", "danger_validation", "danger_summary", "closed_loop",
            "open_loop", "demo_logs"),
    outputs=("report_html", "report_figures", "metrics"),
    params_type=Params,
    description="HTML report with figures, and metrics.json",
)
