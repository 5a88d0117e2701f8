"""Refinement after greedy selection: the iterative orthogonal forward regression (IOFR) of
Guo, Guo, Billings and Wei (2015, Int. J. Systems Science 46(5)).

Greedy FROLS commits to its first terms; a correlated impostor taken early steers every later
choice. IOFR re-runs the forward regression with each term of the current model in turn
pre-selected as the first term (the rest chosen greedily, to the same size), keeps the run
with the smallest residual, and repeats from that model until no pre-selection improves it.
Every run is one FROLS pass, so an iteration costs (model size) passes.

``pool="candidates"`` pre-selects every allowed candidate instead of only the model's terms:
a wider search, (number of candidates) passes per iteration.
"""

from __future__ import annotations

import numpy as np

from pipeline.models.narmax.frols import Selection, frols

POOLS = ("model", "candidates")


def residual_energy(sel: Selection, y: np.ndarray) -> float:
    """|y − ŷ|² of a selection from its ERR (no refit): y·y (1 − ΣERR)."""
    return float(y @ y) * max(1.0 - float(np.sum(sel.err)), 0.0)


def iterative_ofr(P: np.ndarray, y: np.ndarray, n_terms: int, allowed: np.ndarray | None = None,
                  max_iterations: int = 10, pool: str = "model",
                  initial: Selection | None = None) -> tuple[Selection, list[float]]:
    """(best selection of ``n_terms`` columns of P, residual energy after each iteration)."""
    if pool not in POOLS:
        raise ValueError(f"pool must be one of {POOLS}, got {pool!r}")
    best = initial if initial is not None else frols(P, y, n_terms, None, allowed)
    history = [residual_energy(best, y)]
    free = np.ones(P.shape[1], bool) if allowed is None else np.asarray(allowed, bool)
    for _ in range(max_iterations):
        starts = best.order if pool == "model" else np.flatnonzero(free)
        tried = {int(best.order[0])} if len(best.order) else set()  # that run is `best`
        improved = None
        for first in starts:
            if int(first) in tried:
                continue
            tried.add(int(first))
            sel = frols(P, y, n_terms, None, free, forced=(int(first),))
            # Strictly better beyond rounding: ties keep the current model (no cycling).
            if residual_energy(sel, y) < min(history[-1], residual_energy(
                    improved, y) if improved is not None else np.inf) - 1e-12 * float(y @ y):
                improved = sel
        if improved is None:
            break
        best = improved
        history.append(residual_energy(best, y))
    return best, history
