"""A Bayesian map as a pgmpy ``DiscreteBayesianNetwork``: the specification, a learner for its
discrete terms, and the reference answers the numpy tables are checked against.

Nodes: ``Lt`` (L states) → ``Lt1`` ← ``A``; ``Lt`` → ``P``; ``Lt1`` → ``G``. The continuous
perception enters as soft evidence: ``P`` has states {obs, other} with
P(P = obs | Lt = l) ∝ P(p | l) for the reading p being asked about. ``G`` is the goal set:
P(G = yes | Lt1 = l) = 1 for l in the goal, 0 otherwise. Then
P(A | P = obs, G = yes) is exactly the behaviour question of :mod:`inversion`.

pgmpy is imported inside the functions: it is slow to import and only needed to specify, learn
and check, never in the control loop.
"""

from __future__ import annotations

import contextlib
import logging
import warnings
from collections.abc import Iterator

import numpy as np


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    logger = logging.getLogger("pgmpy")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", module=r"pgmpy(\.|$)")
            warnings.filterwarnings("ignore", category=FutureWarning)
            yield
    finally:
        logger.setLevel(level)


def _states(n: int) -> list[str]:
    return [str(k) for k in range(n)]


def map_network(prediction: np.ndarray, likelihood: np.ndarray, goal: np.ndarray,
                location_prior: np.ndarray | None = None,
                action_prior: np.ndarray | None = None):
    """The map P(Lt) P(A) P(Lt1 | Lt A) P(P | Lt) P(G | Lt1) as a DiscreteBayesianNetwork.

    ``prediction`` (L, A, L); ``likelihood`` (L,) P(p | Lt) of the reading asked about (scaled
    freely: only ratios matter); ``goal`` (L,) in [0, 1] over Lt1, or (L, L) over (Lt, Lt1)
    (then G has both as parents)."""
    from pgmpy.factors.discrete import TabularCPD
    from pgmpy.models import DiscreteBayesianNetwork

    n_l, n_a, _ = prediction.shape
    lik = np.asarray(likelihood, dtype=np.float64)
    lik = lik / lik.max()
    pl = np.full(n_l, 1.0 / n_l) if location_prior is None else np.asarray(location_prior)
    pa = np.full(n_a, 1.0 / n_a) if action_prior is None else np.asarray(action_prior)
    s_l, s_a = _states(n_l), _states(n_a)
    edges = [("Lt", "Lt1"), ("A", "Lt1"), ("Lt", "P"), ("Lt1", "G")]
    model = DiscreteBayesianNetwork(edges + [("Lt", "G")] * (np.ndim(goal) == 2))
    # pgmpy orders the parent configurations with the first evidence variable slowest.
    lt1 = np.transpose(prediction, (2, 0, 1)).reshape(n_l, n_l * n_a)
    with _quiet():
        model.add_cpds(
            TabularCPD("Lt", n_l, pl.reshape(-1, 1), state_names={"Lt": s_l}),
            TabularCPD("A", n_a, pa.reshape(-1, 1), state_names={"A": s_a}),
            TabularCPD("Lt1", n_l, lt1, evidence=["Lt", "A"], evidence_card=[n_l, n_a],
                       state_names={"Lt1": s_l, "Lt": s_l, "A": s_a}),
            TabularCPD("P", 2, np.vstack([lik, 1.0 - lik]), evidence=["Lt"],
                       evidence_card=[n_l], state_names={"P": ["obs", "other"], "Lt": s_l}),
            _goal_cpd(np.asarray(goal, dtype=np.float64), s_l),
        )
        model.check_model()
    return model


def _goal_cpd(goal: np.ndarray, s_l: list[str]):
    from pgmpy.factors.discrete import TabularCPD

    n_l, s_2 = len(s_l), ["yes", "no"]
    if goal.ndim == 1:
        return TabularCPD("G", 2, np.vstack([goal, 1.0 - goal]), evidence=["Lt1"],
                          evidence_card=[n_l], state_names={"G": s_2, "Lt1": s_l})
    flat = goal.reshape(-1)  # column Lt · L + Lt1: the first evidence variable slowest
    return TabularCPD("G", 2, np.vstack([flat, 1.0 - flat]), evidence=["Lt", "Lt1"],
                      evidence_card=[n_l, n_l], state_names={"G": s_2, "Lt": s_l, "Lt1": s_l})


def pgmpy_action_distribution(model, known_location: int | None = None) -> np.ndarray:
    """P(A | P = obs, G = yes) by variable elimination; with ``known_location``, the evidence
    is Lt = that location instead of the soft perception."""
    with _quiet():  # pgmpy.inference imports its deprecated estimators package
        from pgmpy.inference import VariableElimination

    evidence = {"G": "yes"}
    if known_location is None:
        evidence["P"] = "obs"
    else:
        evidence["Lt"] = str(known_location)
    with _quiet():
        q = VariableElimination(model).query(["A"], evidence=evidence, show_progress=False)
    order = [int(s) for s in q.state_names["A"]]
    out = np.empty(len(order))
    out[order] = q.values
    return out


def learn_transition_with_pgmpy(lt: np.ndarray, a: np.ndarray, lt1: np.ndarray,
                                n_locations: int, n_actions: int, alpha: float) -> np.ndarray:
    """P(Lt1 | Lt A) (L, A, L) learned by pgmpy (Dirichlet prior, ``alpha`` per cell)."""
    import pandas as pd
    from pgmpy.models import DiscreteBayesianNetwork
    from pgmpy.parameter_estimator import DiscreteBayesianEstimator

    s_l, s_a = _states(n_locations), _states(n_actions)
    data = pd.DataFrame({
        "Lt": pd.Categorical.from_codes(np.asarray(lt), s_l),
        "A": pd.Categorical.from_codes(np.asarray(a), s_a),
        "Lt1": pd.Categorical.from_codes(np.asarray(lt1), s_l)})
    model = DiscreteBayesianNetwork([("Lt", "Lt1"), ("A", "Lt1")])
    est = DiscreteBayesianEstimator(state_names={"Lt": s_l, "A": s_a, "Lt1": s_l},
                                    prior_type="dirichlet", pseudo_counts=alpha)
    with _quiet():
        model.fit(data, estimator=est)
    cpd = model.get_cpds("Lt1")
    # Reorder pgmpy's axes by state name to (Lt, A, Lt1) with integer state order.
    values = cpd.get_values().reshape(n_locations, *[len(cpd.state_names[v])
                                                     for v in cpd.variables[1:]])
    table = np.moveaxis(values, 0, -1)  # (ev1, ev2, Lt1)
    names = [cpd.state_names[v] for v in cpd.variables[1:]] + [cpd.state_names["Lt1"]]
    for axis, states in enumerate(names):
        table = np.take(table, np.argsort([int(s) for s in states]), axis=axis)
    if list(cpd.variables[1:]) == ["A", "Lt"]:
        table = np.transpose(table, (1, 0, 2))
    return table
