"""Tests for pipeline.evaluation.splits: the four validation protocols' train/test indices."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.evaluation.splits import (
    PROTOCOLS,
    blocked_kfold,
    dynamic_splits,
    make_splits,
    static_splits,
    stratified_kfold,
)

ACTIONS = np.array(["Move-Forward", "Slight-Right-Turn", "Sharp-Right-Turn", "Slight-Left-Turn"])


@pytest.fixture(scope="module")
def y() -> np.ndarray:
    """Imbalanced labels (roughly the UCI class shares), an awkward number of samples."""
    rng = np.random.default_rng(42)
    return ACTIONS[rng.choice(4, size=997, p=[0.40, 0.15, 0.39, 0.06])]


def assert_partition(tests: list[np.ndarray], n: int) -> None:
    """The test sets are disjoint and together hold every index exactly once."""
    joined = np.concatenate(tests)
    assert len(joined) == n
    np.testing.assert_array_equal(np.sort(joined), np.arange(n))


def assert_sorted_unique(indices: np.ndarray) -> None:
    assert indices.dtype.kind == "i"
    assert np.all(np.diff(indices) > 0)


# --- blocked k-fold ----------------------------------------------------------------------------


@pytest.mark.parametrize(("n", "n_folds", "gap"), [(103, 10, 3), (5456, 10, 9), (20, 4, 0),
                                                    (10, 10, 2), (50, 3, 40)])
def test_blocked_kfold(n, n_folds, gap):
    splits = list(blocked_kfold(n, n_folds=n_folds, gap=gap))
    assert len(splits) == n_folds
    tests = [test for _, test in splits]
    assert_partition(tests, n)
    sizes = [len(t) for t in tests]
    assert max(sizes) - min(sizes) <= 1  # balanced folds
    previous_stop = 0
    for train, test in splits:
        assert_sorted_unique(train)
        start, stop = int(test[0]), int(test[-1]) + 1
        assert start == previous_stop  # folds follow each other in time order
        previous_stop = stop
        np.testing.assert_array_equal(test, np.arange(start, stop))  # contiguous
        assert np.intersect1d(train, test).size == 0
        # Training is everything except the block and exactly `gap` samples either side
        # (fewer at the ends of the log).
        dropped = np.setdiff1d(np.arange(n), np.concatenate([train, test]))
        expected = np.r_[max(0, start - gap):start, stop:min(n, stop + gap)]
        np.testing.assert_array_equal(dropped, expected)
        assert len(train) == n - len(test) - len(expected)


def test_blocked_kfold_boundary_folds():
    n, gap = 100, 4
    splits = list(blocked_kfold(n, n_folds=10, gap=gap))
    first_train, first_test = splits[0]
    np.testing.assert_array_equal(first_test, np.arange(0, 10))
    np.testing.assert_array_equal(first_train, np.arange(10 + gap, n))
    last_train, last_test = splits[-1]
    np.testing.assert_array_equal(last_test, np.arange(90, 100))
    np.testing.assert_array_equal(last_train, np.arange(0, 90 - gap))
    middle_train, middle_test = splits[4]
    np.testing.assert_array_equal(middle_test, np.arange(40, 50))
    np.testing.assert_array_equal(middle_train, np.r_[0:40 - gap, 50 + gap:n])


def test_blocked_kfold_without_gap_trains_on_the_rest():
    for train, test in blocked_kfold(37, n_folds=5, gap=0):
        np.testing.assert_array_equal(np.sort(np.r_[train, test]), np.arange(37))


@pytest.mark.parametrize(("n", "n_folds", "gap"), [(10, 10, -1), (9, 10, 0), (10, 1, 0),
                                                    (0, 10, 0)])
def test_blocked_kfold_rejects_bad_arguments(n, n_folds, gap):
    with pytest.raises(ValueError):
        list(blocked_kfold(n, n_folds=n_folds, gap=gap))


# --- stratified k-fold -------------------------------------------------------------------------


def test_stratified_kfold_keeps_class_proportions(y):
    splits = list(stratified_kfold(y, seed=0))
    assert len(splits) == 10
    assert_partition([test for _, test in splits], len(y))
    classes, totals = np.unique(y, return_counts=True)
    for train, test in splits:
        assert np.intersect1d(train, test).size == 0
        assert len(train) + len(test) == len(y)
        for label, total in zip(classes, totals, strict=True):
            in_fold = int(np.sum(y[test] == label))
            assert abs(in_fold - total / 10) < 1, (label, in_fold, total)


def test_stratified_kfold_is_shuffled(y):
    _, test = next(stratified_kfold(y, seed=0))
    assert np.any(np.diff(test) > 1)  # not a contiguous block: it mixes the whole log


# --- the original study's protocols ------------------------------------------------------------


def test_static_splits(y):
    n = len(y)
    splits = list(static_splits(n, np.random.default_rng(0)))
    assert len(splits) == 3
    assert_partition([train for train, _ in splits], n)  # the 3 partitions
    for train, test in splits:
        assert_sorted_unique(train)
        assert_sorted_unique(test)
        assert len(test) == 5
        assert np.isin(test, train).all()  # tested on its own training samples
        assert len(train) in (n // 3, n // 3 + 1)


def test_dynamic_splits(y):
    n = len(y)
    splits = list(dynamic_splits(n, np.random.default_rng(0)))
    assert len(splits) == 3
    held_out = [np.setdiff1d(np.arange(n), train) for train, _ in splits]
    assert_partition(held_out, n)  # the 3 folds
    for (train, test), fold in zip(splits, held_out, strict=True):
        assert_sorted_unique(train)
        assert_sorted_unique(test)
        assert len(test) == 5
        assert np.intersect1d(train, test).size == 0  # never seen in training
        assert np.isin(test, fold).all()


def test_small_log_tests_what_there_is():
    for train, test in static_splits(7, np.random.default_rng(0)):
        assert len(test) == len(train) <= 3  # fewer than 5 samples per partition
    for train, test in dynamic_splits(7, np.random.default_rng(0)):
        assert np.intersect1d(train, test).size == 0 and 1 < len(test) <= 3


# --- make_splits -------------------------------------------------------------------------------


def same(a: list, b: list) -> bool:
    return len(a) == len(b) and all(
        np.array_equal(ta, tb) and np.array_equal(sa, sb) for (ta, sa), (tb, sb) in zip(a, b,
                                                                                       strict=True)
    )


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_make_splits_deterministic_for_a_seed(y, protocol):
    assert same(make_splits(protocol, y, seed=3, blocked_gap=9),
                make_splits(protocol, y, seed=3, blocked_gap=9))


@pytest.mark.parametrize("protocol", ["static", "dynamic", "stratified_10fold"])
def test_make_splits_differs_between_seeds(y, protocol):
    assert not same(make_splits(protocol, y, seed=0), make_splits(protocol, y, seed=1))


def test_make_splits_blocked_ignores_seed_and_uses_gap(y):
    a = make_splits("blocked_10fold", y, seed=0, blocked_gap=9)
    assert same(a, make_splits("blocked_10fold", y, seed=1, blocked_gap=9))
    assert same(a, list(blocked_kfold(len(y), n_folds=10, gap=9)))
    assert not same(a, make_splits("blocked_10fold", y, seed=0, blocked_gap=0))


def test_make_splits_shapes(y):
    assert [len(make_splits(p, y, seed=0)) for p in PROTOCOLS] == [3, 3, 10, 10]


def test_make_splits_rejects_unknown_protocol(y):
    with pytest.raises(ValueError, match="unknown protocol 'blocked_5fold'; known: static"):
        make_splits("blocked_5fold", y, seed=0)


def test_blocked_kfold_per_log_blocks_every_log_and_keeps_the_gap():
    from pipeline.evaluation.splits import blocked_kfold_per_log

    logs = np.array(["a"] * 100 + ["b"] * 50)
    times = np.concatenate([np.arange(100) * 0.1, np.arange(50) * 0.2])
    order = np.random.default_rng(0).permutation(150)  # rows need not be in time order
    splits = blocked_kfold_per_log(logs[order], times[order], n_folds=5, gap=3)
    tested = np.concatenate([test for _, test in splits])
    assert sorted(tested) == list(range(150))
    for train, test in splits:
        assert not set(train) & set(test)
        for name, n in (("a", 100), ("b", 50)):
            rows = np.flatnonzero(logs[order] == name)
            position = np.argsort(np.argsort(times[order][rows]))  # rank in time
            in_test = np.isin(rows, test)
            block = position[in_test]
            assert block.max() - block.min() + 1 == len(block) == n // 5  # contiguous
            left_out = position[~in_test & ~np.isin(rows, train)]
            expected = {p for p in range(block.min() - 3, block.max() + 4)
                        if 0 <= p < n and not (block.min() <= p <= block.max())}
            assert set(left_out) == expected
