"""Discrete Bayesian-network classifier P(action | sensor states) on top of pgmpy 1.1.

Structure (hill climbing, naive Bayes or TAN) and CPTs are learned with pgmpy. The posterior is
then *compiled*: a single exact variable-elimination query gives the joint P(class, R) over the
relevant evidence R, which is normalised into a lookup table P(class | r) for every combination r.
Why: pgmpy's own ``predict`` runs one inference per unique evidence row (~150 rows/s), while the
robot and the cross-validation loops need thousands of rows per second. A table lookup is a
numpy ``ravel_multi_index`` and is exact, not an approximation.

R is the evidence minus the variables that are d-separated from the class given the rest, so the
table stays small: on the 4-sensor log, hill climbing usually puts only the front and left
sensors in the class's Markov blanket (the true rule), and the table is then 6 x 6 x 4.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import logging
import math
import warnings
from collections import OrderedDict
from collections.abc import Iterator
from typing import Any

import numpy as np
import pandas as pd
from pgmpy.causal_discovery import HillClimbSearch
from pgmpy.factors.discrete import TabularCPD
from pgmpy.models import DiscreteBayesianNetwork
from pgmpy.parameter_estimator import DiscreteMLE
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.validation import check_is_fitted

from pipeline.models.bn_scores import FastBayesianEstimator, FastBDeu, FastBIC
from pipeline.models.tan_structure import tan_feature_edges

with warnings.catch_warnings():
    # pgmpy.inference imports the deprecated pgmpy.estimators package (FutureWarning on import).
    warnings.filterwarnings("ignore", category=FutureWarning, module=r"pgmpy\.")
    from pgmpy.inference import VariableElimination

_CHOICES = {
    "structure": ("hill_climb", "naive_bayes", "tan"),
    "score": ("bic", "bdeu"),
    "cpt_estimator": ("mle", "bdeu"),
}
_FORMAT = "BayesNetClassifier/1"
#: Networks fitted in this process (their edges and CPDs), by ``BayesNetClassifier._fit_key``:
#: models that differ only in their evidence (validate's "without the back sensor") learn the
#: same network on the same folds, and a hit rebuilds it as a fit builds it (the same nodes,
#: edges and CPDs in the same order). Copies in, copies out; the last few only.
_FITTED: OrderedDict[str, tuple[list[tuple[str, str]], list[TabularCPD]]] = OrderedDict()
_FITTED_SIZE = 16


@contextlib.contextmanager
def _quiet_pgmpy() -> Iterator[None]:
    """Silence pgmpy's logger and the warnings raised from pgmpy code (including pandas
    deprecations it triggers), only for the duration of a pgmpy call."""
    logger = logging.getLogger("pgmpy")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", module=r"pgmpy(\.|$)")
            yield
    finally:
        logger.setLevel(level)


def relevant_evidence(dag: Any, target: str, evidence: list[str]) -> list[str]:
    """Drop, one at a time, evidence variables d-separated from ``target`` given the other
    remaining evidence, until none is. Each removal leaves P(target | evidence) unchanged."""
    kept = list(evidence)
    removed = True
    while removed:
        removed = False
        for var in kept:
            others = [v for v in kept if v != var]
            if not dag.is_dconnected(target, var, observed=others):
                kept.remove(var)
                removed = True
                break
    return kept


def _labels(y: Any) -> np.ndarray:
    if isinstance(y, pd.Series | pd.Index):
        if y.isna().any():
            raise ValueError("y contains missing labels")
        return np.asarray(y.to_numpy(dtype=str))  # never hand Arrow arrays to sklearn/numpy
    y = np.asarray(y)
    if y.ndim != 1:
        raise ValueError(f"y must be 1-D, got shape {y.shape}")
    return y.astype(str)


class BayesNetClassifier(ClassifierMixin, BaseEstimator):
    """Bayesian-network classifier over integer state codes 0..card_j-1 (labels as strings)."""

    def __init__(
        self,
        structure: str = "hill_climb",
        score: str = "bic",
        cpt_estimator: str = "bdeu",
        equivalent_sample_size: float = 10.0,
        max_indegree: int | None = None,
        n_states: list[int] | None = None,
        evidence: list[str] | None = None,
        target_name: str = "action",
        max_table_cells: int = 2_000_000,
    ) -> None:
        self.structure = structure
        self.score = score
        self.cpt_estimator = cpt_estimator
        self.equivalent_sample_size = equivalent_sample_size
        self.max_indegree = max_indegree
        self.n_states = n_states
        self.evidence = evidence
        self.target_name = target_name
        self.max_table_cells = max_table_cells

    def _codes(self, X: Any, fitting: bool) -> np.ndarray:
        """Integer (n, p) codes in feature order; checks dtype, NaN, shape and range.
        Integer input takes a copy-free fast path: predict runs on every control tick."""
        names = [str(c) for c in X.columns] if isinstance(X, pd.DataFrame) else None
        arr = X.to_numpy() if names is not None else np.asarray(X)
        if arr.ndim != 2 or 0 in arr.shape:
            raise ValueError(f"X must be a non-empty 2-D array of state codes, shape {arr.shape}")
        if fitting:
            names = names or [f"x{j}" for j in range(arr.shape[1])]
            self.feature_names_in_ = np.asarray(names, dtype=object)
            self.n_features_in_ = arr.shape[1]
        elif names is not None and names != list(self.feature_names_in_):
            missing = [n for n in self.feature_names_in_ if n not in names]
            if missing:
                raise ValueError(f"X is missing feature columns {missing}")
            arr = arr[:, [names.index(n) for n in self.feature_names_in_]]  # select by name
        elif arr.shape[1] != self.n_features_in_:
            raise ValueError(f"X has {arr.shape[1]} features, the model has {self.n_features_in_}")
        if arr.dtype.kind in "iu":
            codes = arr.astype(np.int64, copy=False)
        else:
            nan_rows = np.flatnonzero(pd.isna(arr).any(axis=1))
            if nan_rows.size:
                raise ValueError(f"X contains NaN in rows {nan_rows[:5].tolist()}; need int codes")
            try:
                values = arr.astype(float)
            except (TypeError, ValueError) as err:
                raise ValueError(f"X must hold integer state codes, got dtype {arr.dtype}") from err
            fractional = np.unique(values[values != np.round(values)])
            if fractional.size:
                raise ValueError(f"X must hold integer state codes, found {fractional[:5]}")
            codes = values.astype(np.int64)
        if fitting:
            self.n_states_ = self._n_states_for(codes)
        cards = np.asarray(self.n_states_)
        if ((codes < 0) | (codes >= cards)).any():
            for j, (name, card) in enumerate(zip(self.feature_names_in_, cards, strict=True)):
                bad = np.unique(codes[(codes[:, j] < 0) | (codes[:, j] >= card), j])
                if bad.size:
                    raise ValueError(
                        f"feature {name!r} has codes {bad[:5].tolist()} outside 0..{card - 1} "
                        f"(n_states={card})"
                    )
        return codes

    def _n_states_for(self, codes: np.ndarray) -> list[int]:
        if self.n_states is None:
            return [int(max(m, 0)) + 1 for m in codes.max(axis=0)]
        if len(self.n_states) != codes.shape[1] or any(int(k) < 1 for k in self.n_states):
            raise ValueError(f"n_states={self.n_states} must give one cardinality >= 1 per feature")
        return [int(k) for k in self.n_states]

    def _check_params(self) -> None:
        for name, allowed in _CHOICES.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name}={getattr(self, name)!r}; expected one of {allowed}")

    def fit(self, X: Any, y: Any) -> BayesNetClassifier:
        """Learn structure and CPTs, then compile P(class | relevant evidence) into a table."""
        self._check_params()
        codes = self._codes(X, fitting=True)
        labels = _labels(y)
        if labels.shape[0] != codes.shape[0]:
            raise ValueError(f"X has {codes.shape[0]} rows but y has {labels.shape[0]}")
        names = [str(n) for n in self.feature_names_in_]
        if self.target_name in names:
            raise ValueError(f"target_name {self.target_name!r} clashes with a feature name")
        evidence = names if self.evidence is None else [str(e) for e in self.evidence]
        unknown = [e for e in evidence if e not in names]
        if unknown:
            raise ValueError(f"evidence {unknown} are not features; features are {names}")
        self.classes_ = np.unique(labels)
        y_codes = np.searchsorted(self.classes_, labels)

        # str/categorical columns with every state declared: pgmpy treats int columns as
        # continuous, and undeclared states would raise KeyError at inference time.
        states = {n: [str(k) for k in range(c)] for n, c in zip(names, self.n_states_, strict=True)}
        states[self.target_name] = [str(c) for c in self.classes_]
        data = pd.DataFrame(
            {n: pd.Categorical.from_codes(codes[:, j], states[n]) for j, n in enumerate(names)}
        )
        data[self.target_name] = pd.Categorical.from_codes(y_codes, states[self.target_name])

        key = self._fit_key(codes, y_codes, states)
        model = DiscreteBayesianNetwork()
        model.add_nodes_from([self.target_name, *names])
        if key in _FITTED:  # the same network on the same rows (another evidence set)
            _FITTED.move_to_end(key)
            edges, cpds = _FITTED[key]
            model.add_edges_from(edges)
            model.add_cpds(*[cpd.copy() for cpd in cpds])
        else:
            edges = self._structure_edges(data, codes, y_codes, states)
            model.add_edges_from(edges)
            ess = self.equivalent_sample_size
            estimator = (
                DiscreteMLE(state_names=states)
                if self.cpt_estimator == "mle"
                else FastBayesianEstimator(  # pgmpy's, counting from the codes (bn_scores)
                    state_names=states, prior_type="BDeu", equivalent_sample_size=ess
                )
            )
            with _quiet_pgmpy():
                model.fit(data, estimator=estimator)
            _FITTED[key] = (list(edges), [cpd.copy() for cpd in model.get_cpds()])
            while len(_FITTED) > _FITTED_SIZE:
                _FITTED.popitem(last=False)
        self.model_ = model
        self.edges_ = sorted((str(u), str(v)) for u, v in model.edges())
        self.cpds_ = {
            str(cpd.variable): {
                "parents": [str(p) for p in cpd.variables[1:]],
                "state_names": {str(v): list(map(str, cpd.state_names[v])) for v in cpd.variables},
                "values": np.asarray(cpd.get_values(), dtype=float).tolist(),
            }
            for cpd in model.get_cpds()
        }
        self.relevant_evidence_ = relevant_evidence(model, self.target_name, evidence)
        self._compile(states)
        return self

    def _fit_key(self, codes: np.ndarray, y_codes: np.ndarray, states: dict) -> str:
        """What the network (structure and CPTs) depends on: the rows, their states and the
        learning parameters; not ``evidence``, which only decides the compiled table."""
        digest = hashlib.sha256()
        for array in (codes, y_codes):
            array = np.ascontiguousarray(array, dtype=np.int64)
            digest.update(repr(array.shape).encode())
            digest.update(array.tobytes())
        digest.update(json.dumps({
            "states": states, "target": self.target_name, "structure": self.structure,
            "score": self.score, "cpt": self.cpt_estimator,
            "ess": float(self.equivalent_sample_size), "max_indegree": self.max_indegree,
        }, sort_keys=True).encode())
        return digest.hexdigest()

    def _structure_edges(
        self, data: pd.DataFrame, codes: np.ndarray, y_codes: np.ndarray, states: dict
    ) -> list[tuple[str, str]]:
        names = list(data.columns[:-1])
        target = self.target_name
        if self.structure == "naive_bayes":
            return [(target, n) for n in names]
        if self.structure == "tan":
            tree = tan_feature_edges(codes, y_codes, self.n_states_, len(self.classes_))
            return [(target, n) for n in names] + [(names[i], names[j]) for i, j in tree]
        # pgmpy's hill climbing iterates over a *set* of node pairs and keeps the first best
        # move, so with str names ties depend on PYTHONHASHSEED (the 24-sensor graph differed
        # between seeds 0 and 1). Positional int names hash deterministically. Score objects
        # rather than the "bic-d"/"bdeu" strings, to pass the declared states and the ESS;
        # pgmpy's scores, counting states from the codes (pipeline/models/bn_scores.py: the
        # same local scores, without a pandas groupby per score).
        columns = list(data.columns)
        positional = data.set_axis(range(len(columns)), axis=1)
        pos_states = {i: states[c] for i, c in enumerate(columns)}
        if self.score == "bic":
            score = FastBIC(positional, state_names=pos_states)
        else:
            ess = self.equivalent_sample_size
            score = FastBDeu(positional, equivalent_sample_size=ess, state_names=pos_states)
        search = HillClimbSearch(
            scoring_method=score, max_indegree=self.max_indegree, return_type="dag",
            show_progress=False,
        )
        with _quiet_pgmpy():
            dag = search.fit(positional).causal_graph_
        return [(columns[u], columns[v]) for u, v in sorted(dag.edges())]

    def _compile(self, states: dict[str, list[str]]) -> None:
        """One exact VE query for P(class, R); normalise over the class per combination r."""
        target, rel = self.target_name, self.relevant_evidence_
        index = {str(n): j for j, n in enumerate(self.feature_names_in_)}
        cards = [self.n_states_[index[r]] for r in rel]
        n_cells = math.prod(cards) * len(self.classes_)
        if n_cells > self.max_table_cells:
            raise ValueError(
                f"posterior table over {rel} would have {n_cells:,} cells "
                f"(> max_table_cells={self.max_table_cells:,}); restrict `evidence` or the "
                f"number of states"
            )
        inference = VariableElimination(self.model_)
        with _quiet_pgmpy():
            prior = self._ordered(inference.query([target], show_progress=False), [target], states)
            joint = self._ordered(
                inference.query([*rel, target], joint=True, show_progress=False),
                [*rel, target],
                states,
            )
        p_r = joint.sum(axis=-1, keepdims=True)
        # P(r) = 0 is possible with MLE CPTs (a state never seen with any class): no posterior
        # exists there, so answer with the class prior and record the cell.
        impossible = p_r[..., 0] <= 0.0
        self._set_table(np.where(p_r > 0, joint / np.where(p_r > 0, p_r, 1.0), prior), impossible)

    def _set_table(self, table: np.ndarray, impossible: np.ndarray) -> None:
        self.posterior_table_, self.impossible_ = table, impossible
        # argmax per cell, precomputed so that predict is a single lookup
        self._cell_argmax = np.argmax(table.reshape(-1, table.shape[-1]), axis=1)

    @staticmethod
    def _ordered(factor: Any, variables: list[str], states: dict[str, list[str]]) -> np.ndarray:
        """Factor values with axes in ``variables`` order and states in declared order."""
        values = np.asarray(factor.values, dtype=float)
        for axis, var in enumerate(factor.variables):
            order = [factor.get_state_no(var, s) for s in states[var]]
            values = np.take(values, order, axis=axis)
        return values.transpose([list(factor.variables).index(v) for v in variables])

    def _cells(self, X: Any) -> np.ndarray:
        """Flat index into the posterior table per row of X."""
        check_is_fitted(self, "posterior_table_")
        codes = self._codes(X, fitting=False)
        names = list(self.feature_names_in_)
        cols = tuple(codes[:, names.index(r)] for r in self.relevant_evidence_)
        if not cols:
            return np.zeros(len(codes), dtype=np.intp)
        return np.ravel_multi_index(cols, self.posterior_table_.shape[:-1])

    def predict_proba(self, X: Any) -> np.ndarray:
        """P(class | relevant evidence) per row, columns in ``classes_`` order (table lookup)."""
        table = self.posterior_table_
        return table.reshape(-1, table.shape[-1])[self._cells(X)]

    def predict(self, X: Any) -> np.ndarray:
        """Most probable class per row; ties go to the first class in ``classes_`` order."""
        return self.classes_[self._cell_argmax[self._cells(X)]]

    def predict_with_belief(self, X: Any) -> list[str]:
        """Human-readable predictions such as ``"Slight-Right-Turn (80.2 %)"``."""
        proba = self.predict_proba(X)
        best = np.argmax(proba, axis=1)
        belief = proba[np.arange(len(best)), best]
        return [f"{c} ({100 * b:.1f} %)" for c, b in zip(self.classes_[best], belief, strict=True)]

    def pgmpy_predict(self, X: Any) -> np.ndarray:
        """Reference predictions by pgmpy itself (slow; for benchmarks and tests).

        pgmpy's ``predict`` returns the joint MAP of all nodes missing from its input. Given the
        R columns, its class part is the class MAP if the other features are d-separated from the
        class given R (always true when every feature is evidence). Otherwise (e.g. the back
        sensor is not evidence but is a parent of the class) it answers a different question,
        so one ``VariableElimination.map_query`` over the class is run per unique row instead."""
        check_is_fitted(self, "posterior_table_")
        codes = self._codes(X, fitting=False)
        names, rel, target = list(self.feature_names_in_), self.relevant_evidence_, self.target_name
        frame = pd.DataFrame({r: codes[:, names.index(r)].astype(str) for r in rel})
        factorises = not any(
            self.model_.is_dconnected(target, f, observed=rel) for f in names if f not in rel
        )
        with _quiet_pgmpy():
            if rel and factorises:
                # pgmpy's predict draws a tqdm bar that ignores show_progress; n_jobs=1 is
                # faster than its default thread pool here.
                with contextlib.redirect_stderr(io.StringIO()):
                    predicted = self.model_.predict(frame, n_jobs=1)[target]
                return np.asarray(predicted.to_numpy(dtype=str))
            inference = VariableElimination(self.model_)
            if rel:
                unique, inverse = np.unique(frame.to_numpy(dtype=str), axis=0, return_inverse=True)
            else:  # no relevant evidence: a single MAP query (the mode of the class prior)
                unique, inverse = [()], np.zeros(len(codes), dtype=int)
            answers = [
                inference.map_query([target], dict(zip(rel, row, strict=True)), show_progress=False)
                for row in unique
            ]
        return np.asarray([answers[i][target] for i in inverse.ravel()], dtype=str)

    def cpt_sizes(self) -> dict[str, int]:
        """Free parameters per node: (card - 1) * product of the parents' cardinalities."""
        check_is_fitted(self, "cpds_")
        return {
            var: (len(c["state_names"][var]) - 1)
            * math.prod(len(c["state_names"][p]) for p in c["parents"])
            for var, c in self.cpds_.items()
        }

    def to_pgmpy(self) -> DiscreteBayesianNetwork:
        """Rebuild the pgmpy network from ``edges_`` and ``cpds_`` (e.g. after ``from_dict``)."""
        check_is_fitted(self, "cpds_")
        model = DiscreteBayesianNetwork()
        model.add_nodes_from(self.cpds_)
        model.add_edges_from(self.edges_)
        for var, c in self.cpds_.items():
            sn = c["state_names"]
            model.add_cpds(
                TabularCPD(
                    var,
                    len(sn[var]),
                    np.asarray(c["values"], dtype=float),
                    evidence=c["parents"] or None,
                    evidence_card=[len(sn[p]) for p in c["parents"]] or None,
                    state_names=sn,
                )
            )
        model.check_model()
        return model

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description of the fitted classifier (no pickle)."""
        check_is_fitted(self, "posterior_table_")
        return {
            "format": _FORMAT,
            "params": self.get_params(),
            "classes": self.classes_.tolist(),
            "feature_names": [str(n) for n in self.feature_names_in_],
            "n_states": list(self.n_states_),
            "edges": [list(e) for e in self.edges_],
            "cpds": self.cpds_,
            "relevant_evidence": list(self.relevant_evidence_),
            "posterior_table": {
                "shape": list(self.posterior_table_.shape),
                "values": self.posterior_table_.tolist(),
            },
            "impossible": self.impossible_.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> BayesNetClassifier:
        """Inverse of ``to_dict``: a fitted classifier with identical ``predict_proba``."""
        if d.get("format") != _FORMAT:
            raise ValueError(f"unsupported format {d.get('format')!r}; expected {_FORMAT!r}")
        clf = cls(**d["params"])
        clf.classes_ = np.asarray(d["classes"], dtype=str)
        clf.feature_names_in_ = np.asarray(d["feature_names"], dtype=object)
        clf.n_features_in_ = len(d["feature_names"])
        clf.n_states_ = [int(k) for k in d["n_states"]]
        clf.edges_ = [(str(u), str(v)) for u, v in d["edges"]]
        clf.cpds_ = d["cpds"]
        clf.relevant_evidence_ = list(d["relevant_evidence"])
        shape = tuple(d["posterior_table"]["shape"])
        table = np.reshape(np.asarray(d["posterior_table"]["values"], dtype=float), shape)
        clf._set_table(table, np.reshape(np.asarray(d["impossible"], dtype=bool), shape[:-1]))
        clf.model_ = clf.to_pgmpy()
        return clf
