"""The prey of the robot-following task: a foot-bot driving at random wheel speeds.

Every ``hold_steps`` control steps (40 in the thesis: 4 s) each wheel of each prey gets a new
speed drawn uniformly in [min_speed, max_speed]. The first published batches used
min_speed = 0; the "less static" prey (and the public code) uses 5 cm/s. Its top speed is the
predator's, 15 cm/s. The prey does not sense: it bumps into walls until the next draw.
"""

from __future__ import annotations

import numpy as np


class RandomWheelPrey:
    """Wheel speeds (n, 2) in m/s for n preys, redrawn every ``hold_steps`` calls."""

    def __init__(self, n: int, rng: np.random.Generator, min_speed: float | np.ndarray = 0.05,
                 max_speed: float = 0.15, hold_steps: int = 40) -> None:
        """``min_speed`` a scalar or one per prey (n,)."""
        low = np.broadcast_to(np.asarray(min_speed, np.float64), (max(n, 0),))
        if not np.all((low >= 0.0) & (low <= max_speed)) or hold_steps < 1 or n < 1:
            raise ValueError(f"need n ≥ 1, 0 ≤ min_speed ≤ max_speed and hold_steps ≥ 1, got "
                             f"n={n}, min_speed={min_speed}, max_speed={max_speed}, "
                             f"hold_steps={hold_steps}")
        self.n, self.rng = int(n), rng
        self.min_speed, self.max_speed, self.hold_steps = low[:, None], max_speed, int(hold_steps)
        self.steps = 0
        self.current = np.zeros((self.n, 2))

    def wheels(self) -> np.ndarray:
        """The speeds for this control step (a new draw on steps 0, hold, 2·hold, ...)."""
        if self.steps % self.hold_steps == 0:
            self.current = self.rng.uniform(self.min_speed, self.max_speed, (self.n, 2))
        self.steps += 1
        return self.current
