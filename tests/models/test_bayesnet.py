"""BayesNetClassifier on the real UCI wall-following data, with real pgmpy (no mocks).

The central check: the compiled posterior table equals pgmpy's own VariableElimination posterior
for every combination of evidence states.
"""

from __future__ import annotations

import itertools
import json
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from pgmpy.base import DAG
from sklearn.base import clone
from sklearn.model_selection import KFold
from sklearn.tree import DecisionTreeClassifier

# VariableElimination via bayesnet, which imports pgmpy.inference with its import-time
# FutureWarning (deprecated pgmpy.estimators) silenced.
from pipeline.models.bayesnet import BayesNetClassifier, VariableElimination, relevant_evidence
from pipeline.models.tan_structure import conditional_mutual_information, maximum_spanning_tree

DATA = Path(__file__).resolve().parents[2] / "logs" / "uci"
SENSORS = ["SD_front", "SD_left", "SD_right", "SD_back"]
N_STATES = [6, 6, 6, 6]


def discretise(values: np.ndarray, y: np.ndarray, max_leaf_nodes: int = 6) -> np.ndarray:
    """Per-feature decision-tree cut points, then np.digitize (independent of the project's
    discretiser on purpose)."""
    codes = []
    for j in range(values.shape[1]):
        tree = DecisionTreeClassifier(max_leaf_nodes=max_leaf_nodes, random_state=0)
        tree.fit(values[:, [j]], y)
        cuts = np.sort(tree.tree_.threshold[tree.tree_.feature >= 0])
        codes.append(np.digitize(values[:, j], cuts))
    return np.column_stack(codes)


def load(name: str, columns: list[str] | None = None) -> tuple[pd.DataFrame, np.ndarray]:
    raw = pd.read_csv(DATA / name, header=None)
    y = np.asarray(raw.iloc[:, -1].to_numpy(dtype=str))
    codes = discretise(raw.iloc[:, :-1].to_numpy(dtype=float), y)
    columns = columns or [f"s{j}" for j in range(codes.shape[1])]
    return pd.DataFrame(codes, columns=columns), y


@pytest.fixture(scope="module")
def sensors4() -> tuple[pd.DataFrame, np.ndarray]:
    X, y = load("sensor_readings_4.data", SENSORS)
    assert X.shape == (5456, 4)
    assert X.max().tolist() == [5, 5, 5, 5]  # 6 leaves -> 6 states per sensor
    return X, y


def ve_posterior(ve: VariableElimination, classes: np.ndarray, evidence: dict) -> np.ndarray:
    factor = ve.query(["action"], evidence=evidence, show_progress=False)
    return np.array([factor.values[factor.get_state_no("action", c)] for c in classes])


@pytest.mark.parametrize("cpt_estimator", ["bdeu", "mle"])
@pytest.mark.parametrize("evidence", [None, SENSORS[:3]], ids=["all", "no_back"])
@pytest.mark.parametrize("structure", ["hill_climb", "naive_bayes", "tan"])
def test_table_equals_variable_elimination_for_every_evidence_combination(
    sensors4, structure, evidence, cpt_estimator
):
    X, y = sensors4
    clf = BayesNetClassifier(
        structure=structure, cpt_estimator=cpt_estimator, evidence=evidence, n_states=N_STATES
    ).fit(X, y)
    names = evidence or SENSORS
    combos = np.array(list(itertools.product(range(6), repeat=len(names))))
    rows = pd.DataFrame(0, index=range(len(combos)), columns=SENSORS)
    rows[names] = combos  # the sensors outside `evidence` stay 0: they must be ignored
    proba = clf.predict_proba(rows)
    rel_idx = [names.index(r) for r in clf.relevant_evidence_]
    impossible = clf.impossible_[tuple(combos[:, rel_idx].T)]

    ve = VariableElimination(clf.model_)
    worst, checked = 0.0, 0
    for combo, p, skip in zip(combos, proba, impossible, strict=True):
        if skip:  # P(evidence) = 0: pgmpy's posterior is undefined (0/0) there
            continue
        state = {n: str(s) for n, s in zip(names, combo, strict=True)}
        expected = ve_posterior(ve, clf.classes_, state)
        worst = max(worst, float(np.abs(expected - p).max()))
        checked += 1
    assert checked > 0 and worst < 1e-9, worst
    assert np.allclose(proba.sum(axis=1), 1.0)

    # The impossible cells are exactly those pgmpy gives zero probability, and no training row
    # falls into one (they are unseen combinations, and BDeu CPTs have none at all).
    p_r = ve.query(clf.relevant_evidence_, joint=True, show_progress=False)
    p_r = np.transpose(p_r.values, [p_r.variables.index(r) for r in clf.relevant_evidence_])
    np.testing.assert_array_equal(clf.impossible_, p_r == 0)
    train_cells = tuple(X[clf.relevant_evidence_].to_numpy().T)
    assert not clf.impossible_[train_cells].any()
    if cpt_estimator == "bdeu":
        assert not clf.impossible_.any()
    prior = ve.query(["action"], show_progress=False).values
    assert np.allclose(proba[impossible], prior)


def test_real_data_markov_blanket_prunes_right_and_back(sensors4):
    # Trained outside the time block 1000..2999, hill climbing finds the true rule's inputs as
    # the class's Markov blanket, so the right and back sensors are d-separated and dropped.
    X, y = sensors4
    train = np.r_[0:1000, 3000:len(X)]
    clf = BayesNetClassifier(n_states=N_STATES).fit(X.iloc[train], y[train])
    assert clf.relevant_evidence_ == ["SD_front", "SD_left"]
    assert clf.posterior_table_.shape == (6, 6, 4)
    assert np.mean(clf.predict(X.iloc[1000:3000]) == y[1000:3000]) == 1.0


def test_naive_bayes_front_left_training_accuracy(sensors4):
    X, y = sensors4
    front_left = X[["SD_front", "SD_left"]]
    clf = BayesNetClassifier(structure="naive_bayes").fit(front_left, pd.Series(y, dtype="str"))
    accuracy = float(np.mean(clf.predict(front_left) == y))
    majority = pd.Series(y).value_counts(normalize=True).iloc[0]
    print(f"naive Bayes (front, left) training accuracy: {accuracy:.4f}")  # measured: 1.0000
    assert majority < 0.45  # so the bound below rejects a model that ignores the evidence
    assert accuracy >= 0.95


def test_hill_climb_bdeu_blocked_kfold_accuracy(sensors4):
    X, y = sensors4
    accuracies = []
    for train, test in KFold(10, shuffle=False).split(X):
        clf = BayesNetClassifier(structure="hill_climb", cpt_estimator="bdeu", n_states=N_STATES)
        clf.fit(X.iloc[train], y[train])
        accuracies.append(float(np.mean(clf.predict(X.iloc[test]) == y[test])))
    print(f"hill_climb + BDeu CPTs, blocked 10-fold accuracy: {np.mean(accuracies):.4f}")
    assert np.mean(accuracies) >= 0.98  # measured: 1.0000 (BIC structure score)
    assert min(accuracies) >= 0.9


@pytest.mark.parametrize(
    "evidence", [None, SENSORS[:3], ["SD_left", "SD_right"]], ids=["all", "no_back", "left_right"]
)
def test_pgmpy_predict_agrees_with_table(sensors4, evidence):
    X, y = sensors4
    clf = BayesNetClassifier(evidence=evidence, n_states=N_STATES).fit(X.iloc[:4900], y[:4900])
    test = X.iloc[4900:]
    np.testing.assert_array_equal(clf.pgmpy_predict(test), clf.predict(test))


def test_pgmpy_predict_on_a_feature_subset_is_a_joint_map(sensors4):
    # Why pgmpy_predict falls back to per-row map_query when the unobserved sensors are not
    # d-separated from the class: pgmpy's predict maximises over them jointly with the class.
    X, y = sensors4
    clf = BayesNetClassifier(evidence=["SD_left", "SD_right"], n_states=N_STATES).fit(X, y)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", module="pgmpy")
        raw = clf.model_.predict(X[["SD_left", "SD_right"]].astype(str), n_jobs=1)
    assert {"SD_front", "SD_back", "action"} <= set(raw.columns)
    differ = int(np.sum(raw["action"].to_numpy(dtype=str) != clf.predict(X)))
    assert differ > 100  # measured: 625 of 5456 rows
    np.testing.assert_array_equal(clf.pgmpy_predict(X), clf.predict(X))


def test_json_round_trip_gives_identical_predict_proba(sensors4):
    X, y = sensors4
    clf = BayesNetClassifier(structure="tan", cpt_estimator="mle", n_states=N_STATES).fit(X, y)
    loaded = BayesNetClassifier.from_dict(json.loads(json.dumps(clf.to_dict())))
    np.testing.assert_array_equal(loaded.predict_proba(X), clf.predict_proba(X))
    np.testing.assert_array_equal(loaded.impossible_, clf.impossible_)
    assert loaded.get_params() == clf.get_params()
    assert loaded.edges_ == clf.edges_ and loaded.cpt_sizes() == clf.cpt_sizes()
    # the rebuilt pgmpy network answers queries exactly like the fitted one
    evidence = {"SD_front": "1", "SD_left": "2", "SD_right": "3", "SD_back": "0"}
    np.testing.assert_allclose(
        ve_posterior(VariableElimination(loaded.model_), clf.classes_, evidence),
        ve_posterior(VariableElimination(clf.model_), clf.classes_, evidence),
        rtol=0,
        atol=1e-15,
    )


def test_predict_with_belief_format(sensors4):
    X, y = sensors4
    clf = BayesNetClassifier(structure="naive_bayes").fit(X, y)
    texts = clf.predict_with_belief(X.iloc[:50])
    proba = clf.predict_proba(X.iloc[:50])
    for text, p, label in zip(texts, proba, clf.predict(X.iloc[:50]), strict=True):
        match = re.fullmatch(r"(.+) \((\d{1,3}\.\d) %\)", text)
        assert match, text
        assert match.group(1) == label
        assert float(match.group(2)) == pytest.approx(100 * p.max(), abs=0.05)


def test_unseen_state_in_predict(sensors4):
    X, y = sensors4
    n_states = [7, 6, 6, 6]  # SD_front state 6 is valid but never occurs in the data
    row = pd.DataFrame([[6, 1, 2, 0]], columns=SENSORS)
    smoothed = BayesNetClassifier(structure="naive_bayes", n_states=n_states).fit(X, y)
    p = smoothed.predict_proba(row)
    assert p.shape == (1, 4) and np.isfinite(p).all() and p.sum() == pytest.approx(1.0)
    assert smoothed.cpds_["SD_front"]["state_names"]["SD_front"][-1] == "6"
    mle = BayesNetClassifier(structure="naive_bayes", cpt_estimator="mle", n_states=n_states)
    mle.fit(X, y)
    prior = pd.Series(y).value_counts(normalize=True).reindex(mle.classes_).to_numpy()
    np.testing.assert_allclose(mle.predict_proba(row)[0], prior)  # impossible -> class prior
    assert mle.impossible_[6].all()
    assert len(mle.predict_with_belief(row)) == 1


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (6, r"SD_front.*\[6\].*0\.\.5"),
        (-1, r"SD_front.*\[-1\]"),
        (np.nan, r"NaN"),
        (1.5, r"integer state codes.*1\.5"),
    ],
)
def test_invalid_codes_raise_clear_errors(sensors4, bad, message):
    X, y = sensors4
    clf = BayesNetClassifier(structure="naive_bayes", n_states=N_STATES).fit(X, y)
    broken = X.iloc[:5].astype(float)
    broken.iloc[2, 0] = bad
    with pytest.raises(ValueError, match=message):
        clf.predict(broken)
    with pytest.raises(ValueError, match=message):
        BayesNetClassifier(structure="naive_bayes", n_states=N_STATES).fit(broken, y[:5])


def test_shape_and_parameter_errors(sensors4):
    X, y = sensors4
    with pytest.raises(ValueError, match="rows but y has"):
        BayesNetClassifier().fit(X, y[:-1])
    with pytest.raises(ValueError, match="structure='chow'"):
        BayesNetClassifier(structure="chow").fit(X, y)
    with pytest.raises(ValueError, match="not features"):
        BayesNetClassifier(evidence=["SD_top"]).fit(X, y)
    clf = BayesNetClassifier(structure="naive_bayes").fit(X.to_numpy(), y)
    assert list(clf.feature_names_in_) == ["x0", "x1", "x2", "x3"]
    with pytest.raises(ValueError, match="3 features, the model has 4"):
        clf.predict(X.to_numpy()[:, :3])


def test_d_separated_evidence_is_dropped_on_hand_made_structure():
    dag = DAG([("A", "action"), ("action", "B"), ("B", "D"), ("action", "F"), ("G", "F")])
    dag.add_node("E")
    # D only reaches the class through B; E is disconnected; G alone is blocked by the collider F
    assert relevant_evidence(dag, "action", ["A", "B", "D", "E"]) == ["A", "B"]
    assert relevant_evidence(dag, "action", ["G"]) == []
    # ... but observing the collider F opens the path action -> F <- G
    assert relevant_evidence(dag, "action", ["F", "G"]) == ["F", "G"]
    assert relevant_evidence(dag, "action", ["D"]) == ["D"]  # B unobserved: D is informative


def test_independent_noise_sensor_is_dropped(sensors4):
    X, y = sensors4
    noisy = X[["SD_front", "SD_left"]].copy()
    noisy["noise"] = np.random.default_rng(0).integers(0, 3, len(X))
    clf = BayesNetClassifier(structure="hill_climb").fit(noisy, y)
    assert "noise" not in clf.relevant_evidence_
    assert all("noise" not in edge for edge in clf.edges_)


def test_class_disconnected_from_all_evidence_gives_the_prior(sensors4):
    X, y = sensors4
    noise = np.random.default_rng(0).integers(0, 3, (len(X), 1))
    clf = BayesNetClassifier(structure="hill_climb").fit(noise, y)
    assert clf.relevant_evidence_ == [] and clf.posterior_table_.shape == (4,)
    counts = pd.Series(y).value_counts().reindex(clf.classes_).to_numpy()
    prior = (counts + 10 / 4) / (len(y) + 10)  # BDeu prior, equivalent sample size 10
    np.testing.assert_allclose(clf.predict_proba(noise[:3]), np.tile(prior, (3, 1)))
    assert set(clf.predict(noise)) == {"Move-Forward"}
    np.testing.assert_array_equal(clf.pgmpy_predict(noise[:20]), clf.predict(noise[:20]))
    round_trip = BayesNetClassifier.from_dict(json.loads(json.dumps(clf.to_dict())))
    np.testing.assert_array_equal(round_trip.predict_proba(noise), clf.predict_proba(noise))


def test_refuses_too_large_table(sensors4):
    X, y = sensors4
    with pytest.raises(ValueError, match=r"5,184 cells \(> max_table_cells=1,000\)"):
        BayesNetClassifier(structure="naive_bayes", max_table_cells=1000).fit(X, y)


def test_clone_and_cpt_sizes(sensors4):
    X, y = sensors4
    clf = BayesNetClassifier(structure="naive_bayes", evidence=["SD_front"], n_states=N_STATES)
    copy = clone(clf)
    assert copy.get_params() == clf.get_params() and not hasattr(copy, "classes_")
    copy.fit(X, y)
    assert copy.relevant_evidence_ == ["SD_front"] and copy.posterior_table_.shape == (6, 4)
    assert copy.cpt_sizes() == {"action": 3, **{s: 5 * 4 for s in SENSORS}}
    assert copy.edges_ == sorted(("action", s) for s in SENSORS)


def test_tan_structure_is_a_tree_plus_class_edges(sensors4):
    X, y = sensors4
    clf = BayesNetClassifier(structure="tan").fit(X, y)
    feature_edges = [e for e in clf.edges_ if e[0] != "action"]
    assert len(feature_edges) == len(SENSORS) - 1
    for sensor in SENSORS:
        parents = [u for u, v in clf.edges_ if v == sensor]
        assert "action" in parents and len(parents) <= 2


def test_cmi_and_spanning_tree_helpers():
    rng = np.random.default_rng(1)
    c = rng.integers(0, 2, 2000)
    a = rng.integers(0, 3, 2000)
    # I(A; A | C) = H(A | C); independent A, B give ~0
    p = pd.crosstab(c, a, normalize="index").to_numpy()
    h_a_given_c = -np.sum(np.bincount(c) / len(c) * np.sum(p * np.log(p), axis=1))
    assert conditional_mutual_information(a, a, c, 3, 3, 2) == pytest.approx(h_a_given_c)
    assert conditional_mutual_information(a, rng.integers(0, 3, 2000), c, 3, 3, 2) < 0.01
    weights = np.array([[0, 1, 5], [1, 0, 2], [5, 2, 0]], dtype=float)
    assert maximum_spanning_tree(weights) == [(0, 2), (2, 1)]


def test_hill_climb_structure_is_independent_of_hash_seed():
    # pgmpy iterates over a set of node pairs; with str node names the graph learned on the
    # first 12 of the 24 sensors differed between PYTHONHASHSEED 0 and 1 (measured; verified
    # that this test fails with str names). The classifier must not.
    paths = [str(Path(__file__).resolve().parents[2]), str(Path(__file__).resolve().parent)]
    code = (
        f"import json, sys\nsys.path[:0] = {paths!r}\n"
        "from test_bayesnet import load\n"
        "from pipeline.models.bayesnet import BayesNetClassifier\n"
        "X, y = load('sensor_readings_24.data')\n"
        "print(json.dumps(BayesNetClassifier().fit(X.iloc[:, :12], y).edges_))\n"
    )
    results = []
    for seed in ("0", "1"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
        results.append(json.loads(out.stdout.strip().splitlines()[-1]))
    assert results[0] == results[1]


def test_a_network_learned_on_the_same_rows_is_reused_exactly(sensors4):
    """Models that differ only in their evidence share the network learned on the same rows
    (validate's "without the back sensor"): the same table as a fit from scratch."""
    from pipeline.models import bayesnet

    X, y = sensors4
    train = X.iloc[:3000]
    bayesnet._FITTED.clear()
    full = BayesNetClassifier(n_states=N_STATES).fit(train, y[:3000])
    assert len(bayesnet._FITTED) == 1
    no_back = dict(n_states=N_STATES, evidence=["SD_front", "SD_left", "SD_right"])
    reused = BayesNetClassifier(**no_back).fit(train, y[:3000])
    assert len(bayesnet._FITTED) == 1  # a hit: nothing new learned
    bayesnet._FITTED.clear()
    fresh = BayesNetClassifier(**no_back).fit(train, y[:3000])
    assert reused.edges_ == fresh.edges_ == full.edges_
    assert reused.cpds_ == fresh.cpds_
    assert reused.relevant_evidence_ == fresh.relevant_evidence_
    np.testing.assert_array_equal(reused.posterior_table_, fresh.posterior_table_)
    np.testing.assert_array_equal(reused.predict_proba(X), fresh.predict_proba(X))
    # other rows, or another score: learned anew
    BayesNetClassifier(n_states=N_STATES).fit(X.iloc[:2999], y[:2999])
    BayesNetClassifier(n_states=N_STATES, score="bdeu").fit(train, y[:3000])
    assert len(bayesnet._FITTED) == 3
