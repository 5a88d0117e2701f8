"""Out-of-fold forecasts of the early warning, its decision rule chosen on inner folds only.

Per outer fold (blocked in time per log, a gap in seconds that covers history and horizon,
:mod:`pipeline.evaluation.forecast_folds`): the training rows are split again into blocked
inner folds; the model fitted on each inner training part gives probabilities on its inner test
block, and the rule's thresholds are chosen on those (:func:`choose_thresholds`); the model is
then refitted on the whole outer training set and the chosen rule applied to the outer test
fold. The test fold is never seen while fitting or choosing. Several objectives
(:data:`~pipeline.models.danger_warning.OBJECTIVES`) are chosen from the same fits, so a
second rule costs no model fitting.

:func:`rule_bound` (issue 11a) is NOT a forecast: the rule of the same grid chosen on the
out-of-fold probabilities of the test rows themselves, with their labels. No honest choice of
thresholds can beat it, so where it misses a target, that target is out of reach of this rule
family with these probabilities, whatever the inner folds choose.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from pipeline.evaluation.forecast_folds import blocked_kfold_time_gap, inner_folds
from pipeline.models.danger_warning import OrdinalWarning, choose_rules, decide


@dataclass(frozen=True)
class WarningParams:
    """The ordinal early warning (:class:`~pipeline.models.danger_warning.OrdinalWarning`)
    and how its rule is chosen."""

    label: str = "ordinal boosted trees, rule tuned on inner folds"
    levels: list[int] = field(default_factory=lambda: [2, 3])
    hold_from: int = 3
    max_iter: int = 40
    learning_rate: float = 0.15
    max_leaf_nodes: int = 31
    min_samples_leaf: int = 20
    l2_regularization: float = 0.0
    n_inner_folds: int = 2
    # levels below hold_from get a second threshold for rows already at or above them (a
    # change of state only where the model is confident of it; see decide())
    two_way: bool = True
    threshold_grid: list[float] = field(
        default_factory=lambda: [0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.6])
    # state -> the recall the rule aims at (its targets), besides beating persistence
    goals: dict[str, float] = field(
        default_factory=lambda: {"avoidance_needed": 0.9, "dangerous": 0.8})

    def __post_init__(self) -> None:
        if self.n_inner_folds < 2:
            raise ValueError(f"n_inner_folds must be >= 2, got {self.n_inner_folds}")
        if not self.threshold_grid or not all(0.0 < t <= 1.0 for t in self.threshold_grid):
            raise ValueError(f"threshold_grid must hold values in (0, 1], got "
                             f"{self.threshold_grid}")

    def model(self, seed: int, thresholds: Sequence[float] | None = None) -> OrdinalWarning:
        return OrdinalWarning(levels=tuple(self.levels), thresholds=thresholds,
                              hold_from=self.hold_from, max_iter=self.max_iter,
                              learning_rate=self.learning_rate,
                              max_leaf_nodes=self.max_leaf_nodes,
                              min_samples_leaf=self.min_samples_leaf,
                              l2_regularization=self.l2_regularization, random_state=seed)


def ordinal_forecast(frame: pd.DataFrame, columns: list[str], y: np.ndarray, n_folds: int,
                     gap_s: float, params: WarningParams, goals: Mapping[int, float],
                     seed: int, objectives: Sequence[str] = ("margin",),
                     probabilities_out: np.ndarray | None = None
                     ) -> dict[str, tuple[np.ndarray, list[dict]]]:
    """Per objective: the out-of-fold predicted states of every row of ``frame`` and, per
    outer fold, the chosen thresholds and what they reached on the inner folds. A
    ``probabilities_out`` array (n rows, n levels) is filled with the out-of-fold level
    probabilities."""
    logs, t = frame["log"].to_numpy(), frame["t"].to_numpy()
    now = frame["state_now"].to_numpy()
    X = frame[columns]
    predicted = {o: np.empty(len(frame), dtype=np.int64) for o in objectives}
    chosen: dict[str, list[dict]] = {o: [] for o in objectives}
    for train, test in blocked_kfold_time_gap(logs, t, n_folds, gap_s):
        probabilities, rows = [], []
        for inner_train, inner_test in inner_folds(logs, t, train, params.n_inner_folds, gap_s):
            inner = params.model(seed).fit(X.iloc[inner_train], y[inner_train])
            probabilities.append(inner.level_probabilities(X.iloc[inner_test]))
            rows.append(inner_test)
        rows_all = np.concatenate(rows)
        rules = choose_rules(np.concatenate(probabilities), y[rows_all], now[rows_all],
                             params.levels, params.hold_from, params.threshold_grid, goals,
                             objectives, params.two_way)
        model = params.model(seed).fit(X.iloc[train], y[train])
        outer = model.level_probabilities(X.iloc[test])
        if probabilities_out is not None:
            probabilities_out[test] = outer
        for objective, rule in rules.items():
            predicted[objective][test] = decide(outer, now[test], params.levels,
                                                rule.thresholds, params.hold_from, rule.stay)
            chosen[objective].append({"thresholds": [float(v) for v in rule.thresholds],
                                      "stay": [float(v) for v in rule.stay],
                                      "inner": rule.info})
    return {o: (predicted[o], chosen[o]) for o in objectives}


def rule_bound(probabilities: np.ndarray, y: np.ndarray, now: np.ndarray,
               params: WarningParams, goals: Mapping[int, float],
               objectives: Sequence[str] = ("margin",)) -> dict[str, dict]:
    """Per objective, the best rule of ``params.threshold_grid`` on these rows and labels (an
    upper bound on any honestly chosen rule of the family, not a forecast: see the module doc):
    its thresholds and what it reaches (per-state recall, the worst margins)."""
    rules = choose_rules(probabilities, y, now, params.levels, params.hold_from,
                         params.threshold_grid, goals, objectives, params.two_way)
    return {o: {"thresholds": [float(v) for v in r.thresholds],
                "stay": [float(v) for v in r.stay], **r.info} for o, r in rules.items()}
