"""Tests for pipeline.features.discretise on the real UCI wall-following logs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.model_selection import KFold, cross_val_score
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import Pipeline
from sklearn.tree import DecisionTreeClassifier
from sklearn.utils.estimator_checks import parametrize_with_checks

from pipeline.features.discretise import Discretiser

DATA = Path(__file__).resolve().parents[2] / "logs" / "uci"
SENSORS_4 = ["SD_front", "SD_left", "SD_right", "SD_back"]


@pytest.fixture(scope="module")
def four() -> pd.DataFrame:
    return pd.read_csv(DATA / "sensor_readings_4.data", header=None, names=[*SENSORS_4, "label"])


@pytest.fixture(scope="module")
def twenty_four() -> pd.DataFrame:
    names = [f"US{i}" for i in range(24)]
    return pd.read_csv(DATA / "sensor_readings_24.data", header=None, names=[*names, "label"])


def _labels(series: pd.Series) -> np.ndarray:
    return np.asarray(series.to_numpy(dtype=str))


def _naive_mdl(x: np.ndarray, y: np.ndarray) -> list[float]:
    """Fayyad & Irani's recursion written the slow, obvious way, as a reference."""

    def ent(labels: np.ndarray) -> float:
        _, counts = np.unique(labels, return_counts=True)
        p = counts / counts.sum()
        return float(-(p * np.log2(p)).sum())

    order = np.argsort(x, kind="stable")
    xs, ys = x[order], y[order]
    n = len(xs)
    best = None
    for i in range(1, n):
        if xs[i] == xs[i - 1]:
            continue
        weighted = (i * ent(ys[:i]) + (n - i) * ent(ys[i:])) / n
        if best is None or weighted < best[0]:
            best = (weighted, i)
    if best is None:
        return []
    weighted, i = best
    e, e1, e2 = ent(ys), ent(ys[:i]), ent(ys[i:])
    k, k1, k2 = len(set(ys)), len(set(ys[:i])), len(set(ys[i:]))
    delta = math.log2(3**k - 2) - (k * e - k1 * e1 - k2 * e2)
    if e - weighted <= (math.log2(n - 1) + delta) / n:
        return []
    cut = (xs[i - 1] + xs[i]) / 2
    return [*_naive_mdl(xs[:i], ys[:i]), cut, *_naive_mdl(xs[i:], ys[i:])]


# -- mdl -------------------------------------------------------------------------------------


def test_mdl_cuts_on_front_and_left_recover_the_exact_rule(four: pd.DataFrame) -> None:
    X = four[["SD_front", "SD_left"]]
    disc = Discretiser(method="mdl").fit(X, four["label"])  # Arrow-backed string labels
    codes = disc.transform(X)
    assert codes.dtype == np.int64 and codes.shape == (len(four), 2)
    assert list(disc.feature_names_in_) == ["SD_front", "SD_left"]
    assert disc.n_features_in_ == 2
    assert all(c.dtype == np.float64 for c in disc.cut_points_)
    y = _labels(four["label"])
    tree = DecisionTreeClassifier(random_state=0).fit(codes, y)
    assert tree.score(codes, y) >= 0.995
    # Sharp-Right-Turn is exactly "front below a gap": some cut must fall inside that gap.
    sharp = y == "Sharp-Right-Turn"
    gap_lo, gap_hi = four["SD_front"][sharp].max(), four["SD_front"][~sharp].min()
    assert gap_lo < gap_hi
    assert np.any((disc.cut_points_[0] > gap_lo) & (disc.cut_points_[0] < gap_hi))


def test_mdl_cut_points_are_midpoints_of_adjacent_distinct_values(four: pd.DataFrame) -> None:
    X = four[SENSORS_4]
    disc = Discretiser(method="mdl").fit(X, four["label"])
    for j, cuts in enumerate(disc.cut_points_):
        values = np.unique(X.iloc[:, j].to_numpy())
        midpoints = (values[:-1] + values[1:]) / 2
        assert np.all(np.isin(cuts, midpoints)), SENSORS_4[j]
        assert np.all(np.diff(cuts) > 0)
        assert 1 <= disc.n_bins_[j] <= 8
    np.testing.assert_array_equal(disc.n_bins_, [c.size + 1 for c in disc.cut_points_])


def test_mdl_on_pure_noise_gives_no_cuts() -> None:
    rng = np.random.default_rng(12345)
    X = np.round(rng.uniform(0.3, 5.0, size=(3000, 3)), 3)
    y = rng.choice(["Move-Forward", "Slight-Left-Turn", "Sharp-Right-Turn"], size=3000)
    disc = Discretiser(method="mdl").fit(X, y)
    assert [c.size for c in disc.cut_points_] == [0, 0, 0]
    np.testing.assert_array_equal(disc.n_bins_, [1, 1, 1])
    assert not disc.transform(X).any()
    assert disc.state_labels(0) == ["all"]


def test_mdl_hand_computed_cut() -> None:
    X = np.array([[1.0], [2.0], [3.0], [10.0], [11.0], [12.0]])
    disc = Discretiser(method="mdl").fit(X, ["a", "a", "a", "b", "b", "b"])
    # Gain 1 bit against an MDL threshold of (log2 5 + log2 7 - 2) / 6 = 0.52 bits.
    assert disc.cut_points_[0].tolist() == [6.5]
    np.testing.assert_array_equal(disc.transform(X)[:, 0], [0, 0, 0, 1, 1, 1])


def test_mdl_never_cuts_inside_tied_values_and_rejects_weak_cut() -> None:
    # The label changes inside the run of 2.0s; the only candidates are 1.5 and 2.5. The best,
    # 2.5, gains 0.459 bits but MDL asks for (log2 5 + log2 7 - (2 - 2 * 0.811)) / 6 = 0.79.
    X = np.array([[1.0], [2.0], [2.0], [2.0], [3.0], [3.0]])
    y = ["a", "a", "a", "b", "b", "b"]
    assert Discretiser(method="mdl").fit(X, y).cut_points_[0].size == 0
    # Three times the data at the same proportions makes the same cut worth its cost.
    disc = Discretiser(method="mdl").fit(np.repeat(X, 3, axis=0), np.repeat(y, 3))
    assert disc.cut_points_[0].tolist() == [2.5]


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_mdl_matches_naive_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = rng.integers(0, 60, size=(400, 2)) / 10.0  # heavy ties, like 3-decimal readings
    y = np.digitize(x[:, 0], [2.0, 4.1]).astype(str)
    noisy = rng.random(400) < 0.15
    y[noisy] = rng.choice(["0", "1", "2"], size=noisy.sum())
    disc = Discretiser(method="mdl", max_bins=10_000).fit(x, y)
    for j in range(2):
        np.testing.assert_array_equal(disc.cut_points_[j], _naive_mdl(x[:, j], y))
    assert disc.cut_points_[0].size >= 2  # the signal column is really cut


def test_mdl_max_bins_keeps_the_strongest_splits(four: pd.DataFrame) -> None:
    X = four[SENSORS_4]
    full = Discretiser(method="mdl", max_bins=10_000).fit(X, four["label"])
    capped = Discretiser(method="mdl", max_bins=3).fit(X, four["label"])
    assert (full.n_bins_ > 3).all()  # the cap really binds on this data
    np.testing.assert_array_equal(capped.n_bins_, [3, 3, 3, 3])
    for c, f in zip(capped.cut_points_, full.cut_points_, strict=True):
        assert np.isin(c, f).all()  # best-first expands the same recursion tree


def test_mdl_cap_prefers_the_split_that_explains_more_samples() -> None:
    # After the root cut at 2.495, two intervals have accepted splits: 200 samples at 80/20
    # purity (0.28 bit each, 56 bits in all) and 20 samples split purely (1 bit each, 20 bits).
    x = np.r_[np.arange(200) / 100, 3 + np.arange(20) / 100].reshape(-1, 1)
    y = np.array(["a"] * 100 + ["b"] * 100 + ["c"] * 10 + ["d"] * 10)
    y[0:100:5] = "b"
    y[100:200:5] = "a"
    assert Discretiser(method="mdl", max_bins=10_000).fit(x, y).cut_points_[0].size == 3
    for max_bins, expected in ((2, [2.495]), (3, [1.005, 2.495])):
        cuts = Discretiser(method="mdl", max_bins=max_bins).fit(x, y).cut_points_[0]
        np.testing.assert_allclose(cuts, expected, rtol=0, atol=1e-12)


def test_mdl_fits_all_24_sensors(twenty_four: pd.DataFrame) -> None:
    # Its speed is measured by `make bench` (bench/bench_discretise.py), not here.
    X, y = twenty_four.iloc[:, :24], twenty_four["label"]
    disc = Discretiser(method="mdl").fit(X, y)
    assert disc.n_features_in_ == 24
    assert all(c.size >= 1 for c in disc.cut_points_)  # every sonar says something of the action


# -- tree, quantile, fixed -------------------------------------------------------------------


def test_tree_cuts_are_the_thresholds_of_a_one_feature_tree(four: pd.DataFrame) -> None:
    y = _labels(four["label"])
    disc = Discretiser(method="tree", max_bins=5, min_samples_leaf=20).fit(four[SENSORS_4], y)
    for j, name in enumerate(SENSORS_4):
        x = four[[name]].to_numpy()
        tree = DecisionTreeClassifier(max_leaf_nodes=5, min_samples_leaf=20, random_state=0)
        tree.fit(x, y)
        internal = tree.tree_.feature >= 0
        np.testing.assert_array_equal(disc.cut_points_[j], np.sort(tree.tree_.threshold[internal]))
        # Codes and tree leaves are the same partition of the rows.
        codes = disc.transform(four[SENSORS_4])[:, j]
        pairs = set(zip(codes.tolist(), tree.apply(x).tolist(), strict=True))
        assert len(pairs) == disc.n_bins_[j] == tree.get_n_leaves()


def test_quantile_bins_hold_roughly_equal_counts(four: pd.DataFrame) -> None:
    disc = Discretiser(method="quantile", n_bins=4).fit(four[SENSORS_4])  # no y needed
    codes = disc.transform(four[SENSORS_4])
    np.testing.assert_array_equal(disc.n_bins_, [4, 4, 4, 4])
    for j in range(4):
        counts = np.bincount(codes[:, j], minlength=4)
        assert np.all(np.abs(counts - len(four) / 4) < 0.05 * len(four)), counts


def test_quantile_drops_duplicate_and_empty_edges() -> None:
    # 70 % of the readings tie at 5.0 m ("no echo"): most quantiles coincide.
    x = np.r_[np.linspace(0.4, 2.0, 30), np.full(70, 5.0)].reshape(-1, 1)
    disc = Discretiser(method="quantile", n_bins=5).fit(x)
    cuts = disc.cut_points_[0]
    assert np.all(np.diff(cuts) > 0)
    counts = np.bincount(disc.transform(x)[:, 0])
    assert counts.size == disc.n_bins_[0] and (counts > 0).all()
    # A constant column gets a single state rather than an empty lower bin.
    const = Discretiser(method="quantile").fit(np.full((10, 1), 5.0))
    assert const.cut_points_[0].size == 0


def test_fixed_thresholds_give_exact_codes() -> None:
    X = pd.DataFrame(
        {"SD_front": [0.0, 0.899, 0.9, 1.2, 5.0], "SD_left": [0.3, 0.49, 0.495, 0.9, 0.95]}
    )
    by_name = Discretiser(method="fixed", thresholds={"SD_left": [0.495, 0.9], "SD_front": [0.9]})
    codes = by_name.fit(X).transform(X)  # a cut equal to a reading sends it to the upper bin
    np.testing.assert_array_equal(codes[:, 0], [0, 0, 1, 1, 1])
    np.testing.assert_array_equal(codes[:, 1], [0, 0, 1, 2, 2])
    by_position = Discretiser(method="fixed", thresholds=[[0.9], [0.495, 0.9]]).fit(X.to_numpy())
    np.testing.assert_array_equal(by_position.transform(X.to_numpy()), codes)


@pytest.mark.parametrize(
    ("thresholds", "message"),
    [
        (
            {"SD_front": [1.0, 0.5], "SD_left": []},
            r"'SD_front'.*strictly increasing.*\[1\.0, 0\.5\]",
        ),
        ({"SD_front": [0.5, 0.5], "SD_left": []}, r"strictly increasing.*\[0\.5, 0\.5\]"),
        ({"SD_front": [0.5, float("nan")], "SD_left": []}, r"'SD_front'.*finite"),
        ({"SD_front": [0.5]}, r"missing \['SD_left'\]"),
        ({"SD_front": [0.5], "SD_left": [], "SD_lfet": []}, r"unknown \['SD_lfet'\]"),
        ([[0.5]], r"1 lists but X has 2 columns"),
    ],
)
def test_fixed_rejects_bad_thresholds(thresholds: object, message: str) -> None:
    X = pd.DataFrame({"SD_front": [1.0, 2.0], "SD_left": [1.0, 2.0]})
    disc = Discretiser(method="fixed", thresholds=thresholds)  # __init__ must not validate
    with pytest.raises(ValueError, match=message):
        disc.fit(X)


# -- contract: persistence, sklearn integration, errors --------------------------------------


@pytest.mark.parametrize("method", ["mdl", "tree", "quantile", "fixed"])
def test_json_round_trip_gives_identical_transform(four: pd.DataFrame, method: str) -> None:
    X = four[SENSORS_4]
    thresholds = {name: [0.5, 1.0, 4.99] for name in SENSORS_4} if method == "fixed" else None
    disc = Discretiser(method=method, thresholds=thresholds).fit(X, four["label"])
    restored = Discretiser.from_dict(json.loads(json.dumps(disc.to_dict())))
    np.testing.assert_array_equal(restored.transform(X), disc.transform(X))
    for a, b in zip(restored.cut_points_, disc.cut_points_, strict=True):
        np.testing.assert_array_equal(a, b)  # bit-exact, not just the same codes here
    np.testing.assert_array_equal(restored.n_bins_, disc.n_bins_)
    assert restored.get_params() == disc.get_params()
    with pytest.raises(ValueError, match="feature names"):
        restored.transform(X[SENSORS_4[::-1]])


def test_clone_and_pipeline(four: pd.DataFrame) -> None:
    disc = Discretiser(method="tree", max_bins=4, min_samples_leaf=10)
    copy = clone(disc)
    assert copy.get_params() == disc.get_params()
    with pytest.raises(NotFittedError):
        copy.transform(four[SENSORS_4])
    pipe = Pipeline([("states", Discretiser()), ("knn", KNeighborsClassifier(n_neighbors=5))])
    pipe.set_params(states__method="mdl", states__max_bins=6)
    # KFold without shuffling keeps time blocks; the discretiser is refitted on each train fold.
    scores = cross_val_score(pipe, four[["SD_front", "SD_left"]], four["label"], cv=KFold(5))
    assert scores.min() > 0.95, scores
    pipe.fit(four[SENSORS_4], four["label"])
    assert pipe.named_steps["states"].max_bins == 6
    assert (pipe.named_steps["states"].n_bins_ <= 6).all()
    np.testing.assert_array_equal(pipe[:-1].get_feature_names_out(), SENSORS_4)


@pytest.mark.parametrize(("bad", "message"), [(np.nan, "nan"), (np.inf, "inf"), (-0.2, "-0.2")])
@pytest.mark.parametrize("stage", ["fit", "transform"])
def test_bad_readings_name_column_and_row(
    four: pd.DataFrame, bad: float, message: str, stage: str
) -> None:
    X = four[SENSORS_4].iloc[:50].copy()
    broken = X.copy()
    broken.iloc[3, 1] = bad
    disc = Discretiser(method="quantile")
    if stage == "transform":
        disc.fit(X)
    with pytest.raises(ValueError, match=rf"column 'SD_left' \(index 1\) has {message}.* row 3"):
        disc.fit(broken) if stage == "fit" else disc.transform(broken)


def test_transform_before_fit_raises_not_fitted(four: pd.DataFrame) -> None:
    with pytest.raises(NotFittedError):
        Discretiser().transform(four[SENSORS_4])
    with pytest.raises(NotFittedError):
        Discretiser().state_labels(0)


def test_transform_rejects_wrong_column_count(four: pd.DataFrame) -> None:
    disc = Discretiser(method="quantile").fit(four[SENSORS_4].to_numpy())
    with pytest.raises(ValueError, match="X has 3 features, but Discretiser is expecting 4"):
        disc.transform(four[SENSORS_4[:3]].to_numpy())


@pytest.mark.parametrize(
    ("params", "y", "message"),
    [
        ({"method": "kmeans"}, None, r"method must be one of .*'kmeans'"),
        ({"max_bins": 1}, "ok", r"max_bins must be an integer >= 2, got 1"),
        ({"n_bins": 2.5, "method": "quantile"}, None, r"n_bins .* got 2\.5"),
        ({"method": "fixed"}, None, r"needs thresholds"),
        ({"method": "mdl"}, None, r"requires y to be passed"),
        ({"method": "tree"}, "short", r"y has 3 labels but X has 10 rows"),
    ],
)
def test_fit_validates_parameters_and_labels(params: dict, y: object, message: str) -> None:
    X = np.linspace(0.4, 5.0, 20).reshape(10, 2)
    labels = {"ok": np.array(list("ababababab")), "short": pd.Series(list("abc")), None: None}[y]
    disc = Discretiser(**params)
    assert disc.get_params()["method"] == params.get("method", "mdl")
    with pytest.raises(ValueError, match=message):
        disc.fit(X, labels)


def test_state_labels_text() -> None:
    X = pd.DataFrame({"SD_front": [0.5, 1.0, 2.0], "SD_left": [1.0, 1.0, 1.0]})
    disc = Discretiser(
        method="fixed", thresholds={"SD_front": [0.875, 1.62], "SD_left": [1.6204, 1.6246]}
    ).fit(X)
    assert disc.state_labels(0) == ["<0.875", "0.875-1.62", ">=1.62"]
    # Close cuts get more digits rather than two identical labels.
    assert disc.state_labels(1) == ["<1.62", "1.62-1.625", ">=1.625"]


@parametrize_with_checks(
    [Discretiser(method="mdl"), Discretiser(method="tree"), Discretiser(method="quantile")]
)
def test_sklearn_estimator_checks(estimator: Discretiser, check) -> None:
    check(estimator)
