"""The sensorimotor interaction of two maps: while a BM_prox behaviour drives, BM_light's
variable Lum (the direction of the brightest light) is observed, and the environment type is
recognised from P(Env | Lum, Beh) ∝ P(Lum | Beh, Env) (uniform prior over types).

``lum_sectors`` turns the light sensors' angles into Lum values: 8 sectors of 45°, Lum 4 ahead,
5 / 6 / 7 at 45° / 90° / 135° to the left, 3 / 2 / 1 to the right, 0 behind.

:class:`LumGivenEnv` learns P(Lum | Beh, Env) for one behaviour as the published Gaussian over
Lum (discretised onto 0..7) or as a histogram (Dirichlet-smoothed): a single Gaussian fitted to a
two-peaked Lum distribution (a second light) is wide and flat and loses to every other type.
"""

from __future__ import annotations

from typing import Literal, Self

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.validation import check_is_fitted

N_LUM = 8
#: The extra Lum value of the dark variant: no sensor above the darkness level.
DARK_LUM = N_LUM


def lum_sectors(angles_deg: np.ndarray) -> np.ndarray:
    """Lum value (0..7) of each sensor from its angle (degrees, anticlockwise from ahead)."""
    return (np.rint(np.asarray(angles_deg, dtype=np.float64) / 45.0).astype(np.int64) + 4) % 8


def lum_of(light_readings: np.ndarray, sectors: np.ndarray) -> np.ndarray:
    """Lum of each reading vector (..., 16): the sector of the brightest sensor (a Dirac
    localisation term)."""
    return sectors[np.argmax(np.asarray(light_readings), axis=-1)]


class LumGivenEnv(ClassifierMixin, BaseEstimator):
    """P(Lum | Env) for one behaviour; X is (n, 1) Lum values, y the environment index."""

    def __init__(self, n_env: int, kind: Literal["gaussian", "histogram"] = "gaussian",
                 min_std: float = 0.5, alpha: float = 0.5, n_lum: int = N_LUM):
        self.n_env = n_env
        self.kind = kind
        self.min_std = min_std
        self.alpha = alpha
        self.n_lum = n_lum

    def fit(self, X, y) -> Self:
        lum = np.asarray(X).reshape(-1)
        y = np.asarray(y).reshape(-1)
        if len(lum) != len(y):
            raise ValueError(f"X has {len(lum)} rows, y {len(y)}")
        if lum.min() < 0 or lum.max() >= self.n_lum:
            raise ValueError(f"Lum values must lie in 0..{self.n_lum - 1}; got {np.unique(lum)}")
        missing = sorted(set(range(self.n_env)) - set(y.tolist()))
        if missing:
            raise ValueError(f"environments {missing} have no observations")
        if self.kind not in ("gaussian", "histogram"):
            raise ValueError(f"kind must be 'gaussian' or 'histogram', got {self.kind!r}")
        if self.kind == "gaussian" and self.n_lum != N_LUM:
            raise ValueError("a Gaussian over Lum needs the 8 directions (n_lum = 8): the dark "
                             "value is not a direction")
        self.classes_ = np.arange(self.n_env)
        table = np.zeros((self.n_env, self.n_lum))
        self.means_ = np.zeros(self.n_env)
        self.stds_ = np.zeros(self.n_env)
        for e in self.classes_:
            v = lum[y == e].astype(np.float64)
            self.means_[e] = v.mean()
            self.stds_[e] = max(v.std(), self.min_std)
            if self.kind == "gaussian":
                z = (np.arange(self.n_lum) - self.means_[e]) / self.stds_[e]
                dens = np.exp(-0.5 * z ** 2)
                table[e] = dens / dens.sum()
            else:
                counts = np.bincount(lum[y == e], minlength=self.n_lum) + self.alpha
                table[e] = counts / counts.sum()
        self.table_ = table
        return self

    def predict_proba(self, X) -> np.ndarray:
        """(n, n_env) P(Env | Lum) for each observation."""
        check_is_fitted(self, "table_")
        lik = self.table_[:, np.asarray(X).reshape(-1)].T
        return lik / lik.sum(axis=1, keepdims=True)

    def predict(self, X) -> np.ndarray:
        return np.argmax(self.predict_proba(X), axis=1)

    def draw(self, X, rng: np.random.Generator) -> np.ndarray:
        """The published rule: the type drawn at random from P(Env | Lum)."""
        p = self.predict_proba(X)
        u = rng.random(len(p))[:, None]
        return np.minimum(np.sum(np.cumsum(p, axis=1) < u, axis=1), self.n_env - 1)

    def run_posterior(self, lums: np.ndarray) -> np.ndarray:
        """P(Env | all of one run's Lum) with the observations taken as independent."""
        ll = np.sum(np.log(self.table_[:, np.asarray(lums).reshape(-1)]), axis=1)
        p = np.exp(ll - ll.max())
        return p / p.sum()


def with_dark(lum: np.ndarray, level: np.ndarray, dark_level: float) -> np.ndarray:
    """Lum with the dark value: ``DARK_LUM`` where the brightest reading is below
    ``dark_level`` (the argmax of sensors that read only noise is a uniform draw: in the
    published Lum 0..7 darkness looks like every direction at once)."""
    return np.where(np.asarray(level) < dark_level, DARK_LUM, np.asarray(lum)).astype(np.int64)


def confusion(truth: np.ndarray, predicted: np.ndarray, n: int) -> np.ndarray:
    """(n, n) counts, truth rows, prediction columns."""
    m = np.zeros((n, n), dtype=np.int64)
    np.add.at(m, (np.asarray(truth), np.asarray(predicted)), 1)
    return m


#: Candidate temperatures of the accumulated evidence (observations per independent one).
TAU_GRID = (1.0, 2.0, 3.0, 5.0, 8.0, 13.0, 20.0, 40.0)


def accumulated_posteriors(table: np.ndarray, lums: np.ndarray, tau: float = 1.0) -> np.ndarray:
    """(n, n_env) P(Env | Lum_1..k) after each observation k of one run: the product of the
    per-observation likelihoods P(Lum_j | Env), each raised to 1/``tau``. ``tau`` = 1 takes the
    observations as independent given Env; successive observations along one run are not (the
    placement and the light's place along the board carry over), and ``tau`` > 1 counts ``tau``
    of them as one (a tempered product)."""
    if tau <= 0:
        raise ValueError(f"tau must be > 0, got {tau}")
    ll = np.cumsum(np.log(np.asarray(table)[:, np.asarray(lums, dtype=np.int64)].T), axis=0)
    ll = ll / tau
    p = np.exp(ll - ll.max(axis=1, keepdims=True))
    return p / p.sum(axis=1, keepdims=True)


def windowed_posteriors(table: np.ndarray, lums: np.ndarray, window: int,
                        tau: float = 1.0) -> np.ndarray:
    """(n, n_env) P(Env | Lum_k-w+1..k) after each observation k of one run: the tempered
    product (see :func:`accumulated_posteriors`) over the last ``window`` observations only (the
    run so far while it is shorter). ``window`` 1 with ``tau`` 1 is the published per-step
    posterior; a window as long as the run is the accumulated one. A short window keeps the
    recogniser able to follow a change of environment type (the arena) while single
    observations' wobble averages out."""
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    if tau <= 0:
        raise ValueError(f"tau must be > 0, got {tau}")
    c = np.cumsum(np.log(np.asarray(table)[:, np.asarray(lums, dtype=np.int64)].T), axis=0)
    ll = c.copy()
    ll[window:] -= c[:-window]
    ll = ll / tau
    p = np.exp(ll - ll.max(axis=1, keepdims=True))
    return p / p.sum(axis=1, keepdims=True)


def expected_confusion(posteriors: list[np.ndarray], truth: list[int], n: int) -> np.ndarray:
    """(n, n) the drawn rule's confusion in expectation, truth rows: row t the mean posterior
    P(Env | evidence) over every observation of type t (``posteriors``: one (k, n) array per
    run). Its diagonal is the drawn rule's hit rate without the draws' noise, and an entry off
    it the posterior mass a type takes from the true one."""
    sums, counts = np.zeros((n, n)), np.zeros(n)
    for post, t in zip(posteriors, truth, strict=True):
        sums[t] += np.asarray(post).sum(axis=0)
        counts[t] += len(post)
    return sums / np.maximum(counts, 1)[:, None]


def _evidence(table: np.ndarray, runs: list[np.ndarray], truth: list[int],
              window: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Every observation's untempered log evidence Σ log P(Lum_j | Env) (the run so far, or
    the last ``window`` observations), stacked over ``runs``, and the true type of each row."""
    rows = []
    for r in runs:
        c = np.cumsum(np.log(np.asarray(table)[:, np.asarray(r, dtype=np.int64)].T), axis=0)
        if window is not None:
            c[window:] = c[window:] - c[:-window].copy()
        rows.append(c)
    return (np.concatenate(rows),
            np.concatenate([np.full(len(r), t) for r, t in zip(runs, truth, strict=True)]))


def _log_score(evidence: np.ndarray, truth: np.ndarray, tau: float) -> float:
    z = evidence / tau
    z = z - z.max(axis=1, keepdims=True)
    log_p = z[np.arange(len(z)), truth] - np.log(np.exp(z).sum(axis=1))
    return float(np.mean(np.maximum(log_p, np.log(1e-300))))


def accumulated_log_score(table: np.ndarray, runs: list[np.ndarray], truth: list[int],
                          tau: float, window: int | None = None) -> float:
    """Mean log P(true Env | Lum so far) over every observation of ``runs`` (a proper score:
    rewards being right and calibrated, unlike the hit rate); with ``window``, the posterior
    over the last ``window`` observations."""
    if tau <= 0:
        raise ValueError(f"tau must be > 0, got {tau}")
    return _log_score(*_evidence(table, runs, truth, window), tau)


def choose_tau(table: np.ndarray, runs: list[np.ndarray], truth: list[int],
               grid: tuple[float, ...] = TAU_GRID, window: int | None = None) -> float:
    """The temperature in ``grid`` with the best :func:`accumulated_log_score` on ``runs``
    (tuning runs: neither the training nor the test placements)."""
    evidence, rows_truth = _evidence(table, runs, truth, window)
    scores = [_log_score(evidence, rows_truth, tau) for tau in grid]
    return float(grid[int(np.argmax(scores))])
