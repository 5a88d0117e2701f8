"""The learned terms of a Bayesian map, each a scikit-learn estimator.

* :class:`GaussianSensorModel` — P(P_i | L) = N(μ_iL, σ_iL) per sensor i and location L, the
  sensors independent given L (the published sensor model of BM_prox); ``predict_proba`` is
  P(L | P) under a uniform P(L).
* :class:`TransitionCPT` — P(L_t+dt | L_t A) as a table learned by counting with a symmetric
  Dirichlet prior (``alpha`` pseudo-counts per cell: a never-seen (L_t, A) predicts uniformly).
"""

from __future__ import annotations

from typing import Self

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.validation import check_is_fitted

LOG_2PI = float(np.log(2.0 * np.pi))


def _int_labels(y, n: int, name: str) -> np.ndarray:
    y = np.asarray(y)
    if y.ndim != 1 or not np.issubdtype(y.dtype, np.integer):
        raise ValueError(f"{name} must be a 1-D integer array, got shape {y.shape} {y.dtype}")
    bad = y[(y < 0) | (y >= n)]
    if len(bad):
        raise ValueError(f"{name} values must lie in 0..{n - 1}; got {np.unique(bad)[:5].tolist()}")
    return y


class GaussianSensorModel(ClassifierMixin, BaseEstimator):
    """One Gaussian per sensor per location; ``min_std`` keeps a sensor that never varied at a
    placement (e.g. reading 0 with the wall out of range) from becoming a Dirac.

    ``tied``: locations that read alike by construction (BM_prox's Prox 0: the wall 44 cm from
    the centre is beyond every sensor's 25 cm range, so its 12 Dir are pure sensor noise) share
    one Gaussian per sensor, the pooled moments of their recordings. Fitted apart, the noise of
    50 recordings made P(p | Dir, Prox 0) differ by Dir, and a reading out of range "located"
    the wall at a Dir (posterior 0.2–0.6) that overrode what the map knew of where it went."""

    def __init__(self, n_locations: int = 36, min_std: float = 5.0,
                 tied: tuple[int, ...] = ()):
        self.n_locations = n_locations
        self.min_std = min_std
        self.tied = tied

    def fit(self, X, y) -> Self:
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2:
            raise ValueError(f"X must be (n_samples, n_sensors), got shape {X.shape}")
        y = _int_labels(y, self.n_locations, "y (location index)")
        counts = np.bincount(y, minlength=self.n_locations)
        missing = np.flatnonzero(counts < 2)
        if len(missing):
            raise ValueError(f"locations {missing.tolist()} have fewer than 2 recordings")
        self.classes_ = np.arange(self.n_locations)
        self.means_ = np.stack([X[y == k].mean(axis=0) for k in self.classes_])
        stds = np.stack([X[y == k].std(axis=0) for k in self.classes_])
        if len(self.tied):
            tied = _int_labels(np.asarray(self.tied, dtype=np.int64), self.n_locations, "tied")
            pooled = np.isin(y, tied)
            self.means_[tied] = X[pooled].mean(axis=0)
            stds[tied] = X[pooled].std(axis=0)
        self.stds_ = np.maximum(stds, self.min_std)
        self.n_features_in_ = X.shape[1]
        return self

    def log_likelihood(self, X) -> np.ndarray:
        """(n, L) log P(P = x | L)."""
        check_is_fitted(self, "means_")
        X = np.asarray(X, dtype=np.float64).reshape(-1, self.n_features_in_)
        z = (X[:, None, :] - self.means_[None]) / self.stds_[None]
        return -0.5 * np.sum(z * z + LOG_2PI + 2.0 * np.log(self.stds_)[None], axis=2)

    def predict_proba(self, X) -> np.ndarray:
        """(n, L) P(L | P = x) with a uniform prior on L."""
        ll = self.log_likelihood(X)
        p = np.exp(ll - ll.max(axis=1, keepdims=True))
        return p / p.sum(axis=1, keepdims=True)

    def predict(self, X) -> np.ndarray:
        return np.argmax(self.log_likelihood(X), axis=1)


class TransitionCPT(BaseEstimator):
    """P(L_t+dt | L_t, A): X is (n, 2) rows (L_t, A), y is L_t+dt; ``table_`` is (L, A, L)."""

    def __init__(self, n_locations: int = 36, n_actions: int = 3, alpha: float = 0.1):
        self.n_locations = n_locations
        self.n_actions = n_actions
        self.alpha = alpha

    def fit(self, X, y) -> Self:
        X = np.asarray(X)
        if X.ndim != 2 or X.shape[1] != 2:
            raise ValueError(f"X must be (n, 2) rows (L_t, A), got shape {X.shape}")
        if self.alpha <= 0:
            raise ValueError(f"alpha must be > 0, got {self.alpha}")
        lt = _int_labels(X[:, 0], self.n_locations, "X[:, 0] (L_t)")
        a = _int_labels(X[:, 1], self.n_actions, "X[:, 1] (A)")
        lt1 = _int_labels(y, self.n_locations, "y (L_t+dt)")
        counts = np.zeros((self.n_locations, self.n_actions, self.n_locations))
        np.add.at(counts, (lt, a, lt1), 1.0)
        self.counts_ = counts
        smoothed = counts + self.alpha
        self.table_ = smoothed / smoothed.sum(axis=2, keepdims=True)
        return self

    def predict_proba(self, X) -> np.ndarray:
        """(n, L) P(L_t+dt | L_t, A) for rows (L_t, A)."""
        check_is_fitted(self, "table_")
        X = np.asarray(X)
        lt = _int_labels(X[:, 0], self.n_locations, "X[:, 0] (L_t)")
        a = _int_labels(X[:, 1], self.n_actions, "X[:, 1] (A)")
        return self.table_[lt, a]

    def predict(self, X) -> np.ndarray:
        return np.argmax(self.predict_proba(X), axis=1)


class GaussianTransition(BaseEstimator):
    """The published prediction term of BM_prox: P(Dir_t+dt Prox_t+dt | Dir_t Prox_t A) as one
    2-D Gaussian per (location, action) over (ΔDir, Prox_t+dt), ΔDir the change of Dir wrapped
    to −6..5 (Dir is circular), discretised onto the 36 cells (density at each cell, summed over
    the ±12 wraps of ΔDir, normalised).

    Why a Gaussian and not only counts: its tails rank every cell by its distance to the
    predicted mean, so a goal one step out of reach still tells which action brings the robot
    nearer; a CPT gives every unseen cell the same pseudo-count. ``min_var`` (in bins²) keeps a
    case that never varied from becoming a Dirac; a (location, action) seen fewer than
    ``min_samples`` times borrows the Gaussian pooled over all Dir with the same Prox and action
    (rotating the robot's surroundings does not change what an action does to them), and with
    ``shrinkage`` = k every case is pulled towards that pooled Gaussian as if it had k extra
    samples from it (sparse cases of a 5-minute log are otherwise decided by a handful of runs);
    ``pool_dir`` = k pools over the Dir within ±k only.

    ``jump_dir`` = j: a transition with |ΔDir| ≥ j within dt is not the robot's motion (one dt
    of turning moves Dir by about one bin) but another obstacle becoming the nearest — a corner,
    the box. One 2-D Gaussian cannot hold "Dir moves by one" and "Dir jumps by four": a few
    jumps blew a case's ΔDir variance up to 2–9 bins² and flattened the behaviours' answers
    (left wall following with the wall abeam: 0.25 / 0.43 / 0.32 under one seed, 0.03 / 0.96 /
    0.02 under another). So the jumps are kept out of the Gaussian and enter as their own
    histogram over (ΔDir, Prox_t+dt), weighted by their share of the case (shrunk like the
    Gaussian, w = n / (n + shrinkage); a jump depends on where the robot is, so it is never
    borrowed from other Dir): the row is (1 − share) · Gaussian + share · histogram.
    X rows (L_t, A) with L = (Dir + 5) · n_prox + Prox, y = L_t+dt; ``table_`` is (L, A, L).
    """

    def __init__(self, n_dir: int = 12, n_prox: int = 3, n_actions: int = 3,
                 min_var: float = 0.1, min_samples: int = 5, shrinkage: float = 0.0,
                 pool_dir: int | None = None, jump_dir: int | None = None):
        self.n_dir = n_dir
        self.n_prox = n_prox
        self.n_actions = n_actions
        self.min_var = min_var
        self.min_samples = min_samples
        self.shrinkage = shrinkage
        self.pool_dir = pool_dir
        self.jump_dir = jump_dir

    def _split(self, loc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return loc // self.n_prox, loc % self.n_prox

    def fit(self, X, y) -> Self:
        X = np.asarray(X)
        if X.ndim != 2 or X.shape[1] != 2:
            raise ValueError(f"X must be (n, 2) rows (L_t, A), got shape {X.shape}")
        n_l = self.n_dir * self.n_prox
        lt = _int_labels(X[:, 0], n_l, "X[:, 0] (L_t)")
        a = _int_labels(X[:, 1], self.n_actions, "X[:, 1] (A)")
        lt1 = _int_labels(y, n_l, "y (L_t+dt)")
        d0, p0 = self._split(lt)
        d1, p1 = self._split(lt1)
        half = self.n_dir // 2
        dd = (d1 - d0 + half) % self.n_dir - half
        z = np.stack([dd, p1], axis=1).astype(np.float64)
        means = np.zeros((n_l, self.n_actions, 2))
        covs = np.zeros((n_l, self.n_actions, 2, 2))
        counts = np.zeros((n_l, self.n_actions), dtype=np.int64)
        # A jump (|ΔDir| ≥ jump_dir within dt) is another obstacle becoming the nearest (a
        # corner, the box), not the motion: kept out of the Gaussian, as its own histogram.
        jump = (np.abs(dd) >= self.jump_dir) if self.jump_dir is not None else np.zeros(
            len(dd), dtype=bool)
        hist = np.zeros((len(dd), self.n_dir, self.n_prox))
        hist[np.arange(len(dd)), dd + half, p1] = 1.0
        jumps = np.zeros((n_l, self.n_actions, self.n_dir, self.n_prox))
        share = np.zeros((n_l, self.n_actions))
        for loc in range(n_l):
            for act in range(self.n_actions):
                rows = (lt == loc) & (a == act)
                n = counts[loc, act] = rows.sum()
                near = (p0 == loc % self.n_prox) & (a == act)
                if self.pool_dir is not None:  # only the neighbouring Dir (circular)
                    gap = (d0 - loc // self.n_prox + half) % self.n_dir - half
                    near &= np.abs(gap) <= self.pool_dir
                pm, pc = self._gaussian(z[near & ~jump])
                f, h = 0.0, np.zeros((self.n_dir, self.n_prox))
                if n < self.min_samples:
                    m, c = pm, pc
                else:
                    m, c = self._gaussian(z[rows & ~jump])
                    w = n / (n + self.shrinkage)
                    # Mixture moments of the case and the pooled Gaussian, weights w and 1 − w.
                    mix = w * m + (1 - w) * pm
                    c = (w * (c + np.outer(m - mix, m - mix))
                         + (1 - w) * (pc + np.outer(pm - mix, pm - mix)))
                    m = mix
                    # A jump depends on where the robot is (which obstacle comes next): the
                    # case's own jumps only, their share shrunk like the Gaussian.
                    f, h = w * np.mean(jump[rows]), hist[rows & jump].sum(0)
                means[loc, act], covs[loc, act] = m, c
                if h.sum() > 0:
                    jumps[loc, act], share[loc, act] = h / h.sum(), f
        self.means_, self.covs_, self.counts_ = means, covs, counts
        self.jump_share_ = share
        table = self._discretise(means, covs)
        if self.jump_dir is not None:
            for loc in range(n_l):
                end = (loc // self.n_prox + np.arange(-half, self.n_dir - half)) % self.n_dir
                for act in range(self.n_actions):
                    row = np.zeros((self.n_dir, self.n_prox))
                    row[end] = jumps[loc, act]
                    table[loc, act] = ((1 - share[loc, act]) * table[loc, act]
                                       + share[loc, act] * row.reshape(-1))
        self.table_ = table
        return self

    def _gaussian(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if len(z) == 0:  # nothing at all: stay put, broadly (a uniform-like guess)
            return np.zeros(2), np.diag([4.0, 1.0])
        m = z.mean(axis=0)
        c = np.cov(z.T, bias=True) if len(z) > 1 else np.zeros((2, 2))
        return m, c + self.min_var * np.eye(2)

    def _discretise(self, means: np.ndarray, covs: np.ndarray) -> np.ndarray:
        n_l = self.n_dir * self.n_prox
        half = self.n_dir // 2
        dd = np.arange(-half, self.n_dir - half)
        cells = np.stack(np.meshgrid(dd, np.arange(self.n_prox), indexing="ij"), -1)  # (D, P, 2)
        table = np.zeros((n_l, self.n_actions, n_l))
        for loc in range(n_l):
            d0 = loc // self.n_prox
            for act in range(self.n_actions):
                inv = np.linalg.inv(covs[loc, act])
                dens = np.zeros((self.n_dir, self.n_prox))
                for wrap in (-self.n_dir, 0, self.n_dir):
                    r = cells + np.array([wrap, 0]) - means[loc, act]
                    dens += np.exp(-0.5 * np.einsum("dpi,ij,dpj->dp", r, inv, r))
                # Row k of ``dens`` is ΔDir = dd[k]: the end Dir index is d0 + ΔDir, wrapped.
                end = (d0 + dd) % self.n_dir
                row = np.zeros((self.n_dir, self.n_prox))
                row[end] = dens
                table[loc, act] = (row / row.sum()).reshape(-1)
        return table

    def predict_proba(self, X) -> np.ndarray:
        """(n, L) P(L_t+dt | L_t, A) for rows (L_t, A)."""
        check_is_fitted(self, "table_")
        X = np.asarray(X)
        n_l = self.n_dir * self.n_prox
        return self.table_[_int_labels(X[:, 0], n_l, "X[:, 0] (L_t)"),
                           _int_labels(X[:, 1], self.n_actions, "X[:, 1] (A)")]

    def predict(self, X) -> np.ndarray:
        return np.argmax(self.predict_proba(X), axis=1)
