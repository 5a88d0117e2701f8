"""Compiled twin of :func:`pipeline.features.scan_motion.residuals_numpy` (same results): the
loop runs it for every robot at every step, where numpy's temporaries dominate."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def residuals_kernel(now, then, shift, window, max_gap, out):  # pragma: no cover - compiled
    n, b = now.shape[0], now.shape[1]
    for i in range(n):
        for j in range(b):
            px, py = now[i, j, 0], now[i, j, 1]
            best = math.inf
            if not (math.isnan(px) or math.isnan(py)):
                for s in range(-window, window + 1):
                    k = j + shift[i] + s
                    if k < 0 or k >= b - 1:
                        continue
                    ax, ay = then[i, k, 0], then[i, k, 1]
                    ex, ey = then[i, k + 1, 0] - ax, then[i, k + 1, 1] - ay
                    ee = ex * ex + ey * ey
                    if ee < max_gap * max_gap:
                        u = ((px - ax) * ex + (py - ay) * ey) / max(ee, 1e-12)
                        u = min(max(u, 0.0), 1.0)
                        d = math.hypot(px - ax - u * ex, py - ay - u * ey)
                    else:
                        d = math.hypot(px - ax, py - ay)
                    if d < best:  # NaN (no earlier hit) never wins, as np.fmin skips it
                        best = d
            out[i, j] = best if best < math.inf else np.nan
