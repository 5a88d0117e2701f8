"""Forward regression with orthogonal least squares (FROLS) and error reduction ratios.

At every step each remaining candidate is orthogonalised against the terms already chosen
(modified Gram–Schmidt, all candidates at once as one matrix update), and the one that explains
most of the output's energy is taken: ERR_j = (w_j·y)² / ((w_j·w_j)(y·y)). The residual after k
terms is tracked as well, so one pass scores every model size for an information criterion —
no refit per size.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_triangular

CRITERIA = ("aic", "bic", "fpe", "lilc")
#: A candidate whose orthogonal part keeps less than this share of its energy adds nothing new.
RESIDUAL_ENERGY_TOL = 1e-12


@dataclass(frozen=True)
class Selection:
    order: np.ndarray  # candidate indices in the order chosen
    err: np.ndarray  # ERR of each, as chosen
    residual_var: np.ndarray  # var(residual, ddof=1) after 1, 2, ... terms
    alpha: np.ndarray  # (k, k) unit upper triangular: p_order[j] = Σ_i alpha[i, j] w_i
    g: np.ndarray  # (k,) coefficients of y on the orthogonal w_i

    def coefficients(self, k: int | None = None) -> np.ndarray:
        """Least-squares coefficients of the first k chosen terms (all if None), from the
        triangular factor: no second regression."""
        k = len(self.order) if k is None else k
        if k == 0:
            return np.empty(0)
        return solve_triangular(self.alpha[:k, :k], self.g[:k], unit_diagonal=True)

    def head(self, k: int) -> Selection:
        return Selection(self.order[:k], self.err[:k], self.residual_var[:k],
                         self.alpha[:k, :k], self.g[:k])


def frols(P: np.ndarray, y: np.ndarray, max_terms: int, err_tol: float | None = None,
          allowed: np.ndarray | None = None, forced: tuple[int, ...] = ()) -> Selection:
    """Greedy selection of up to ``max_terms`` columns of P; stops early when 1 − ΣERR falls
    to ``err_tol`` or no candidate explains anything more. ``forced`` columns are taken
    first, in that order, whatever their ERR (the iterative OFR pre-selects terms so).

    Each step makes one pass over P (``P.T @ q``): the candidates' orthogonal energies and
    their products with y follow by scalar updates, and only the chosen column is
    orthogonalised explicitly against the stored q's (a second time where the first pass
    cancelled most of it, for numerical safety)."""
    n, m = P.shape
    y = np.asarray(y, dtype=np.float64)
    yy = float(y @ y)
    if yy <= 0.0:
        raise ValueError("the output is identically zero: there is nothing to explain")
    energy0 = np.einsum("ij,ij->j", P, P)
    energy = energy0.copy()
    wy = P.T @ y
    free = np.ones(m, dtype=bool) if allowed is None else np.asarray(allowed, dtype=bool).copy()
    n_max = min(max_terms, int(free.sum()))
    Q = np.empty((n, n_max), order="F")
    e = np.empty(n_max)
    order: list[int] = []
    errs, variances, gs = [], [], []
    projections = np.zeros((n_max, m))  # row i: (q_i · p_j) / (q_i · q_i) for every j
    sum_y, explained, mean_part = float(y.sum()), 0.0, 0.0
    for k in range(n_max):
        usable = free & (energy > RESIDUAL_ENERGY_TOL * np.maximum(energy0, 1e-300))
        err = np.where(usable, wy * wy / np.where(usable, energy, 1.0) / yy, -1.0)
        j = int(forced[k]) if k < len(forced) else int(np.argmax(err))
        if err[j] < 0.0:
            break
        q = P[:, j] - Q[:, :k] @ projections[:k, j]
        e_q = float(q @ q)
        # Orthogonalise a second time only when the first pass cancelled most of the column
        # (|q| < |p| / √2, the Daniel–Gragg–Kaufman–Stewart test): only then can rounding
        # have left q measurably off orthogonal ("twice is enough").
        if k and e_q < 0.5 * energy0[j]:
            q -= Q[:, :k] @ ((Q[:, :k].T @ q) / e[:k])
            e_q = float(q @ q)
        g = float(q @ y) / e_q
        Q[:, k], e[k] = q, e_q
        order.append(j)
        errs.append(g * g * e_q / yy)
        gs.append(g)
        # var(residual, ddof=1) from scalars: |r|² = y·y − Σ g² e, Σr = Σy − Σ g Σq.
        explained += g * g * e_q
        mean_part += g * float(q.sum())
        total = sum_y - mean_part
        variances.append(max(yy - explained - total * total / n, 0.0) / (n - 1))
        free[j] = False
        a = P.T @ q
        projections[k] = a / e_q
        energy -= a * a / e_q
        wy -= a * g
        if err_tol is not None and 1.0 - sum(errs) <= err_tol:
            break
    k = len(order)
    alpha = projections[:k][:, order] if k else np.zeros((0, 0))
    alpha = np.triu(alpha, 1) + np.eye(k)
    return Selection(np.array(order, dtype=np.int64), np.array(errs), np.array(variances),
                     alpha, np.array(gs))


def information_criterion(name: str, residual_var: np.ndarray, n_samples: int) -> np.ndarray:
    """Criterion value for models of 1, 2, ... terms (Akaike, Schwarz, final prediction error,
    law of iterated logarithms), as N ln σ² + penalty(k)."""
    k = np.arange(1, len(residual_var) + 1, dtype=np.float64)
    fit = n_samples * np.log(np.maximum(residual_var, np.finfo(float).tiny))
    if name == "aic":
        return fit + 2.0 * k
    if name == "bic":
        return fit + k * np.log(n_samples)
    if name == "fpe":
        return fit + n_samples * np.log((n_samples + k) / np.maximum(n_samples - k, 1e-300))
    if name == "lilc":
        return fit + 2.0 * k * np.log(np.log(n_samples))
    raise ValueError(f"criterion {name!r} is not one of {', '.join(CRITERIA)}")


def best_size(values: np.ndarray, rule: str = "global") -> int:
    """Model size from a criterion curve: its global minimum, or (``rule="first"``, as
    sysidentpy does) the size just before the curve first rises."""
    if len(values) == 0:
        raise ValueError("no model sizes were scored")
    if rule == "global":
        return int(np.argmin(values)) + 1
    if rule == "first":
        rises = np.flatnonzero(values[1:] > values[:-1])
        return int(rises[0]) + 1 if len(rises) else len(values)
    raise ValueError(f"rule must be 'global' or 'first', got {rule!r}")
