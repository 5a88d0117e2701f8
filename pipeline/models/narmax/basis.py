"""Candidate terms: every monomial of the regressors up to a degree, and the exact linear
dependencies among them.

A term is a tuple of regressor indices with repetition, sorted (``()`` is the constant,
``(3, 3)`` the square of regressor 3). A variable with few values makes some monomials exact
linear combinations of others (c in {1, 2}: c² = 3c − 2); such candidates are dropped, the lower
degree kept, because FROLS would otherwise give their ERR to an arbitrary one of the two.
"""

from __future__ import annotations

from itertools import combinations_with_replacement

import numpy as np

Term = tuple[int, ...]


def candidate_terms(n_regressors: int, degree: int, constant: bool = True) -> list[Term]:
    """Constant first, then degree 1, 2, ... (lexicographic within a degree)."""
    if degree < 1:
        raise ValueError(f"degree must be >= 1, got {degree}")
    terms: list[Term] = [()] if constant else []
    for d in range(1, degree + 1):
        terms += list(combinations_with_replacement(range(n_regressors), d))
    return terms


def term_matrix(R: np.ndarray, terms: list[Term]) -> np.ndarray:
    """(n_rows, n_terms) values of the terms, in Fortran order (one contiguous column per
    term). Each term is one vectorised product over all rows written in place: no
    temporaries, which at this size cost more than the arithmetic."""
    Rt = np.ascontiguousarray(np.asarray(R, dtype=np.float64).T)  # one row per regressor
    Pt = np.empty((len(terms), Rt.shape[1]))
    for j, term in enumerate(terms):
        if not term:
            Pt[j] = 1.0
        elif len(term) == 1:
            Pt[j] = Rt[term[0]]
        else:
            np.multiply(Rt[term[0]], Rt[term[1]], out=Pt[j])
            for k in term[2:]:
                Pt[j] *= Rt[k]
    return Pt.T


def _dependent_on_rows(P: np.ndarray, tol: float) -> np.ndarray:
    norms = np.linalg.norm(P, axis=0)
    zero = norms <= np.finfo(float).tiny
    scaled = P / np.where(zero, 1.0, norms)
    diag = np.abs(np.diag(np.linalg.qr(scaled, mode="r")))
    return zero | (diag < tol)


def dependent_terms(P: np.ndarray, tol: float = 1e-9, probe_rows: int = 8) -> np.ndarray:
    """Indices of columns that are (numerically) linear combinations of the columns before
    them. Householder QR: |R_jj| is the distance of unit column j from the span of columns
    0..j-1, ~0 exactly when it adds nothing. An exact dependency holds on every subset of rows,
    so a QR of an evenly spaced subset finds the suspects cheaply; each suspect is then checked
    on all rows (a subset can make columns look dependent that are not)."""
    n, m = P.shape
    if n < m:
        raise ValueError(f"{n} rows cannot support {m} candidate terms: use fewer lags, a "
                         "lower degree or more data")
    rows = np.linspace(0, n - 1, min(n, probe_rows * m)).round().astype(np.int64)
    suspects = np.flatnonzero(_dependent_on_rows(P[rows], tol))
    dependent = []
    for j in suspects:  # few: usually the powers of two-valued inputs
        earlier = np.setdiff1d(np.arange(j), dependent)
        col = P[:, j]
        norm = np.linalg.norm(col)
        if norm <= np.finfo(float).tiny:
            dependent.append(j)
            continue
        if len(earlier) == 0:
            continue
        A = P[:, earlier]
        coef, *_ = np.linalg.lstsq(A, col, rcond=None)
        if np.linalg.norm(col - A @ coef) < tol * norm * 10:
            dependent.append(j)
    return np.array(dependent, dtype=np.int64)
