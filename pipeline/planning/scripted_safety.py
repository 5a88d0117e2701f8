"""Issue 11's scripted safety layer as the wayfinder's ``safety`` hook.

:class:`pipeline.sim.safety.SafetyLayer` wraps a controller that reads sensor columns; the
wayfinder instead hands its hook the path follower's commands and the front laser's scan
(``Wayfinder(safety=...)``: ``(commands (N, 2), ranges (N, B)) -> commands``). This adapter
feeds those commands to the layer as its "controller", so the layer's whole rule — slow at
"avoidance needed", stop and yield at "dangerous", turn away after ``yield_s``, back off at
"terminal", hold for ``hold_s`` — is the same code that runs in ``replay_people``, not a copy.
"""

from __future__ import annotations

import numpy as np

from pipeline.sim.safety import SafetyLayer, SafetyPolicy
from pipeline.sim.sensors import Laser


class ScriptedSafety:
    """``(commands, ranges) -> commands`` through a :class:`SafetyLayer` reading ``laser``'s
    scan; ``dt`` is the control period. ``layer`` keeps the per-robot counts (``overridden``,
    ``slowed``, ``engagements``)."""

    def __init__(self, laser: Laser, dt: float, policy: SafetyPolicy | None = None) -> None:
        self._pending: np.ndarray | None = None
        self.layer = SafetyLayer(self._commands, laser, n_inner=0, dt=dt, policy=policy)

    def _commands(self, _readings: np.ndarray) -> np.ndarray:
        return self._pending

    def reset(self, n: int | None = None) -> None:
        self.layer.reset(n)

    def __call__(self, commands: np.ndarray, ranges: np.ndarray) -> np.ndarray:
        commands = np.asarray(commands, dtype=np.float64)
        ranges = np.asarray(ranges, dtype=np.float64)
        if ranges.shape != (len(commands), self.layer.laser.n_beams):
            raise ValueError(f"ScriptedSafety: ranges {ranges.shape} do not match "
                             f"{len(commands)} robots x {self.layer.laser.n_beams} beams")
        self._pending = commands
        return self.layer(ranges)
