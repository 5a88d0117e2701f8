"""Behaviours by Bayesian inversion, answered from precomputed numpy tables.

The question of a behaviour with goal set G (an indicator or weight vector over L_t+dt):

    P(A | P = p, L_t+dt ∈ G) ∝ P(A) Σ_{L_t} P(L_t) P(p | L_t) Σ_{l ∈ G} P(l | L_t A)

``goal_table`` precomputes Q[L_t, A] = Σ_l G[l] P(l | L_t A) once per goal; at each control
step the answer is one (L,) × (L, A) product with the location posterior — microseconds, where a
pgmpy variable-elimination query costs about a millisecond.
"""

from __future__ import annotations

import numpy as np


def goal_table(prediction: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Q (L, A) = P(L_t+dt ∈ goal | L_t, A) for the prediction term (L, A, L)."""
    goal = np.asarray(goal, dtype=np.float64)
    if goal.shape != prediction.shape[2:]:
        raise ValueError(f"goal has shape {goal.shape}; expected {prediction.shape[2:]}")
    return prediction @ goal


def pair_goal_table(prediction: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Q (L, A) = Σ_l' G[L_t, l'] P(l' | L_t, A) for a goal G (L, L) over (L_t, L_t+dt) — a goal
    that depends on where the robot is now (e.g. "stay where you are")."""
    goal = np.asarray(goal, dtype=np.float64)
    if goal.shape != (prediction.shape[0], prediction.shape[2]):
        raise ValueError(f"goal has shape {goal.shape}; expected "
                         f"{(prediction.shape[0], prediction.shape[2])}")
    return np.einsum("lak,lk->la", prediction, goal)


def action_distribution(posterior: np.ndarray, q: np.ndarray,
                        action_prior: np.ndarray | None = None) -> np.ndarray:
    """P(A | p, goal) from P(L_t | p) (..., L) and Q (L, A); uniform P(A) by default."""
    w = np.asarray(posterior) @ q
    if action_prior is not None:
        w = w * action_prior
    total = w.sum(axis=-1, keepdims=True)
    return np.where(total > 0, w / np.where(total > 0, total, 1.0), 1.0 / q.shape[1])


def known_location_table(q: np.ndarray, action_prior: np.ndarray | None = None) -> np.ndarray:
    """(L, A) P(A | L_t = l, goal) for every known location (the table to check on pgmpy)."""
    return action_distribution(np.eye(q.shape[0]), q, action_prior)


def decide(p: np.ndarray, rng: np.random.Generator, rule: str = "draw", held: int | None = None,
           tie: float = 0.0) -> int:
    """The action taken on the answer ``p`` (A,): ``"draw"`` draws it from ``p`` (the
    published rule); ``"argmax"`` takes the most probable one (the Bayesian decision under a
    0-1 loss), answers within ``tie`` of the best counting as equally good: the ``held`` action
    if it is one of them (no reason to change), otherwise one of them drawn at random."""
    p = np.asarray(p, dtype=np.float64)
    if rule == "draw":
        return int(rng.choice(len(p), p=p))
    if rule != "argmax":
        raise ValueError(f"unknown decision rule {rule!r}; known: draw, argmax")
    best = np.flatnonzero(p >= p.max() - tie)
    if held is not None and held in best:
        return int(held)
    return int(best[0]) if len(best) == 1 else int(rng.choice(best))
