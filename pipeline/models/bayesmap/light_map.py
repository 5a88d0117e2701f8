"""BM_light, the light map: location Lum_t ∈ 0..7 (the sector of the brightest light sensor,
a Dirac localisation term: see :mod:`interaction`), action Rot, prediction term
P(Lum_t+dt | Lum_t Rot) a Gaussian over the (circular) change of Lum per (Lum_t, Rot) — the
BM_prox Gaussian term with 8 directions and a single distance value. Behaviours:

* ``phototaxis``: goal Lum 4 (the light ahead);
* ``photophobia``: goal Lum 0 (the light behind; the paper's Lum 7, which numbers sectors
  differently).

With a Dirac localisation the question P(Rot | Lum_t, Lum_t+dt = goal) is a table lookup.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.models.bayesmap.interaction import N_LUM
from pipeline.models.bayesmap.inversion import goal_table, known_location_table
from pipeline.models.bayesmap.terms import GaussianTransition

LIGHT_GOALS = {"phototaxis": 4, "photophobia": 0}


def fit_light_term(lum_t: np.ndarray, rot: np.ndarray, lum_t1: np.ndarray,
                   min_var: float = 0.1, shrinkage: float = 5.0) -> GaussianTransition:
    """P(Lum_t+dt | Lum_t Rot) from (Lum_t, action index, Lum_t+dt) samples."""
    return GaussianTransition(n_dir=N_LUM, n_prox=1, n_actions=3, min_var=min_var,
                              shrinkage=shrinkage).fit(np.c_[lum_t, rot], lum_t1)


@dataclass
class BMLight:
    """The learned prediction term and, per behaviour, P(Rot | Lum_t) (8, 3)."""

    prediction: GaussianTransition
    dt: float

    def __post_init__(self) -> None:
        self.tables = {}
        for name, lum in LIGHT_GOALS.items():
            goal = np.zeros(N_LUM)
            goal[lum] = 1.0
            self.tables[name] = known_location_table(goal_table(self.prediction.table_, goal))

    def action_distribution(self, behaviour: str, lum: int) -> np.ndarray:
        return self.tables[behaviour][int(lum)]
