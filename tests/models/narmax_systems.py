"""Known polynomial systems shared by the NARMAX tests (generated, noise-free)."""

from __future__ import annotations

import numpy as np

#: The published 21-term colour-turning polynomial (u1..u11 laser sectors, c colour 1/2).
COLOUR_TURNING = [
    ((), 3.839), (("u4",), -0.661), (("u5",), -0.212), (("u7",), 0.650), (("u8",), -2.413),
    (("u4", "u4"), -0.093), (("u5", "u5"), 0.150), (("u7", "u7"), -0.002),
    (("u8", "u8"), 0.050), (("u4", "u5"), -0.202), (("u4", "u6"), -0.098),
    (("u4", "u7"), -0.546), (("u4", "u8"), 1.121), (("u5", "u6"), -0.249),
    (("u5", "u7"), 0.076), (("u6", "u7"), -0.129), (("u6", "u8"), 0.130), (("c",), -1.469),
    (("c", "u5"), 0.263), (("c", "u6"), 0.369), (("c", "u7"), 0.280)]
COLOUR_NAMES = [f"u{k}" for k in range(1, 12)] + ["c"]


def colour_turning_data(n: int = 2000, low: float = 0.0, high: float = 1.5, seed: int = 0
                        ) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = rng.uniform(low, high, (n, 12))
    X[:, 11] = rng.integers(1, 3, n)
    return X, evaluate(COLOUR_TURNING, COLOUR_NAMES, X)


def evaluate(poly, names, X) -> np.ndarray:
    col = {name: X[:, k] for k, name in enumerate(names)}
    out = np.zeros(len(X))
    for factors, c in poly:
        out += c * np.prod([col[f] for f in factors], axis=0) if factors else c
    return out


def monomials(model) -> list[tuple[tuple[str, int], ...]]:
    """A fitted model's terms as sorted tuples of (variable, lag), repeated by power."""
    return [tuple(sorted((f[0], f[1]) for f in model.factors(t) for _ in range(f[2])))
            for t in model.terms_]
