"""Tests for the k-th set nearest-neighbour classifier, on hand-made cases and the UCI logs."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.model_selection import KFold, cross_val_score
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.estimator_checks import parametrize_with_checks

from pipeline.models.kth_set_knn import KthSetKNN

UCI = Path(__file__).resolve().parents[2] / "logs" / "uci"
BLOCKED = KFold(10, shuffle=False)  # contiguous blocks in time order: no neighbour leakage


def load_uci(name: str) -> tuple[np.ndarray, np.ndarray]:
    df = pd.read_csv(UCI / name, header=None)
    return df.iloc[:, :-1].to_numpy(dtype=np.float64), df.iloc[:, -1].to_numpy(dtype=str)


@pytest.fixture(scope="module")
def uci4() -> tuple[np.ndarray, np.ndarray]:
    return load_uci("sensor_readings_4.data")


def reference_predict(
    X_train: np.ndarray, y_train: np.ndarray, X_query: np.ndarray, n_sets: int, tie_step: int
) -> tuple[np.ndarray, np.ndarray]:
    """Slow, obviously-correct version: one query at a time, sets from sorted unique distances.

    Meant for integer features, where distances are exact and no tolerance is needed.
    """
    classes = np.unique(y_train)
    labels, shares = [], []
    for q in X_query:
        d2 = ((X_train - q) ** 2).sum(axis=1)
        distinct = np.unique(d2)
        s = n_sets
        while True:
            s = min(s, len(distinct))
            votes = y_train[d2 <= distinct[s - 1]]
            counts = np.array([(votes == c).sum() for c in classes])
            if (counts == counts.max()).sum() == 1 or s == len(distinct):
                break
            s += tie_step
        labels.append(classes[np.argmax(counts)])
        shares.append(counts / counts.sum())
    return np.array(labels), np.array(shares)


# ------------------------------------------------------------------ hand-made cases
def test_first_set_holds_all_equidistant_samples_unlike_plain_1nn() -> None:
    # Three samples at distance 1 from the origin (a, b, b), three at distance 3 (all a).
    X = np.array([[1, 0], [0, 1], [-1, 0], [3, 0], [0, 3], [0, -3]], dtype=float)
    y = np.array(["a", "b", "b", "a", "a", "a"])
    origin = np.zeros((1, 2))

    # Plain 1-NN keeps one of the three equidistant samples (the first by index here).
    assert KNeighborsClassifier(n_neighbors=1).fit(X, y).predict(origin)[0] == "a"

    first = KthSetKNN(n_sets=1).fit(X, y)
    assert first.predict(origin)[0] == "b"
    np.testing.assert_allclose(first.predict_proba(origin), [[1 / 3, 2 / 3]])
    assert sorted(first.kneighbors_sets(origin)[0]) == [0, 1, 2]

    two = KthSetKNN(n_sets=2).fit(X, y)
    assert two.predict(origin)[0] == "a"
    np.testing.assert_allclose(two.predict_proba(origin), [[4 / 6, 2 / 6]])
    assert sorted(two.kneighbors_sets(origin)[0]) == [0, 1, 2, 3, 4, 5]


def test_tie_is_broken_by_growing_the_neighbourhood() -> None:
    # 1-D: a at +1 and b at -1 tie for the first set; b at +2 forms the second set.
    X = np.array([[1.0], [-1.0], [2.0]])
    y = np.array(["a", "b", "b"])
    model = KthSetKNN().fit(X, y)
    assert model.predict([[0.0]])[0] == "b"
    np.testing.assert_allclose(model.predict_proba([[0.0]]), [[1 / 3, 2 / 3]])
    assert list(model.kneighbors_sets([[0.0]])[0]) == [0, 1, 2]

    # Without the second set the same vote stays tied and falls back to classes_ order: "a".
    tied = KthSetKNN().fit(X[:2], y[:2])
    np.testing.assert_allclose(tied.predict_proba([[0.0]]), [[0.5, 0.5]])
    assert tied.predict([[0.0]])[0] == "a"


def test_tie_step_sets_how_many_sets_are_added_per_tie() -> None:
    # Distances from 0: 1 (a), 1 (b), 2 (a), 3 (b), 3.5 (b).
    X = np.array([[1.0], [-1.0], [2.0], [3.0], [3.5]])
    y = np.array(["a", "b", "a", "b", "b"])
    # tie_step=1: sets {1} tie 1:1, sets {1, 2} give a 2:1.
    assert KthSetKNN(tie_step=1).fit(X, y).predict([[0.0]])[0] == "a"
    # tie_step=2: sets {1, 2, 3} tie 2:2, then all five sets give b 3:2.
    model = KthSetKNN(tie_step=2).fit(X, y)
    assert model.predict([[0.0]])[0] == "b"
    np.testing.assert_allclose(model.predict_proba([[0.0]]), [[2 / 5, 3 / 5]])


def test_unbreakable_tie_goes_to_first_class_in_sorted_order() -> None:
    # "z" comes first in the training data, "y" first in classes_: classes_ order must win.
    model = KthSetKNN().fit(np.array([[1.0], [-1.0]]), np.array(["z", "y"]))
    assert list(model.classes_) == ["y", "z"]
    assert model.predict([[0.0]])[0] == "y"


def test_distance_tolerance_merges_float_rounding_of_equal_millimetre_gaps() -> None:
    # 1.688 is exactly 1 mm from 1.687 and 1.689, but the float distances differ in the 13th
    # digit (1.688 - 1.687 = 0.00099999999999989, 1.689 - 1.688 = 0.00100000000000011).
    X = np.array([[1.687], [1.689], [1.690]])
    y = np.array(["a", "b", "b"])
    query = [[1.688]]
    assert (1.688 - 1.687) != (1.689 - 1.688)

    tolerant = KthSetKNN().fit(X, y)  # 1.687 and 1.689 tie, 1.690 breaks the tie for b
    assert tolerant.predict(query)[0] == "b"
    assert sorted(tolerant.kneighbors_sets(query)[0]) == [0, 1, 2]

    exact = KthSetKNN(distance_tol=0.0).fit(X, y)  # float rounding makes 1.687 "nearer"
    assert exact.predict(query)[0] == "a"
    assert list(exact.kneighbors_sets(query)[0]) == [0]


# ------------------------------------------------------------- agreement with references
def test_matches_slow_reference_on_discretised_real_data(uci4) -> None:
    X, y = uci4
    Xd = np.floor(X / 0.5)  # 0.5 m bins: 181 distinct rows, so ties at every distance
    train, query = slice(0, 4911), slice(4911, 5456, 3)
    for n_sets, tie_step in [(1, 1), (2, 1), (3, 2)]:
        model = KthSetKNN(n_sets=n_sets, tie_step=tie_step).fit(Xd[train], y[train])
        labels, shares = reference_predict(Xd[train], y[train], Xd[query], n_sets, tie_step)
        np.testing.assert_array_equal(model.predict(Xd[query]), labels)
        np.testing.assert_allclose(model.predict_proba(Xd[query]), shares, rtol=0, atol=1e-12)


def test_first_sets_on_real_readings_equal_exact_integer_millimetre_sets() -> None:
    # Readings have 3 decimals, so in integer millimetres every distance is exact: the float
    # model (metres, tolerance) must find exactly the same first sets, ties included.
    X, y = load_uci("sensor_readings_2.data")
    mm = np.rint(X * 1000).astype(np.int64)
    train, query = slice(0, 4911), slice(4911, None)
    sets = KthSetKNN().fit(X[train], y[train]).kneighbors_sets(X[query])
    d2 = ((mm[query][:, None, :] - mm[train][None, :, :]) ** 2).sum(axis=2)
    exact = [np.flatnonzero(row == row.min()) for row in d2]
    assert sum(len(s) > 1 for s in exact) >= 10  # the check is about ties, so ties must exist
    for got, want in zip(sets, exact, strict=True):
        np.testing.assert_array_equal(np.sort(got), want)


def test_equals_sklearn_1nn_on_continuous_data_without_ties() -> None:
    rng = np.random.default_rng(7)
    X_train, X_query = rng.normal(size=(300, 5)), rng.normal(size=(200, 5))
    y_train = rng.integers(0, 3, size=300)  # integer labels must stay integers
    ours = KthSetKNN(n_sets=1).fit(X_train, y_train)
    sk = KNeighborsClassifier(n_neighbors=1).fit(X_train, y_train)
    np.testing.assert_array_equal(ours.predict(X_query), sk.predict(X_query))
    assert ours.predict(X_query).dtype.kind == "i"
    nearest = sk.kneighbors(X_query, return_distance=False)[:, 0]
    assert [list(s) for s in ours.kneighbors_sets(X_query)] == [[i] for i in nearest]


def test_equals_sklearn_3nn_with_two_classes_and_no_ties() -> None:
    # Without distance ties the first 3 sets are the 3 nearest samples; 2 classes: no vote ties.
    rng = np.random.default_rng(11)
    X_train, X_query = rng.uniform(size=(400, 3)), rng.uniform(size=(150, 3))
    y_train = np.where(X_train.sum(axis=1) + rng.normal(0, 0.3, 400) > 1.5, "hi", "lo")
    ours = KthSetKNN(n_sets=3).fit(X_train, y_train)
    sk = KNeighborsClassifier(n_neighbors=3).fit(X_train, y_train)
    np.testing.assert_array_equal(ours.predict(X_query), sk.predict(X_query))
    np.testing.assert_allclose(ours.predict_proba(X_query), sk.predict_proba(X_query))


# --------------------------------------------------------------------- real-data checks
def test_chunk_size_does_not_change_results(uci4) -> None:
    # Tie growing works on rows of a chunk; chunk edges must not leak or drop rows.
    X, y = uci4
    Xd = np.floor(X / 0.5)
    queries = Xd[4000:4300]
    expected = KthSetKNN(chunk_size=10_000).fit(Xd[:4000], y[:4000]).predict_proba(queries)
    for chunk_size in (None, 1, 7, 64):
        model = KthSetKNN(chunk_size=chunk_size).fit(Xd[:4000], y[:4000])
        np.testing.assert_array_equal(model.predict_proba(queries), expected)


def test_blocked_cv_accuracy_on_four_sensor_log(uci4) -> None:
    X, y = uci4
    # Measured 0.9461 (raw) and 0.9527 (standardised) with these folds.
    assert cross_val_score(KthSetKNN(), X, y, cv=BLOCKED).mean() >= 0.94
    scaled = make_pipeline(StandardScaler(), KthSetKNN())
    assert cross_val_score(scaled, X, y, cv=BLOCKED).mean() >= 0.945


def test_sets_beat_plain_1nn_when_features_are_coarsely_discretised(uci4) -> None:
    # 1 m bins: nearly every query has many samples at its nearest distance. Measured: k-th
    # set 0.8011, sklearn 1-NN (keeps an arbitrary one of them) 0.6208.
    X, y = uci4
    Xd = np.floor(X)
    ours = cross_val_score(KthSetKNN(), Xd, y, cv=BLOCKED).mean()
    plain = cross_val_score(KNeighborsClassifier(n_neighbors=1), Xd, y, cv=BLOCKED).mean()
    assert ours >= 0.79
    assert ours - plain >= 0.1


def test_predict_proba_rows_sum_to_one_and_agree_with_predict_and_sets(uci4) -> None:
    X, y = uci4
    Xd = np.floor(X / 0.25)  # ties so that neighbourhoods hold several samples
    model = KthSetKNN(n_sets=2).fit(Xd[:4000], y[:4000])
    proba = model.predict_proba(Xd[4000:])
    assert proba.shape == (1456, 4)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    np.testing.assert_array_equal(model.predict(Xd[4000:]), model.classes_[proba.argmax(axis=1)])
    sets = model.kneighbors_sets(Xd[4000:])
    assert max(len(s) for s in sets) > 1
    for row, members in zip(proba, sets, strict=True):
        votes = model.y_fit_[members]
        np.testing.assert_allclose(row, [(votes == c).mean() for c in model.classes_])


def test_balance_gives_equal_class_counts_and_is_deterministic_per_seed(uci4) -> None:
    X, y = uci4
    a = KthSetKNN(balance=True, random_state=3).fit(X, y)
    assert list(a.class_counts_) == [328, 328, 328, 328]  # Slight-Left-Turn has 328 samples
    assert a.n_samples_fit_ == 4 * 328 == len(a.X_fit_) == len(a.y_fit_)
    assert [int((a.y_fit_ == c).sum()) for c in a.classes_] == [328] * 4

    b = KthSetKNN(balance=True, random_state=3).fit(X, y)
    np.testing.assert_array_equal(a.X_fit_, b.X_fit_)
    np.testing.assert_array_equal(a.predict(X[:200]), b.predict(X[:200]))
    c = KthSetKNN(balance=True, random_state=4).fit(X, y)
    assert not np.array_equal(a.X_fit_, c.X_fit_)

    unbalanced = KthSetKNN().fit(X, y)
    assert unbalanced.n_samples_fit_ == 5456
    assert list(unbalanced.class_counts_) == [2205, 2097, 328, 826]  # sorted class order


def test_accepts_pandas_frames_and_arrow_string_labels(tmp_path) -> None:
    df = pd.read_csv(UCI / "sensor_readings_4.data", header=None)
    X = df.iloc[:, :-1].set_axis(["front", "left", "right", "back"], axis=1)
    y = df.iloc[:, -1]
    assert not isinstance(y.dtype, np.dtype)  # pandas 3: Arrow-backed strings
    model = KthSetKNN().fit(X.iloc[:5000], y.iloc[:5000])
    assert isinstance(model.classes_, np.ndarray) and model.classes_.dtype.kind == "U"
    assert list(model.feature_names_in_) == ["front", "left", "right", "back"]
    pred = model.predict(X.iloc[5000:])
    assert (pred == y.iloc[5000:].to_numpy(dtype=str)).mean() > 0.9

    loaded = KthSetKNN.from_npz(model.to_npz(tmp_path / "named.npz"))
    assert list(loaded.feature_names_in_) == ["front", "left", "right", "back"]
    np.testing.assert_array_equal(loaded.predict(X.iloc[5000:]), pred)


# ------------------------------------------------------- sklearn integration, persistence
def test_npz_round_trip_gives_identical_predictions(uci4, tmp_path) -> None:
    X, y = uci4
    model = KthSetKNN(n_sets=2, tie_step=2, balance=True, random_state=5).fit(X[:4500], y[:4500])
    path = model.to_npz(tmp_path / "model.bin")  # written exactly where asked, no suffix added
    assert path == tmp_path / "model.bin" and path.exists()
    with np.load(path, allow_pickle=False) as data:
        assert "X_fit" in data and "params_json" in data

    loaded = KthSetKNN.from_npz(path)
    assert loaded.get_params() == model.get_params()
    np.testing.assert_array_equal(loaded.classes_, model.classes_)
    np.testing.assert_array_equal(loaded.class_counts_, model.class_counts_)
    assert loaded.n_samples_fit_ == model.n_samples_fit_
    np.testing.assert_array_equal(loaded.predict(X[4500:]), model.predict(X[4500:]))
    np.testing.assert_array_equal(loaded.predict_proba(X[4500:]), model.predict_proba(X[4500:]))


def test_clone_and_pipeline_with_scaler(uci4) -> None:
    X, y = uci4
    model = KthSetKNN(n_sets=2, balance=True).fit(X[:1000], y[:1000])
    copy = clone(model)
    assert copy.get_params() == model.get_params()
    assert not hasattr(copy, "X_fit_")

    pipe = make_pipeline(StandardScaler(), KthSetKNN()).fit(X[:4500], y[:4500])
    scaler = StandardScaler().fit(X[:4500])
    manual = KthSetKNN().fit(scaler.transform(X[:4500]), y[:4500])
    np.testing.assert_array_equal(
        pipe.predict(X[4500:]), manual.predict(scaler.transform(X[4500:]))
    )


def test_clear_errors_for_bad_inputs_and_parameters(uci4) -> None:
    X, y = uci4
    model = KthSetKNN().fit(X[:500], y[:500])
    with pytest.raises(ValueError, match="X has 3 features, but KthSetKNN is expecting 4"):
        model.predict(X[:5, :3])
    with pytest.raises(ValueError, match="X has 3 features, but KthSetKNN is expecting 4"):
        model.kneighbors_sets(X[:5, :3])
    bad = X[:10].copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        model.predict(bad)
    with pytest.raises(ValueError, match="NaN"):
        KthSetKNN().fit(bad, y[:10])
    with pytest.raises(ValueError, match="n_sets must be an integer >= 1, got 0"):
        KthSetKNN(n_sets=0).fit(X[:10], y[:10])
    with pytest.raises(ValueError, match="tie_step must be an integer >= 1, got 0"):
        KthSetKNN(tie_step=0).fit(X[:10], y[:10])
    with pytest.raises(ValueError, match="distance_tol must be a finite number >= 0"):
        KthSetKNN(distance_tol=-1e-9).fit(X[:10], y[:10])
    with pytest.raises(ValueError, match="Unknown label type"):
        KthSetKNN().fit(X[:10], np.linspace(0, 1, 10))  # continuous targets
    with pytest.raises(NotFittedError):
        KthSetKNN().predict(X[:5])


@parametrize_with_checks([KthSetKNN(), KthSetKNN(n_sets=2, balance=True)])
def test_sklearn_estimator_checks(estimator, check) -> None:
    check(estimator)


@pytest.mark.parametrize("n_features", [2, 4, 24])
def test_compiled_distances_are_numpys_bit_for_bit(n_features) -> None:
    """The compiled kernel does numpy's float64 operations in numpy's order: equal bits on
    millimetre readings (where sets are decided) and on arbitrary floats (where a fused
    multiply-add or a reordered sum would show in the last bit)."""
    from pipeline.models.kth_set_knn import _squared_distances, _squared_distances_numpy

    rng = np.random.default_rng(n_features)
    for queries, train in (
        (np.round(rng.uniform(0.3, 5.0, (40, n_features)), 3),
         np.round(rng.uniform(0.3, 5.0, (n_features, 3000)), 3)),
        (rng.normal(size=(40, n_features)), rng.normal(size=(n_features, 3000)) * 1e3),
    ):
        fast, reference = _squared_distances(queries, train), _squared_distances_numpy(queries,
                                                                                     train)
        assert fast.dtype == reference.dtype and np.array_equal(fast, reference)
