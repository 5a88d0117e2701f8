"""DAgger helpers: visited states labelled by the UCI rule, in the real log's feature names."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline.io.uci import ACTIONS
from pipeline.sim.dagger import aggregate, demonstrator_labels, ring_features


def ring(front: float, left: float, rest: float = 3.0) -> np.ndarray:
    r = np.full(24, rest)
    r[10:15] = front  # S11..S15
    r[17:20] = left  # S18..S20
    return r


def test_ring_features_are_the_simplified_distances():
    readings = np.vstack([ring(2.0, 0.6), ring(0.5, np.inf)])
    X = ring_features(readings, "4")
    assert list(X.columns) == ["SD_front", "SD_left", "SD_right", "SD_back"]
    assert X["SD_front"].tolist() == [2.0, 0.5]
    assert X["SD_left"].tolist() == [0.6, 5.0]  # no echo reads 5 m, as in the log
    with pytest.raises(ValueError, match="24"):
        ring_features(readings[:, :20], "4")


def test_the_rule_labels_the_visited_states():
    readings = np.vstack([ring(0.5, 0.6), ring(2.0, 0.3), ring(2.0, 0.6), ring(2.0, 1.5)])
    assert demonstrator_labels(readings).tolist() == [
        "Sharp-Right-Turn", "Slight-Right-Turn", "Move-Forward", "Slight-Left-Turn"]
    X0 = pd.DataFrame({"SD_front": [1.0], "SD_left": [0.7], "SD_right": [1.0],
                       "SD_back": [1.0]})
    X, y = aggregate(X0, np.array(["Move-Forward"]), readings, "4")
    assert len(X) == 5 and y[0] == "Move-Forward" and set(y) <= set(ACTIONS)
    assert y[1:].tolist() == demonstrator_labels(readings).tolist()
