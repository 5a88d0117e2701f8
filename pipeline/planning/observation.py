"""The avoidance policy's discrete observation and its (v, ω) action primitives.

Observation = (left danger level, right danger level, obstacle kind, goal direction):

* danger level per side: 0 = safe or nothing in view, 1 = avoidance needed, 2 = dangerous,
  3 = terminal (the five danger states with the two harmless ones merged);
* kind: 0 static, 1 moving (a person), of the worse side's obstacle;
* goal direction: the bearing of the path point ``goal_ahead_m`` ahead, in 5 bins with edges
  ±15° and ±60°.

160 states in all, encoded as one integer (:func:`encode`).
"""

from __future__ import annotations

import numpy as np

from pipeline.features.danger import SAFE

N_LEVELS, N_KINDS = 4, 2
GOAL_EDGES_DEG = (-60.0, -15.0, 15.0, 60.0)
N_GOAL = len(GOAL_EDGES_DEG) + 1
N_OBS = N_LEVELS * N_LEVELS * N_KINDS * N_GOAL
ACTION_NAMES = ("ahead", "veer_left", "veer_right", "spin_left", "spin_right", "back_off")


def actions(cruise: float) -> np.ndarray:
    """(6, 2) commands (v m/s, ω rad/s) of the primitives, by ``ACTION_NAMES``. Backing off
    buys time against a person who keeps walking (people here do not react)."""
    return np.array([[cruise, 0.0], [cruise, 1.5], [cruise, -1.5], [0.0, 2.0],
                     [0.0, -2.0], [-0.5 * cruise, 0.0]])


def levels(side_states: np.ndarray) -> np.ndarray:
    return np.clip(np.asarray(side_states) - SAFE, 0, N_LEVELS - 1)


def goal_bin(bearing: np.ndarray) -> np.ndarray:
    return np.searchsorted(np.radians(GOAL_EDGES_DEG), bearing)


def encode(side_states: np.ndarray, moving: np.ndarray, bearing: np.ndarray) -> np.ndarray:
    """Observation integers (N,) from side states (N, 2), per-side moving flags (N, 2) and the
    goal bearing (N,) in radians."""
    lv = levels(side_states)
    worse = np.argmax(np.asarray(side_states), axis=1)
    kind = np.asarray(moving)[np.arange(len(lv)), worse].astype(np.int64)
    return ((lv[:, 0] * N_LEVELS + lv[:, 1]) * N_KINDS + kind) * N_GOAL + goal_bin(bearing)


def decode(obs: int) -> dict[str, int]:
    obs, g = divmod(int(obs), N_GOAL)
    obs, kind = divmod(obs, N_KINDS)
    left, right = divmod(obs, N_LEVELS)
    return {"left": left, "right": right, "kind": kind, "goal": g}
