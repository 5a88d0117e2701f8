"""DAgger helpers: the demonstrator's labels for states a learned controller visited.

A model fitted on the real log only ever saw the states the demonstrator drove through; its own
small mistakes take it to states nobody labelled, where it errs more (covariate shift). DAgger
(Ross, Gordon and Bagnell 2011) drives the learned controller, asks the demonstrator what it
would have done in every state visited, adds those labels to the training set and refits.
The demonstrator here is the rule that labelled the real UCI log, read from the simulated
24-sonar ring; the features are the ones the models were fitted on (the simplified distances
as arc minima). No model is imported: the stage brings its own.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.features.coarse_coding import UCI_ARCS, arc_minima
from pipeline.io.uci import SENSOR_COLUMNS
from pipeline.sim.controllers import UciWallFollower

#: Sensor configuration -> its feature count in SENSOR_COLUMNS.
FEATURE_COUNTS = {"24": 24, "4": 4, "2": 2}


def ring_features(readings: np.ndarray, config: str, no_echo: float = 5.0) -> pd.DataFrame:
    """Features of configuration ``config`` ("24", "4" or "2") from (M, 24) ring readings,
    named as in the real log (non-finite readings read as ``no_echo``, as the log has them)."""
    if config not in FEATURE_COUNTS:
        raise ValueError(f"config must be one of {sorted(FEATURE_COUNTS)}, got {config!r}")
    ring = np.array(readings, dtype=np.float64)
    if ring.ndim != 2 or ring.shape[1] != 24:
        raise ValueError(f"readings must be (M, 24) sonar rings, got shape {ring.shape}")
    ring[~np.isfinite(ring)] = no_echo
    columns = list(SENSOR_COLUMNS[FEATURE_COUNTS[config]])
    if config == "24":
        return pd.DataFrame(ring, columns=columns)
    return pd.DataFrame(arc_minima(ring, {c: UCI_ARCS[c] for c in columns}), columns=columns)


def demonstrator_labels(readings: np.ndarray) -> np.ndarray:
    """What the UCI rule would have done in each of the (M, 24) ring readings."""
    return UciWallFollower().actions(np.asarray(readings, dtype=np.float64))


def aggregate(X: pd.DataFrame, y: np.ndarray, readings: np.ndarray, config: str
              ) -> tuple[pd.DataFrame, np.ndarray]:
    """The training set ``(X, y)`` with the visited states, labelled by the demonstrator."""
    new_X = ring_features(readings, config)[list(X.columns)]
    new_y = demonstrator_labels(readings)
    return (pd.concat([X, new_X], ignore_index=True),
            np.concatenate([np.asarray(y, dtype=str), np.asarray(new_y, dtype=str)]))
