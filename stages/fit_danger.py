"""Stage fit_danger: danger-state classifiers, validated on blocked folds over every log.

Danger states are rare (a robot is mostly safe), so accuracy says little: a model that always
answers "safe" scores high and never warns. The headline is per-class recall; folds are blocked
in time per log (neighbouring scans are near-copies), and models are trained with class
balancing where they support it. Variants:

- ``fused``: one model per side on that side's features, scan state = the more dangerous side;
- ``stacked``: the same side models, fused by a meta-classifier on their probabilities;
- ``joint``: one model on every feature (both sides and the laser sectors);
- ``early_warning``: the state ``horizon_s`` ahead, from the current and recent scans and
  their trend (:mod:`pipeline.features.danger_trend`: range rates, time to contact, the
  current state, the commands). The model learns the CHANGE from the current state (a class
  per step up or down), so where it has no evidence of change it forecasts persistence;
- ``early_warning_escalated``: the same forecasts, raised to the kinematic forecast's state
  where that says dangerous or worse (each part's nearest reading extrapolated to the horizon
  at its closing rate over the longest ``history_s``, the labeller's thresholds): trades
  precision on "dangerous" for recall;
- ``early_warning_ordinal``: per warning level, P(state ahead >= level) by gradient-boosted
  trees (:class:`~pipeline.models.danger_warning.OrdinalWarning`) on the trend features, the
  robust range rates, the ego-motion forecast (``ego_*`` columns of label_danger: the
  current scan moved by the robot's own v, omega) and the levels' boundary distances
  (``bnd*``, :mod:`pipeline.features.danger_trend`), and a decision rule whose thresholds are
  chosen on inner folds of each training set (:mod:`pipeline.evaluation.early_warning`):
  precision traded for recall, explicitly. Each result also holds ``rule_bound``, the rule
  chosen in hindsight on the test rows (an upper bound, not a forecast);
- ``early_warning_ordinal_worst``: the same, for the horizon-aware label ``target_worst`` (the
  worst state of the scans up to the horizon), with ``persistence_worst`` as its reference;
- ``early_warning_ordinal_floor``, ``early_warning_ordinal_worst_floor``: the same fits as
  their parent (no fitting of their own), the rule chosen on the inner folds with the
  "floor" objective (:func:`~pipeline.models.danger_warning.choose_rules`): no state below
  persistence first, the goals second;
- ``persistence``: no model, the state stays as it is now: the reference every forecast must
  beat, on every state.

The fused models' out-of-fold left, right and fused states of every scan are kept
(``danger_predictions``): stage record shows them beside the labeller's on the real logs.

Every forecast is scored on the same test blocks (blocked per log, as the classifiers), but
training leaves out ``forecast_gap_s`` seconds either side of a test block: a row's history and
its horizon both reach that far. Forecast results also hold per-log scores.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import joblib
import numpy as np
import pandas as pd
from tqdm import tqdm

from pipeline.evaluation.early_warning import WarningParams, ordinal_forecast, rule_bound
from pipeline.evaluation.forecast_folds import blocked_kfold_time_gap
from pipeline.evaluation.metrics import classification_metrics
from pipeline.evaluation.splits import blocked_kfold_per_log
from pipeline.features.danger import DANGEROUS, PARTS, STATE_NAMES, TERMINAL
from pipeline.features.danger_trend import MAX_STEP_S, forecast_table
from pipeline.models.danger_fusion import SideFusionClassifier, label_states, state_labels
from pipeline.models.zoo import build_model, validate_spec
from pipeline.parallel import budgeted
from pipeline.params import ParamsError
from pipeline.stage import Stage

log = logging.getLogger("pipeline")
VARIANTS = ("fused", "stacked", "joint", "early_warning", "early_warning_escalated",
            "early_warning_ordinal", "early_warning_ordinal_worst", "early_warning_ordinal_floor",
            "early_warning_ordinal_worst_floor", "persistence", "persistence_worst")
FORECASTS = ("early_warning", "early_warning_escalated", "early_warning_ordinal",
             "early_warning_ordinal_worst", "early_warning_ordinal_floor",
             "early_warning_ordinal_worst_floor", "persistence", "persistence_worst")
#: Variants of the ordinal warning: their one "model" is [fit_danger.warning], not a zoo model.
ORDINAL = ("early_warning_ordinal", "early_warning_ordinal_worst", "early_warning_ordinal_floor",
           "early_warning_ordinal_worst_floor")
#: The ordinal variants whose rule has the "floor" objective, and the variant whose fits they
#: share (they are no job of their own).
FLOOR = {"early_warning_ordinal_floor": "early_warning_ordinal",
         "early_warning_ordinal_worst_floor": "early_warning_ordinal_worst"}
#: The variants that fuse per-side models (SideFusionClassifier).
FUSIONS = ("fused", "stacked")
#: The horizon-aware label's variants (the others forecast the state at the horizon).
WORST = ("early_warning_ordinal_worst", "early_warning_ordinal_worst_floor", "persistence_worst")
PART_FEATURES = ("nearest", "p10", "n_close")
NAMES = np.asarray(list(STATE_NAMES.values()))


@dataclass(frozen=True)
class Params:
    seed: int = 0
    n_folds: int = 5
    gap_scans: int = 10  # left out of training either side of a test block (1 s at 10 Hz)
    horizon_s: float = 0.5
    history_s: list[float] = field(default_factory=lambda: [0.2, 0.5])
    n_jobs: int = 2
    robust_k: int = 5  # scans behind the robust range rate (median of slopes)
    # training leaves out this long either side of a forecast's test block: at least the
    # longest history + the horizon + the target's slack (MAX_STEP_S)
    forecast_gap_s: float = 1.5
    warning: WarningParams = field(default_factory=WarningParams)
    models: dict[str, dict[str, Any]] = field(default_factory=dict)
    # variant -> the models it is run with
    variants: dict[str, list[str]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, spec in self.models.items():
            self.models[name] = validate_spec(name, spec, "fit_danger.models")
        unknown_goals = [g for g in self.warning.goals if g not in NAMES]
        if unknown_goals:
            raise ParamsError(f"fit_danger.warning.goals: unknown states {unknown_goals}; "
                              f"known: {', '.join(NAMES)}")
        needed = max(self.history_s) + self.horizon_s + MAX_STEP_S
        if self.forecast_gap_s < needed - 1e-9:
            raise ParamsError(f"fit_danger.forecast_gap_s = {self.forecast_gap_s} is shorter "
                              f"than history + horizon + slack = {needed:g} s: training rows "
                              f"would share scans with test rows")
        for variant, names in self.variants.items():
            if variant not in VARIANTS:
                raise ParamsError(f"fit_danger.variants: unknown {variant!r}; "
                                  f"known: {', '.join(VARIANTS)}")
            if variant in ORDINAL:
                if list(names) != ["ordinal"]:
                    raise ParamsError(f"fit_danger.variants.{variant}: runs the one model "
                                      f"[fit_danger.warning], named \"ordinal\"; got {names}")
                continue
            unknown = [n for n in names if n not in self.models]
            if unknown:
                raise ParamsError(f"fit_danger.variants.{variant}: unknown models {unknown}")
        for floor, parent in FLOOR.items():
            if floor in self.variants and parent not in self.variants:
                raise ParamsError(f"fit_danger.variants.{floor}: needs {parent} too (it "
                                  f"shares its fits)")
        escalated = self.variants.get("early_warning_escalated", [])
        missing = [n for n in escalated if n not in self.variants.get("early_warning", [])]
        if missing:
            raise ParamsError(f"fit_danger.variants.early_warning_escalated: {missing} must "
                              f"also be early_warning models (it escalates their forecasts)")


def side_features(side: str) -> list[str]:
    return [f"{side}_{part}_{f}" for part in ("inner", "outer") for f in PART_FEATURES]


def sector_columns(table: pd.DataFrame) -> list[str]:
    return [c for c in table.columns if c.startswith("sector_")]


def change_labels(target: np.ndarray, now: np.ndarray) -> np.ndarray:
    """The step from the current state to the target as a class label "d-1", "d0", "d2" ...
    (prefixed: scikit-learn's balanced weights mishandle numeric strings)."""
    return np.char.add("d", (np.asarray(target, int) - np.asarray(now, int)).astype(str))


def apply_change(labels: np.ndarray, now: np.ndarray) -> np.ndarray:
    step = np.char.lstrip(np.asarray(labels, dtype=str), "d").astype(int)
    return np.clip(np.asarray(now, int) + step, 0, len(NAMES) - 1)


def _scores(y_true: np.ndarray, predicted: np.ndarray, n_features: int,
            logs: np.ndarray | None = None) -> dict:
    result = classification_metrics(NAMES[y_true], NAMES[predicted], list(NAMES))
    present = [n for n in NAMES if result["per_class_recall"][n] is not None]
    result["min_recall_present"] = min(result["per_class_recall"][n] for n in present)
    result["n_features"] = n_features
    if logs is not None:  # pooled scores can hide a log the forecast fails on
        result["per_log"] = {}
        for name in np.unique(logs):
            one = classification_metrics(NAMES[y_true[logs == name]],
                                         NAMES[predicted[logs == name]], list(NAMES))
            result["per_log"][str(name)] = {k: one[k] for k in (
                "per_class_recall", "per_class_precision", "n_test")}
    return result


def warning_columns(columns: list[str], history_s: tuple[float, ...],
                    horizon_s: float) -> list[str]:
    """The ordinal warning's features: the current part distances and states, the commands,
    the robust rates, the time to contact over the longest lag, the kinematic forecasts, the
    ego-motion forecast (its states at every horizon, its part distances at ``horizon_s``)
    and the boundary distances (``bnd*``: every column). Left out (measured: within 0.005 of
    recall at every state, at half the fitting time): lagged copies and changes of the part
    features, their 10th percentiles and close-beam counts, the shorter lags' rates; (issue
    11a, with the boundary distances in: the worst margin of the targets no lower, the
    fitting no slower) the parts' rates and extrapolated distances at every lag and the
    ego-motion part distances at the other horizons."""
    short = [f"{x}{lag:g}" for lag in history_s if lag != max(history_s)
             for x in ("_rate", "_ttc")]
    other_ego = [f"ego_{part}_d" for part in PARTS]

    def kept(c: str) -> bool:
        if c.startswith("bnd"):
            return True
        if c.startswith(tuple(other_ego)):
            return c.rsplit("_d", 1)[1] == f"{horizon_s:g}"
        if any(k in c for k in ("_lag", "_delta", "_p10", "_n_close", "_ahead")):
            return False
        if any(c.endswith(k) for k in short):
            return False
        return not any(c == f"{part}_rate{lag:g}" for part in PARTS for lag in history_s)

    return [c for c in columns if kept(c)]


def _forecast(variant: str, model_name: str, spec: dict, data: pd.DataFrame,
              params: Params) -> list[tuple[str, str, dict]]:
    """The forecasts of the state ``horizon_s`` ahead (early_warning and its escalated form
    from one set of fits; persistence without a model)."""
    # The laser sectors' trend too: a person closing in shows in a sector before the part
    # nearest changes state.
    ordinal = variant in ORDINAL
    parts = [*side_features("left"), *side_features("right")]
    passthrough = tuple(c for c in data.columns if c.startswith("ego_")) if ordinal else ()
    # The trend forest takes the sectors' trend too; the ordinal warning the ego-motion
    # forecast instead (it moves every reading, the sectors' included).
    frame, columns = forecast_table(
        data, parts if ordinal else [*parts, *sector_columns(data)], params.horizon_s,
        params.history_s, robust_k=params.robust_k, passthrough=passthrough, boundary=ordinal)
    y_true = frame["target_worst" if variant in WORST else "target"].to_numpy()
    now = frame["state_now"].to_numpy()
    logs = frame["log"].to_numpy()
    if variant in ("persistence", "persistence_worst"):
        return [(variant, model_name, _scores(y_true, now, 1, logs))]
    if ordinal:
        columns = warning_columns(columns, params.history_s, params.horizon_s)
        goals = {list(NAMES).index(state): g
                 for state, g in params.warning.goals.items()}
        floors = [f for f, parent in FLOOR.items() if parent == variant
                  and f in params.variants]
        objectives = ("margin", "floor") if floors else ("margin",)
        probabilities = np.zeros((len(frame), len(params.warning.levels)))
        forecasts = ordinal_forecast(frame, columns, y_true, params.n_folds,
                                     params.forecast_gap_s, params.warning, goals,
                                     params.seed, objectives, probabilities)
        bounds = rule_bound(probabilities, y_true, now, params.warning, goals, objectives)
        out = []
        for name, objective in [(variant, "margin"), *((f, "floor") for f in floors)]:
            predicted, folds = forecasts[objective]
            result = _scores(y_true, predicted, len(columns), logs)
            result["folds"] = folds
            bound = bounds[objective]
            bound["recall"] = {str(NAMES[k]): v for k, v in bound["recall"].items()}
            result["rule_bound"] = bound  # NOT a forecast: chosen on the test rows' labels
            out.append((name, model_name, result))
        return out
    columns = [c for c in columns if not c.endswith("_rrate")]  # as before the ordinal
    splits = blocked_kfold_time_gap(logs, frame["t"].to_numpy(), params.n_folds,
                                    params.forecast_gap_s)
    predicted = np.empty(len(frame), dtype=int)
    for train, test in splits:
        model = build_model(spec, 0, {}, params.seed)
        model.fit(frame[columns].iloc[train], change_labels(y_true[train], now[train]))
        predicted[test] = apply_change(model.predict(frame[columns].iloc[test]), now[test])
    kinematic = frame[f"kinematic_state{max(params.history_s):g}"].to_numpy()
    escalated = np.where(kinematic >= DANGEROUS, np.maximum(predicted, kinematic), predicted)
    return [("early_warning", model_name, _scores(y_true, predicted, len(columns), logs)),
            ("early_warning_escalated", model_name,
             _scores(y_true, escalated, len(columns), logs))]


def _evaluate(variant: str | tuple[str, ...], model_name: str, spec: dict, data: pd.DataFrame,
              params: Params) -> list[tuple[str, str, dict]]:
    """One variant's results, or those of several fusions of one model (a tuple of
    ``FUSIONS``) from one set of fits: the stacked fusion's side models are the max fusion's
    (the same model fitted on the same rows), so "fused" reads their sides."""
    variants = (variant,) if isinstance(variant, str) else tuple(variant)
    if variants[0] in FORECASTS:
        return _forecast(variants[0], model_name, spec, data, params)
    frame = data
    columns = [*side_features("left"), *side_features("right"), *sector_columns(data)]
    y_true = data["state"].to_numpy()
    splits = blocked_kfold_per_log(frame["log"].to_numpy(), frame["t"].to_numpy(),
                                   params.n_folds, params.gap_scans)
    predicted = {v: np.empty(len(frame), dtype=int) for v in variants}
    sides = np.empty((len(frame), 2), dtype=np.int8)  # fused: out-of-fold side states (record)
    fusions = [v for v in variants if v in FUSIONS]
    if fusions and len(fusions) != len(variants):
        raise ValueError(f"one job fits fusions or one other variant, not {variants}")
    for train, test in splits:
        model = build_model(spec, 0, {}, params.seed)
        if fusions:
            fusion = "stacked" if "stacked" in fusions else "max"
            # inner folds blocked per log, like these: see pipeline.models.danger_fusion
            model = SideFusionClassifier(model, side_features("left"), side_features("right"),
                                         fusion=fusion, random_state=params.seed,
                                         inner_groups="log", inner_gap=params.gap_scans)
            Y = data[["left_state", "right_state", "state"]].to_numpy()
            model.fit(frame.iloc[train], Y[train])
            if "fused" in fusions:  # "max" fusion: its predict() is the worse side of these
                sides[test] = model.predict_sides(frame.iloc[test])
                predicted["fused"][test] = sides[test].max(axis=1)
            if "stacked" in fusions:
                predicted["stacked"][test] = model.predict(frame.iloc[test])
        else:
            model.fit(frame[columns].iloc[train], state_labels(y_true[train]))
            predicted[variants[0]][test] = label_states(
                model.predict(frame[columns].iloc[test]))
    n_features = len(side_features("left")) if fusions else len(columns)
    out = []
    for name in variants:
        result = _scores(y_true, predicted[name], n_features)
        if name == "fused":
            result["out_of_fold_sides"] = sides  # popped in run(): the danger_predictions table
        out.append((name, model_name, result))
    return out


def run(inputs: dict, params: Params) -> dict:
    folder = Path(inputs["danger_tables"])
    data = pd.concat([pd.read_parquet(p) for p in sorted(folder.glob("*.parquet"))],
                     ignore_index=True)
    # early_warning_escalated comes out of the early_warning fits, the floor variants out of
    # their parents' and a model's max fusion out of its stacked fusion's: no jobs of their own.
    fused_in_stacked = set(params.variants.get("fused", [])) & \
        set(params.variants.get("stacked", []))
    jobs = []
    for variant, names in params.variants.items():
        if variant == "early_warning_escalated" or variant in FLOOR:
            continue
        for name in names:
            if variant == "fused" and name in fused_in_stacked:
                continue
            job = ("fused", "stacked") if variant == "stacked" and name in fused_in_stacked \
                else variant
            jobs.append((job, name, params.models.get(name, {}), data, params))
    # The longest first (measured: a stacked fusion fits its side models four times, an
    # ordinal warning 30 boosted models), so no worker is left alone with one at the end.
    jobs.sort(key=lambda job: (job[0] != ("fused", "stacked"), job[0] not in ORDINAL))
    parallel = joblib.Parallel(n_jobs=budgeted(params.n_jobs), return_as="generator_unordered")
    results: dict = {}
    predictions = data[["log"]].assign(scan=data.groupby("log").cumcount())
    out_of_fold: dict[str, np.ndarray] = {}
    for outcome in tqdm(parallel(joblib.delayed(_evaluate)(*job) for job in jobs),
                        total=len(jobs), desc="fit_danger", disable=None):
        for variant, name, result in outcome:
            sides = result.pop("out_of_fold_sides", None)
            if sides is not None:
                out_of_fold[name] = sides
            results.setdefault(variant, {})[name] = result
            log.info("fit_danger: %s / %s: min recall over present states %.3f, accuracy %.4f",
                     variant, name, result["min_recall_present"], result["accuracy"])
    for name in sorted(out_of_fold):  # columns in one order, whichever job finished first
        predictions[[f"{name}_left", f"{name}_right"]] = out_of_fold[name]
        predictions[f"{name}_fused"] = out_of_fold[name].max(axis=1)
    ordered = {v: {n: results[v][n] for n in names if n in results.get(v, {})}
               for v, names in params.variants.items()}
    counts = data["state"].value_counts()
    return {"danger_validation": {
        "variants": ordered,
        "order": {"variants": list(params.variants), "models": list(params.models)},
        "labels": {**{n: (params.models[n].get("label") or n) for n in params.models},
                   "ordinal": params.warning.label},
        "terminal_ahead": _terminal_ahead(data, params),
        "state_counts": {NAMES[k]: int(counts.get(k, 0)) for k in range(len(NAMES))},
        "n_scans": len(data), "logs": sorted(data["log"].unique().tolist()),
        "n_folds": params.n_folds, "gap_scans": params.gap_scans, "horizon_s": params.horizon_s,
        "forecast_gap_s": params.forecast_gap_s,
    }, "danger_predictions": predictions}


def _terminal_ahead(data: pd.DataFrame, params: Params) -> dict:
    """Why "terminal" may have no forecast rows: per log with terminal scans, how many, how
    long the log is, and how many of its rows have a target ``horizon_s`` ahead."""
    frame, _ = forecast_table(data, [], params.horizon_s, params.history_s)
    out = {"n_targets": int((frame["target"] == TERMINAL).sum()),
           "n_targets_worst": int((frame["target_worst"] == TERMINAL).sum()), "logs": {}}
    for name, one in data.groupby("log", sort=True):
        n = int((one["state"] == TERMINAL).sum())
        if n:
            out["logs"][str(name)] = {
                "n_terminal_scans": n, "duration_s": float(one["t"].max() - one["t"].min()),
                "n_forecast_rows": int((frame["log"] == name).sum())}
    return out


STAGE = Stage(
    name="fit_danger",
    run=run,
    inputs=("danger_tables",),
    outputs=("danger_validation", "danger_predictions"),
    params_type=Params,
    description="danger classifiers: per side fused, stacked, joint, early warning",
)
