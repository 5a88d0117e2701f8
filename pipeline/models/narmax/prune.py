"""Refinement after greedy selection: backward elimination.

Greedy FROLS can take a correlated impostor early (it explains much of y on its own) and the
true terms it stands in for are then never needed. Selecting a superset and removing, one at a
time, the term whose removal raises the residual sum of squares least recovers them: for least
squares on columns A, dropping term j raises the SSE by exactly θ_j² / [(AᵀA)⁻¹]_jj.
"""

from __future__ import annotations

import numpy as np


def removal_costs(A: np.ndarray, y: np.ndarray) -> np.ndarray:
    """SSE increase from dropping each column of A, all at once (columns scaled for
    conditioning; the costs do not depend on the scaling)."""
    norms = np.linalg.norm(A, axis=0)
    norms[norms == 0] = 1.0
    S = A / norms
    theta, *_ = np.linalg.lstsq(S, y, rcond=None)
    inverse = np.linalg.pinv(S.T @ S)
    return theta * theta / np.maximum(np.diag(inverse), np.finfo(float).tiny)


def backward_eliminate(P: np.ndarray, y: np.ndarray, terms: np.ndarray, min_terms: int,
                       target_terms: int | None, tol: float) -> np.ndarray:
    """Indices kept from ``terms`` (columns of P): drop the cheapest term while more than
    ``target_terms`` remain, then while its cost is at most ``tol`` of y·y; never below
    ``min_terms``."""
    keep = list(np.asarray(terms, dtype=np.int64))
    yy = float(y @ y)
    while len(keep) > max(min_terms, 1):
        costs = removal_costs(P[:, keep], y)
        j = int(np.argmin(costs))
        over = target_terms is not None and len(keep) > target_terms
        if not over and costs[j] > tol * yy:
            break
        del keep[j]
    return np.array(keep, dtype=np.int64)
