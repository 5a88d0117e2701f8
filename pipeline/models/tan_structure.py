"""Tree-augmented naive Bayes (TAN) structure: a Chow-Liu tree over the features.

The tree maximises the total conditional mutual information I(X_i; X_j | class) (Friedman,
Geiger & Goldszmidt 1997). It is computed here with numpy rather than pgmpy's TreeSearch so that
it works directly on integer codes with declared cardinalities and is deterministic: Prim's
algorithm from feature 0, ties resolved towards the lowest index.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def conditional_mutual_information(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, card_a: int, card_b: int, card_c: int
) -> float:
    """I(A; B | C) in nats from integer code arrays (empirical distribution)."""
    flat = (c * card_a + a) * card_b + b
    p_abc = np.bincount(flat, minlength=card_c * card_a * card_b).reshape(card_c, card_a, card_b)
    p_abc = p_abc / flat.size
    p_c = p_abc.sum(axis=(1, 2))
    p_ac = p_abc.sum(axis=2)
    p_bc = p_abc.sum(axis=1)
    ci, ai, bi = np.nonzero(p_abc)  # 0 log 0 = 0, and the marginals are > 0 wherever p_abc is
    p = p_abc[ci, ai, bi]
    return float(np.sum(p * np.log(p * p_c[ci] / (p_ac[ci, ai] * p_bc[ci, bi]))))


def cmi_matrix(codes: np.ndarray, y_codes: np.ndarray, n_states: Sequence[int], n_classes: int):
    """Symmetric (p, p) matrix of I(X_i; X_j | class), zero diagonal."""
    p = codes.shape[1]
    weights = np.zeros((p, p))
    for i in range(p):
        for j in range(i + 1, p):
            weights[i, j] = weights[j, i] = conditional_mutual_information(
                codes[:, i], codes[:, j], y_codes, n_states[i], n_states[j], n_classes
            )
    return weights


def maximum_spanning_tree(weights: np.ndarray) -> list[tuple[int, int]]:
    """Prim's algorithm rooted at node 0; returns (parent, child) index pairs directed away
    from the root. Strict comparisons make ties go to the lowest index (deterministic)."""
    p = weights.shape[0]
    if p == 0:
        return []
    in_tree = np.zeros(p, dtype=bool)
    in_tree[0] = True
    best = weights[0].astype(float).copy()
    parent = np.zeros(p, dtype=int)
    edges: list[tuple[int, int]] = []
    for _ in range(p - 1):
        candidates = np.where(in_tree, -np.inf, best)
        child = int(np.argmax(candidates))  # argmax returns the first maximum
        edges.append((int(parent[child]), child))
        in_tree[child] = True
        closer = ~in_tree & (weights[child] > best)
        best[closer] = weights[child][closer]
        parent[closer] = child
    return edges


def tan_feature_edges(
    codes: np.ndarray, y_codes: np.ndarray, n_states: Sequence[int], n_classes: int
) -> list[tuple[int, int]]:
    """Feature-to-feature edges (parent index, child index) of the TAN structure; the class ->
    every feature edges are added by the caller."""
    return maximum_spanning_tree(cmi_matrix(codes, y_codes, n_states, n_classes))
