"""Conditional mutual information I(L_t+dt; A | L_t) from transition counts: how much knowing
the action tells about where the robot will be, given where it is. It is zero when dt is so short
that nothing moves (a Dirac-like prediction) and when dt is so long that the end is independent
of the action (uniform-like), so its maximum is a principled choice of the map's time step.

The plug-in estimate is biased upwards by about (number of cells) / (2 N): the Miller–Madow
correction subtracts that bias, so a dt with fewer samples does not win by noise.
"""

from __future__ import annotations

import numpy as np


def _entropy_terms(counts: np.ndarray, axis: int) -> tuple[float, float]:
    """Σ over groups of n_g · H_g (nats) and Σ over groups of (occupied cells − 1)."""
    n_g = counts.sum(axis=axis, keepdims=True)
    p = np.divide(counts, n_g, out=np.zeros_like(counts), where=n_g > 0)
    h = -np.sum(np.where(p > 0, p * np.log(np.where(p > 0, p, 1.0)), 0.0), axis=axis)
    occupied = np.sum(counts > 0, axis=axis)
    return float(np.sum(n_g.squeeze(axis) * h)), float(np.sum(np.maximum(occupied - 1, 0)))


def conditional_mutual_information(counts: np.ndarray, correct_bias: bool = True) -> float:
    """I(L'; A | L) in bits from counts (L, A, L'): H(L' | L) − H(L' | L, A)."""
    counts = np.asarray(counts, dtype=np.float64)
    n = counts.sum()
    if n == 0:
        return 0.0
    nh_la, k_la = _entropy_terms(counts, axis=2)
    nh_l, k_l = _entropy_terms(counts.sum(axis=1), axis=1)
    mi = (nh_l - nh_la) / n
    if correct_bias:
        # Miller–Madow: H_hat + (K − 1) / (2N) per group, summed with the group weights.
        mi += (k_l - k_la) / (2.0 * n)
    return max(mi, 0.0) / np.log(2.0)


def transition_counts(locations: np.ndarray, actions: np.ndarray, lag: int,
                      n_locations: int, n_actions: int) -> np.ndarray:
    """Counts (L, A, L') of (L_t, A_t, L_t+lag) over a log, keeping only the windows in which
    the action stayed the same (the term's meaning: A held for dt)."""
    loc, act = np.asarray(locations), np.asarray(actions)
    n = len(loc) - lag
    counts = np.zeros((n_locations, n_actions, n_locations))
    if n <= 0:
        return counts
    same = np.ones(n, dtype=bool)
    for k in range(1, lag + 1):
        same &= act[k:k + n] == act[:n]
    np.add.at(counts, (loc[:n][same], act[:n][same], loc[lag:lag + n][same]), 1.0)
    return counts
