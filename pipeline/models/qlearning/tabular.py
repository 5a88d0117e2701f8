"""Tabular Q-learning on a vector environment: one table, every robot's transitions at once.

The environment is anything with the Gymnasium vector API (``reset`` → obs, info; ``step``
→ obs, reward, terminated, truncated, info) over discrete observations and actions, plus
``info["active"]`` / ``info["next_active"]`` masks saying which robots' actions count (the
others' transitions are ignored) and a ``finished`` flag; the model never imports the
simulator.

Why averaged updates: many robots of a batch often visit the same (state, action) in one step;
adding each one's TD error would multiply the step size by their count, so the update uses
their mean TD error (``Q += α·mean δ``). Exploration is ε-greedy, ε decaying linearly over
the episodes from ``epsilon_start`` to ``epsilon_end``; ties break towards the lower action.
Truncation (time limit) bootstraps; termination does not.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted


class TabularQLearner(BaseEstimator):
    def __init__(self, n_states: int = 160, n_actions: int = 6, alpha: float = 0.2,
                 gamma: float = 0.95, epsilon_start: float = 0.5, epsilon_end: float = 0.05,
                 n_episodes: int = 10, random_state: int = 0) -> None:
        self.n_states = n_states
        self.n_actions = n_actions
        self.alpha = alpha
        self.gamma = gamma
        self.epsilon_start = epsilon_start
        self.epsilon_end = epsilon_end
        self.n_episodes = n_episodes
        self.random_state = random_state

    def _check(self) -> None:
        if not (0 < self.alpha <= 1 and 0 <= self.gamma < 1):
            raise ValueError(f"need 0 < alpha <= 1 and 0 <= gamma < 1, got {self.alpha}, "
                             f"{self.gamma}")
        if not (0 <= self.epsilon_end <= self.epsilon_start <= 1) or self.n_episodes < 1:
            raise ValueError(f"need 0 <= epsilon_end <= epsilon_start <= 1 and n_episodes >= 1, "
                             f"got {self.epsilon_end}, {self.epsilon_start}, {self.n_episodes}")

    def fit(self, env: Any, y: None = None) -> TabularQLearner:
        """Learn from ``n_episodes`` batches of ``env``; ``curve_`` holds one row per batch."""
        self._check()
        rng = np.random.default_rng(self.random_state)
        self.q_ = np.zeros((self.n_states, self.n_actions))
        self.visits_ = np.zeros((self.n_states, self.n_actions), dtype=np.int64)
        self.curve_: list[dict[str, float]] = []
        for episode in range(self.n_episodes):
            frac = episode / max(self.n_episodes - 1, 1)
            eps = self.epsilon_start + frac * (self.epsilon_end - self.epsilon_start)
            self.curve_.append(self._episode(env, rng, eps, int(rng.integers(2**31))))
        return self

    def _episode(self, env: Any, rng: np.random.Generator, eps: float, seed: int) -> dict:
        obs, info = env.reset(seed=seed)
        n = len(obs)
        ret, engaged = np.zeros(n), np.zeros(n, dtype=bool)
        success, collision = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        while not env.finished:
            greedy = np.argmax(self.q_[obs], axis=1)
            explore = rng.random(n) < eps
            act = np.where(explore, rng.integers(0, self.n_actions, n), greedy)
            nxt, reward, terminated, truncated, info = env.step(act)
            active = info["active"]
            if active.any():
                self._update(obs[active], act[active], reward[active], nxt[active],
                             terminated[active])
            ret += reward
            engaged |= active
            success |= info["success"]
            collision |= info["collision"]
            obs = nxt
        k = max(int(engaged.sum()), 1)
        return {"epsilon": float(eps), "engaged": int(engaged.sum()),
                "mean_return": float(ret[engaged].sum() / k),
                "success_rate": float(success[engaged].sum() / k),
                "collision_rate": float(collision[engaged].sum() / k)}

    def _update(self, s, a, r, s2, terminal) -> None:
        target = r + self.gamma * np.where(terminal, 0.0, self.q_[s2].max(axis=1))
        delta = target - self.q_[s, a]
        flat = s * self.n_actions + a
        sums = np.bincount(flat, delta, self.q_.size)
        counts = np.bincount(flat, minlength=self.q_.size)
        seen = counts > 0
        q = self.q_.reshape(-1)
        q[seen] += self.alpha * sums[seen] / counts[seen]
        self.visits_.reshape(-1)[:] += counts

    def predict(self, obs: np.ndarray) -> np.ndarray:
        """Greedy actions (N,) for observations (N,)."""
        check_is_fitted(self, "q_")
        obs = np.asarray(obs, dtype=np.int64)
        if obs.min(initial=0) < 0 or obs.max(initial=0) >= self.n_states:
            raise ValueError(f"observations must be in 0..{self.n_states - 1}, got "
                             f"{obs.min()}..{obs.max()}")
        return np.argmax(self.q_[obs], axis=1)

    def to_json(self) -> str:
        check_is_fitted(self, "q_")
        return json.dumps({"params": self.get_params(), "q": np.round(self.q_, 6).tolist(),
                           "visits": self.visits_.tolist(), "curve": self.curve_})

    @classmethod
    def from_json(cls, text: str) -> TabularQLearner:
        data = json.loads(text)
        model = cls(**data["params"])
        model.q_ = np.asarray(data["q"], dtype=np.float64)
        model.visits_ = np.asarray(data["visits"], dtype=np.int64)
        model.curve_ = list(data["curve"])
        if model.q_.shape != (model.n_states, model.n_actions):
            raise ValueError(f"Q table shape {model.q_.shape} differs from "
                             f"({model.n_states}, {model.n_actions})")
        return model
