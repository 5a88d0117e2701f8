"""The published NARMAX robot-training models and results (../shared/notes/narmax-published.md),
as data, for comparison in the report and for generating known systems in tests."""

from __future__ import annotations

import numpy as np

#: E1, per region: (output, {term: coefficient}); û1 = min sector, û2 = rightmost sector.
E1_WALL = {
    "A": {"v": {"1": 0.001, "uhat1": 0.198},
          "omega": {"1": 1.459, "uhat1": -2.936, "uhat2": -0.632}},
    "B": {"v": {"1": -0.002, "uhat1": 0.205}, "omega": {"1": 0.979, "uhat1": -1.980}},
    "C": {"v": {"1": 0.002, "uhat1": 0.196, "uhat2": -0.400},
          "omega": {"1": 0.182, "uhat1": -0.510}},
}
E1_REGIONS = {"A": "concave corners", "B": "straight walls", "C": "convex corners"}

#: E3: ω = 0.183 − 0.187 u4 − 0.137 u5 − 0.021 u6 − 0.045 u7 + 0.265 u8 (v = 0.1 m/s).
E3_AVOID = {"1": 0.183, "u4": -0.187, "u5": -0.137, "u6": -0.021, "u7": -0.045, "u8": 0.265}

#: Published closed-loop counts: (successes, runs).
CLOSED_LOOP = {"e3_boxes": (17, 20), "e3_left_corner": (16, 16), "e3_right_corner": (16, 16)}

#: E4: the 21-term colour-turning polynomial (u1..u11 sectors, c = 1 green, 2 red).
COLOUR_TURNING: list[tuple[tuple[str, ...], float]] = [
    ((), 3.839), (("u4",), -0.661), (("u5",), -0.212), (("u7",), 0.650), (("u8",), -2.413),
    (("u4", "u4"), -0.093), (("u5", "u5"), 0.150), (("u7", "u7"), -0.002),
    (("u8", "u8"), 0.050), (("u4", "u5"), -0.202), (("u4", "u6"), -0.098),
    (("u4", "u7"), -0.546), (("u4", "u8"), 1.121), (("u5", "u6"), -0.249),
    (("u5", "u7"), 0.076), (("u6", "u7"), -0.129), (("u6", "u8"), 0.130), (("c",), -1.469),
    (("c", "u5"), 0.263), (("c", "u6"), 0.369), (("c", "u7"), 0.280)]
COLOUR_NAMES = [f"u{k}" for k in range(1, 12)] + ["c"]


def evaluate(poly: list[tuple[tuple[str, ...], float]], names: list[str], X: np.ndarray
             ) -> np.ndarray:
    """A polynomial given as (factors, coefficient) pairs, on the columns of X named ``names``."""
    col = {name: X[:, k] for k, name in enumerate(names)}
    out = np.zeros(len(X))
    for factors, c in poly:
        out += c * np.prod([col[f] for f in factors], axis=0) if factors else c
    return out


def colour_turning_data(n: int = 2000, low: float = 0.0, high: float = 1.5, seed: int = 0
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free ω from the 21-term polynomial: u1..u11 uniform on [low, high], c in {1, 2}."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(low, high, (n, 12))
    X[:, 11] = rng.integers(1, 3, n)
    return X, evaluate(COLOUR_TURNING, COLOUR_NAMES, X)


class PublishedPolynomial:
    """A published polynomial as a static model: ``predict_array(X)`` on columns ``names``
    (what the closed-loop adapters call), so it drives beside the fitted ones."""

    def __init__(self, poly: list[tuple[tuple[str, ...], float]], names: list[str]):
        self.poly, self.names = poly, list(names)

    @classmethod
    def from_terms(cls, terms: dict[str, float], names: list[str]) -> PublishedPolynomial:
        """From {"1": c0, "u4": c4, ...} (linear terms, as ``E3_AVOID``)."""
        return cls([((), c) if t == "1" else ((t,), c) for t, c in terms.items()], names)

    def predict_array(self, X: np.ndarray) -> np.ndarray:
        return evaluate(self.poly, self.names, np.asarray(X, dtype=np.float64))
