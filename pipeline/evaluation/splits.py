"""Train/test splits for the four validation protocols.

The UCI log is a 9 Hz time series: consecutive samples are near-copies of each other. Any split
that puts a sample's neighbours in training (the original study's protocols, shuffled k-fold)
measures memory more than generalisation. ``blocked_kfold`` keeps each test fold a contiguous
stretch of time and drops a ``gap`` of samples on either side of it from training, so the number
it gives is the honest one.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from sklearn.model_selection import StratifiedKFold

Split = tuple[np.ndarray, np.ndarray]

PROTOCOLS = ("static", "dynamic", "stratified_10fold", "blocked_10fold")


def static_splits(n: int, rng: np.random.Generator, n_partitions: int = 3,
                  n_test: int = 5) -> Iterator[Split]:
    """The original study's *static* protocol: 3 random partitions of the log, each used as the
    training set, tested on ``n_test`` samples drawn from that same training set."""
    order = rng.permutation(n)
    for part in np.array_split(order, n_partitions):
        train = np.sort(part)
        yield train, np.sort(rng.choice(train, size=min(n_test, len(train)), replace=False))


def dynamic_splits(n: int, rng: np.random.Generator, n_folds: int = 3,
                   n_test: int = 5) -> Iterator[Split]:
    """The original study's *dynamic* protocol: 3-fold; per fold, ``n_test`` samples drawn from
    the held-out fold are tested on a model trained on the other folds."""
    order = rng.permutation(n)
    folds = np.array_split(order, n_folds)
    for k, held_out in enumerate(folds):
        train = np.sort(np.concatenate([f for j, f in enumerate(folds) if j != k]))
        yield train, np.sort(rng.choice(held_out, size=min(n_test, len(held_out)), replace=False))


def stratified_kfold(y: np.ndarray, seed: int, n_folds: int = 10) -> Iterator[Split]:
    """Shuffled stratified k-fold (leaks near-duplicate neighbours; reported for comparison)."""
    folds = StratifiedKFold(n_splits=n_folds, shuffle=True, random_state=seed)
    yield from folds.split(np.zeros(len(y)), y)


def blocked_kfold(n: int, n_folds: int = 10, gap: int = 0) -> Iterator[Split]:
    """Contiguous test blocks in time order; ``gap`` samples each side are left out of training."""
    if gap < 0:
        raise ValueError(f"gap must be >= 0, got {gap}")
    if n_folds < 2 or n < n_folds:
        # Fewer samples than folds would give empty test folds (and NaN fold accuracies).
        raise ValueError(f"blocked k-fold needs 2 <= n_folds <= n, got n_folds={n_folds}, n={n}")
    bounds = np.linspace(0, n, n_folds + 1).astype(int)
    index = np.arange(n)
    for start, stop in zip(bounds[:-1], bounds[1:], strict=True):
        test = index[start:stop]
        train = index[(index < start - gap) | (index >= stop + gap)]
        yield train, test


def make_splits(protocol: str, y: np.ndarray, seed: int, blocked_gap: int = 0) -> list[Split]:
    """All (train, test) index pairs of a protocol; deterministic for a seed."""
    rng = np.random.default_rng(seed)
    n = len(y)
    if protocol == "static":
        return list(static_splits(n, rng))
    if protocol == "dynamic":
        return list(dynamic_splits(n, rng))
    if protocol == "stratified_10fold":
        return list(stratified_kfold(y, seed))
    if protocol == "blocked_10fold":
        return list(blocked_kfold(n, gap=blocked_gap))
    raise ValueError(f"unknown protocol {protocol!r}; known: {', '.join(PROTOCOLS)}")


def blocked_kfold_per_log(logs: np.ndarray, times: np.ndarray, n_folds: int = 5,
                          gap: int = 0) -> list[Split]:
    """Blocked k-fold over several logs: fold k tests the k-th contiguous stretch (in time) of
    *every* log, so each fold sees each robot and place; training leaves out the ``gap`` scans
    of the same log on either side of a test block (near-copies of test scans). The gap is
    counted in scans, not seconds, because some real logs carry meaningless time stamps."""
    logs = np.asarray(logs)
    times = np.asarray(times, dtype=np.float64)
    if n_folds < 2:
        raise ValueError(f"n_folds must be >= 2, got {n_folds}")
    if gap < 0:
        raise ValueError(f"gap must be >= 0, got {gap}")
    fold = np.empty(len(logs), dtype=np.int64)
    excluded = np.zeros((n_folds, len(logs)), dtype=bool)
    for name in np.unique(logs):
        rows = np.flatnonzero(logs == name)
        if len(rows) < n_folds:
            raise ValueError(f"log {name!r} has {len(rows)} samples, fewer than {n_folds} folds")
        rows = rows[np.argsort(times[rows], kind="stable")]
        position = np.arange(len(rows))
        fold[rows] = position * n_folds // len(rows)
        for k in range(n_folds):
            block = position[fold[rows] == k]
            excluded[k, rows] = (position >= block.min() - gap) & (position <= block.max() + gap)
    return [(np.flatnonzero(~excluded[k]), np.flatnonzero(fold == k)) for k in range(n_folds)]
