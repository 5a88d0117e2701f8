"""Parameters of the chosen terms by least squares."""

from __future__ import annotations

import numpy as np


def least_squares(A: np.ndarray, y: np.ndarray) -> np.ndarray:
    if A.shape[1] == 0:
        return np.empty(0)
    theta, *_ = np.linalg.lstsq(A, y, rcond=None)
    return theta
