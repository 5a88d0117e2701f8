"""BM_arena, the large-scale map: location Env (an environment type recognised from Lum by the
sensorimotor interaction), action Beh ∈ {FWLeft, FWRight}, prediction term
P(Env_t+dt | Env_t Beh) as counts (the published tables), and the behaviour question
P(Beh | Env_t, Env_t+dt = goal) ∝ P(goal | Env_t Beh).

Under FWRight the robot's view is mirrored before recognition (Lum → (8 − Lum) mod 8), so one
recogniser learned under FWLeft serves both: a type is the light's place relative to the wall
followed (ahead; ahead on the far side; abeam on the far side; behind).

Hysteresis: the behaviour changes only when the other one's probability beats the current one's
by ``hysteresis`` — the published system, drawing every 900 ms, switched too often.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BEHAVIOURS = ("FWLeft", "FWRight")


def mirror_lum(lum: np.ndarray | int) -> np.ndarray:
    return (8 - np.asarray(lum)) % 8


@dataclass
class ForgettingPosterior:
    """P(Env | recent Lum): log-likelihoods summed with a forgetting factor, so the type can
    change as the robot moves on (``decay`` 0 = the last observation only)."""

    table: np.ndarray  # (n_env, 8) P(Lum | FWLeft, Env)
    decay: float = 0.7

    def __post_init__(self) -> None:
        self.log_post = np.zeros(len(self.table))

    def update(self, lum: int, behaviour: int) -> np.ndarray:
        seen = int(mirror_lum(lum)) if behaviour == 1 else int(lum)
        self.log_post = self.decay * self.log_post + np.log(self.table[:, seen])
        p = np.exp(self.log_post - self.log_post.max())
        return p / p.sum()


def transition_table(counts: np.ndarray, alpha: float = 0.5) -> np.ndarray:
    """P(Env_t+dt | Env_t Beh) (n_env, 2, n_env) from counts with ``alpha`` pseudo-counts."""
    c = np.asarray(counts, dtype=np.float64) + alpha
    return c / c.sum(axis=2, keepdims=True)


def policy_table(transitions: np.ndarray) -> np.ndarray:
    """(n_env, n_env goal, 2) P(Beh | Env_t, Env_t+dt = goal), uniform P(Beh)."""
    q = np.transpose(transitions, (0, 2, 1))  # (Env_t, goal, Beh)
    return q / q.sum(axis=2, keepdims=True)


def choose(p: np.ndarray, current: int, hysteresis: float) -> int:
    """The behaviour to run: the current one unless the other's probability beats it by more
    than ``hysteresis``."""
    other = 1 - current
    return other if p[other] > p[current] + hysteresis else current
