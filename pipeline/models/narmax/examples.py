"""A known lagged NARX system, shared by the comparison with sysidentpy (a test) and the FROLS
benchmark: five terms over two input lags and two output lags, with a little noise."""

from __future__ import annotations

import numpy as np


def narx_example(n: int = 1500, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(X (n, 3) uniform in [-1, 1], y (n,)) of
    y(t) = 0.5 y(t-1) - 0.2 y(t-2) + 0.8 x1(t-1) + 0.3 x2(t-2) x1(t-1) - 0.4 x3(t-1)^2
           + 0.1 y(t-1) x3(t-2) + e(t),  e ~ N(0, 0.01^2)."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, (n, 3))
    e = rng.normal(0, 0.01, n)
    y = np.zeros(n)
    for t in range(2, n):
        y[t] = (0.5 * y[t - 1] - 0.2 * y[t - 2] + 0.8 * X[t - 1, 0]
                + 0.3 * X[t - 2, 1] * X[t - 1, 0] - 0.4 * X[t - 1, 2] ** 2
                + 0.1 * y[t - 1] * X[t - 2, 2] + e[t])
    return X, y
