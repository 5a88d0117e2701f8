"""The structure scores that count states from codes give pgmpy's local scores exactly.

Exactly, not approximately: hill climbing keeps the first best move, so a last-bit difference
in one score could change a structure and, with it, every number downstream.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from pgmpy.causal_discovery import HillClimbSearch
from pgmpy.structure_score import BIC, BDeu
from pgmpy.utils.tabular import get_state_counts

from pipeline.models.bn_scores import FastBDeu, FastBIC, state_counts
from tests.models.test_bayesnet import load


def frame(codes: np.ndarray, cards: list[int]) -> tuple[pd.DataFrame, dict]:
    states = {j: [str(k) for k in range(c)] for j, c in enumerate(cards)}
    data = pd.DataFrame({j: pd.Categorical.from_codes(codes[:, j], states[j])
                         for j in range(len(cards))})
    return data, states


def test_state_counts_are_pgmpys_array():
    """Same rows, columns (in pandas' unstacking order), values and C layout, on small random
    tables where many (state, parents) pairs and some states never occur."""
    rng = np.random.default_rng(1)
    sparse = 0
    for _ in range(600):
        p = int(rng.integers(1, 6))
        cards = rng.integers(1, 5, p).tolist()
        n = int(rng.integers(2, 120))
        codes = np.column_stack([rng.integers(0, c, n) for c in cards])
        data, states = frame(codes, cards)
        variable = int(rng.integers(0, p))
        others = [j for j in range(p) if j != variable]
        parents = tuple(rng.permutation(others)[:int(rng.integers(0, len(others) + 1))].tolist())
        expected = np.asarray(get_state_counts(data, states, variable, parents, reindex=False))
        got = state_counts(codes, cards, variable, parents)
        assert expected.flags["C_CONTIGUOUS"] and got.flags["C_CONTIGUOUS"]
        assert expected.shape == got.shape and np.array_equal(expected, got), (cards, parents)
        sparse += expected.dtype.kind == "f"  # pairs never seen: NaN filled with 0
    assert sparse > 50


@pytest.fixture(scope="module")
def uci4() -> tuple[pd.DataFrame, dict]:
    X, y = load("sensor_readings_4.data")
    codes = np.column_stack([X.to_numpy(), np.searchsorted(np.unique(y), y)])
    return frame(codes, [6, 6, 6, 6, 4])


@pytest.mark.parametrize("scores", [(BIC, FastBIC, {}),
                                    (BDeu, FastBDeu, {"equivalent_sample_size": 10})])
def test_local_scores_and_structure_are_pgmpys_bit_for_bit(uci4, scores):
    data, states = uci4
    reference_type, fast_type, kwargs = scores
    reference = reference_type(data, state_names=states, **kwargs)
    fast = fast_type(data, state_names=states, **kwargs)
    assert fast._codes is not None  # the fast path, not pgmpy's fallback
    rng = np.random.default_rng(0)
    for _ in range(120):
        variable = int(rng.integers(0, 5))
        others = [j for j in range(5) if j != variable]
        parents = tuple(rng.permutation(others)[:int(rng.integers(0, 5))].tolist())
        assert fast.local_score(variable, parents) == reference.local_score(variable, parents)
    # a training fold (rows dropped: other counts) through the whole search
    fold = data.iloc[: 4000].reset_index(drop=True)
    dags = [HillClimbSearch(scoring_method=kind(fold, state_names=states, **kwargs),
                            return_type="dag", show_progress=False).fit(fold).causal_graph_
            for kind in (reference_type, fast_type)]
    assert sorted(dags[0].edges()) == sorted(dags[1].edges())
    assert len(dags[0].edges()) > 4


def test_other_data_is_scored_by_pgmpy():
    data = pd.DataFrame({"a": ["x", "y", "x", "y"], "b": ["u", "u", "v", "v"]})
    fast = FastBIC(data)  # object columns: pgmpy makes them categorical itself
    reference = BIC(data)
    assert fast.local_score("a", ("b",)) == reference.local_score("a", ("b",))
    missing = pd.DataFrame({"a": pd.Categorical(["x", None, "x", "y"]),
                            "b": pd.Categorical(["u", "u", "v", "v"])})
    assert FastBIC(missing)._codes is None


def test_bayesian_cpds_are_pgmpys_bit_for_bit(uci4):
    """Every CPD (variables, states, values) of a network with one- to three-parent nodes and a
    parentless one, on all rows and on a fold where some parent states never occur."""
    from pgmpy.models import DiscreteBayesianNetwork
    from pgmpy.parameter_estimator import DiscreteBayesianEstimator

    from pipeline.models.bn_scores import FastBayesianEstimator

    data, states = uci4
    edges = [(4, 0), (4, 1), (0, 1), (4, 2), (0, 2), (1, 2), (2, 3)]
    for rows in (data, data.iloc[:700].reset_index(drop=True)):
        cpds = []
        for kind in (DiscreteBayesianEstimator, FastBayesianEstimator):
            model = DiscreteBayesianNetwork()
            model.add_nodes_from([4, 0, 1, 2, 3])
            model.add_edges_from(edges)
            model.fit(rows, estimator=kind(state_names=states, prior_type="BDeu",
                                           equivalent_sample_size=10))
            cpds.append(model.get_cpds())
        assert [c.variables for c in cpds[0]] == [c.variables for c in cpds[1]]
        for reference, fast in zip(*cpds, strict=True):
            assert reference.state_names == fast.state_names
            assert np.array_equal(reference.get_values(), fast.get_values())
