"""Perception regions by k-means, and one model per region switched by the nearest centre.

The coarse-coded laser (11 sector means) is clustered into k regions; at run time each scan
goes to the region of its nearest centre (Euclidean) and that region's models give the
command. Regions of a wall follower come out as "concave corner", "straight wall", "convex
corner" — the robot's own map of situations, readable from the centre profiles.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


def nearest_centre(U: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Index of the nearest centre (Euclidean) per row of U."""
    U = np.asarray(U, dtype=np.float64)
    d2 = (U * U).sum(1)[:, None] - 2.0 * U @ centres.T + (centres * centres).sum(1)[None, :]
    return np.argmin(d2, axis=1)


def kmeans_regions(U: np.ndarray, n_regions: int, seed: int, n_init: int = 10
                   ) -> np.ndarray:
    """Centres (k, d) of k-means on U, ordered by their mean value (nearest things first), so
    region A is the most cluttered view whatever the seed."""
    from sklearn.cluster import KMeans  # heavy: imported when fitting only

    U = np.asarray(U, dtype=np.float64)
    if len(U) < n_regions:
        raise ValueError(f"{len(U)} samples cannot make {n_regions} regions")
    km = KMeans(n_clusters=n_regions, n_init=n_init, random_state=seed).fit(U)
    centres = km.cluster_centers_
    return centres[np.argsort(centres.mean(axis=1), kind="stable")]


def region_names(k: int) -> list[str]:
    return [chr(ord("A") + i) for i in range(k)]


class RegionController:
    """k-means regions of the perception U, and per region a clone of each output's model.

    ``fit(U, X, Y)``: U (n, d) perception to cluster, X (n, p) DataFrame of model inputs,
    Y mapping output name -> (n,) target. ``predict(U, X)`` -> (n, n_outputs) in the
    outputs' order. ``estimators`` maps output name -> an unfitted model with fit/predict
    (cloned per region by deepcopy)."""

    def __init__(self, estimators: Mapping[str, Any], n_regions: int = 3, seed: int = 0,
                 n_init: int = 10, min_samples: int = 20) -> None:
        self.estimators = estimators
        self.n_regions = n_regions
        self.seed = seed
        self.n_init = n_init
        self.min_samples = min_samples

    def fit(self, U: Any, X: Any, Y: Mapping[str, Any]) -> RegionController:
        U = np.asarray(U, dtype=np.float64)
        if len(U) != len(X):
            raise ValueError(f"U has {len(U)} rows but X has {len(X)}")
        self.centres_ = kmeans_regions(U, self.n_regions, self.seed, self.n_init)
        labels = nearest_centre(U, self.centres_)
        self.outputs_ = list(Y)
        self.models_: list[dict[str, Any]] = []
        self.counts_ = np.bincount(labels, minlength=self.n_regions)
        for r in range(self.n_regions):
            rows = np.flatnonzero(labels == r)
            if len(rows) < self.min_samples:
                raise ValueError(f"region {region_names(self.n_regions)[r]} has {len(rows)} "
                                 f"samples, fewer than min_samples = {self.min_samples}")
            Xr = X.iloc[rows] if hasattr(X, "iloc") else np.asarray(X)[rows]
            self.models_.append({
                out: copy.deepcopy(self.estimators[out]).fit(Xr, np.asarray(Y[out])[rows])
                for out in self.outputs_})
        return self

    def region(self, U: Any) -> np.ndarray:
        return nearest_centre(np.asarray(U, dtype=np.float64), self.centres_)

    def predict(self, U: Any, X: Any) -> np.ndarray:
        labels = self.region(U)
        out = np.full((len(labels), len(self.outputs_)), np.nan)
        for r in np.unique(labels):
            rows = np.flatnonzero(labels == r)
            Xr = X.iloc[rows] if hasattr(X, "iloc") else np.asarray(X)[rows]
            for k, name in enumerate(self.outputs_):
                out[rows, k] = self.models_[r][name].predict(Xr)
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "region_controller", "centres": self.centres_.tolist(),
                "outputs": self.outputs_, "counts": self.counts_.tolist(),
                "regions": [{out: m.to_dict() for out, m in models.items()}
                            for models in self.models_]}

    @classmethod
    def from_dict(cls, data: dict[str, Any], model_type: Any) -> RegionController:
        if data.get("kind") != "region_controller":
            raise ValueError(f"not a stored region controller (kind {data.get('kind')!r})")
        obj = cls(estimators={}, n_regions=len(data["centres"]))
        obj.centres_ = np.asarray(data["centres"], dtype=np.float64)
        obj.outputs_ = list(data["outputs"])
        obj.counts_ = np.asarray(data.get("counts", []), dtype=np.int64)
        obj.models_ = [{out: model_type.from_dict(m) for out, m in region.items()}
                       for region in data["regions"]]
        return obj


def centre_table(centres: np.ndarray, names: Sequence[str]) -> list[dict[str, Any]]:
    """One row per region: its name and the centre's value per perception column."""
    return [{"region": region_names(len(centres))[r],
             **{n: float(v) for n, v in zip(names, c, strict=True)}}
            for r, c in enumerate(centres)]
