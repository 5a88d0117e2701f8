"""pgmpy's BIC and BDeu structure scores, and its Bayesian CPD estimator, with the state
counts taken from integer codes.

Hill climbing asks its score for thousands of local scores, each of which pgmpy computes from
``get_state_counts``: a pandas ``groupby(...).size().unstack(...)`` that costs milliseconds per
call and was most of the time of fitting a Bayesian network. :func:`state_counts` gives the very
same array (the same observed rows and columns in the same order, the same values, C order)
with ``np.bincount`` on the columns' category codes, and the two classes below are pgmpy's own
formulas on it, so every local score, and with them the structure found, is bit for bit pgmpy's
(``tests/models/test_bn_scores.py`` compares them on random and real data). The CPDs likewise
(:class:`FastBayesianEstimator`: the same count grid, pgmpy's pseudo counts and normalisation).

Only categorical data whose categories are the declared states qualifies (what
:class:`~pipeline.models.bayesnet.BayesNetClassifier` passes); anything else is scored by pgmpy
as before.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import chain
from math import lgamma

import numpy as np
import pandas as pd
from pgmpy.factors.discrete import TabularCPD
from pgmpy.parameter_estimator import DiscreteBayesianEstimator
from pgmpy.structure_score import BIC, BDeu
from scipy.special import gammaln


def state_counts(codes: np.ndarray, cards: Sequence[int], variable: int,
                 parents: Sequence[int]) -> np.ndarray:
    """``np.asarray(pgmpy.utils.get_state_counts(data, states, variable, parents,
    reindex=False))`` for the columns of integer ``codes`` (n, p) with ``cards`` states each:
    without parents, every state's count (n_states, 1); with parents, the observed states of
    ``variable`` (rows, in order) by the observed combinations of the parents' states (columns:
    in lexicographic order for one parent; for several, in order of first appearance in the
    sorted (variable, parents) index, as pandas unstacks them), unobserved pairs 0."""
    values = codes[:, variable]
    if not parents:
        return np.bincount(values, minlength=cards[variable]).reshape(-1, 1)
    key = np.zeros(len(values), dtype=np.int64)
    for p in parents:
        key = key * cards[p] + codes[:, p]
    cols, col_of = np.unique(key, return_inverse=True)
    rows, row_of = np.unique(values, return_inverse=True)
    if len(parents) > 1:
        pairs = np.unique(row_of * len(cols) + col_of)  # sorted by (row, column)
        _, first = np.unique(pairs % len(cols), return_index=True)
        rank = np.empty(len(cols), dtype=np.int64)
        rank[np.argsort(first, kind="stable")] = np.arange(len(cols))
        col_of = rank[col_of]
    flat = np.bincount(row_of * len(cols) + col_of, minlength=len(rows) * len(cols))
    return flat.reshape(len(rows), len(cols))


class _Codes:
    """The score's data as integer codes, when every column is categorical over its declared
    states (else None: pgmpy's own counting is used)."""

    def _prepare_codes(self) -> None:
        self._codes, self._cards, self._column = None, {}, {}
        data = self.data
        if data is None or not all(isinstance(data[c].dtype, pd.CategoricalDtype)
                                   for c in data.columns):
            return
        for j, c in enumerate(data.columns):
            if [str(s) for s in data[c].cat.categories] != [str(s) for s in self.state_names[c]]:
                return
            self._column[c] = j
        codes = np.column_stack([data[c].cat.codes.to_numpy(np.int64) for c in data.columns])
        if (codes < 0).any():  # missing values: pgmpy's counting drops them
            return
        self._codes = codes
        self._cards = [len(self.state_names[c]) for c in data.columns]

    def _counts(self, variable, parents) -> np.ndarray | None:
        if self._codes is None:
            return None
        return state_counts(self._codes, self._cards, self._column[variable],
                            [self._column[p] for p in parents])


class FastBIC(_Codes, BIC):
    """``pgmpy.structure_score.BIC``, counting with :func:`state_counts`."""

    def __init__(self, data, state_names=None):
        super().__init__(data, state_names=state_names)
        self._prepare_codes()

    def _log_likelihood(self, variable, parents):
        counts = self._counts(variable, parents)
        if counts is None:
            return super()._log_likelihood(variable, parents)
        # pgmpy 1.1's LogLikelihood._log_likelihood from here on
        var_cardinality = len(self.state_names[variable])
        num_parents_states = np.prod([len(self.state_names[var]) for var in parents])
        log_likelihoods = np.zeros_like(counts, dtype=float)
        np.log(counts, out=log_likelihoods, where=counts > 0)
        log_conditionals = np.sum(counts, axis=0, dtype=float)
        np.log(log_conditionals, out=log_conditionals, where=log_conditionals > 0)
        log_likelihoods -= log_conditionals
        log_likelihoods *= counts
        return (np.sum(log_likelihoods), num_parents_states, var_cardinality)


class FastBDeu(_Codes, BDeu):
    """``pgmpy.structure_score.BDeu``, counting with :func:`state_counts`."""

    def __init__(self, data, equivalent_sample_size=10, state_names=None):
        super().__init__(data, equivalent_sample_size=equivalent_sample_size,
                         state_names=state_names)
        self._prepare_codes()

    def _local_score(self, variable, parents):
        counts = self._counts(variable, parents)
        if counts is None:
            return super()._local_score(variable, parents)
        # pgmpy 1.1's BDeu._local_score from here on
        num_parents_states = np.prod([len(self.state_names[var]) for var in parents])
        counts_size = num_parents_states * len(self.state_names[variable])
        log_gamma_counts = np.zeros_like(counts, dtype=float)
        alpha = self.equivalent_sample_size / num_parents_states
        beta = self.equivalent_sample_size / counts_size
        gammaln(counts + beta, out=log_gamma_counts)
        log_gamma_conds = np.sum(counts, axis=0, dtype=float)
        gammaln(log_gamma_conds + alpha, out=log_gamma_conds)
        gamma_counts_adj = ((num_parents_states - counts.shape[1])
                            * len(self.state_names[variable]) * gammaln(beta))
        gamma_conds_adj = (num_parents_states - counts.shape[1]) * gammaln(alpha)
        return ((np.sum(log_gamma_counts) + gamma_counts_adj)
                - (np.sum(log_gamma_conds) + gamma_conds_adj)
                + num_parents_states * lgamma(alpha)
                - counts_size * lgamma(beta))


class FastBayesianEstimator(DiscreteBayesianEstimator):
    """``pgmpy.parameter_estimator.DiscreteBayesianEstimator``, counting with numpy: pgmpy's
    own pseudo counts and CPD construction on the full (state x parent states) count grid that
    its ``get_state_counts`` reindexes to, which ``np.bincount`` gives directly. Unweighted,
    categorical data over the declared states only; anything else goes to pgmpy."""

    def fit(self, model, data, sample_weight=None):
        self._initialize_fit(model, data, sample_weight=sample_weight)
        data = self._data
        columns = list(data.columns)
        if (self._sample_weight is not None
                or not all(isinstance(data[c].dtype, pd.CategoricalDtype) for c in columns)
                or any([str(s) for s in data[c].cat.categories]
                       != [str(s) for s in self.state_names_[c]] for c in columns)):
            return super().fit(model, data, sample_weight=sample_weight)
        codes = {c: data[c].cat.codes.to_numpy(np.int64) for c in columns}
        if any((v < 0).any() for v in codes.values()):
            return super().fit(model, data, sample_weight=sample_weight)
        self.parameters_ = self._sort_parameters([self._cpd(node, codes)
                                                  for node in self._model.nodes()])
        return self

    def _cpd(self, node, codes: dict) -> TabularCPD:
        # pgmpy 1.1's DiscreteBayesianEstimator._estimate_cpd, the counts from np.bincount
        pseudo, parents, parents_cardinalities, node_cardinality = self._resolve_pseudo_counts(
            model=self._model, state_names=self.state_names_, node=node,
            prior_type=self.prior_type, equivalent_sample_size=self.equivalent_sample_size,
            pseudo_counts=self.pseudo_counts)
        key = np.zeros(len(codes[node]), dtype=np.int64)
        for parent, card in zip(parents, parents_cardinalities, strict=True):
            key = key * card + codes[parent]  # columns: product of the parents' states
        n_columns = int(np.prod(parents_cardinalities, dtype=int))
        counts = np.bincount(codes[node] * n_columns + key,
                             minlength=node_cardinality * n_columns)
        cpd = TabularCPD(node, node_cardinality,
                         np.array(counts.reshape(node_cardinality, n_columns) + pseudo),
                         evidence=parents, evidence_card=parents_cardinalities,
                         state_names={var: self.state_names_[var]
                                      for var in chain([node], parents)})
        cpd.normalize()
        return cpd
