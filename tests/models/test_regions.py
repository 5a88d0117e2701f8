"""k-means regions and the region-switching controller."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from pipeline.models.narmax import NarmaxRegressor
from pipeline.models.regions import RegionController, nearest_centre


def test_regions_switch_between_per_region_models():
    rng = np.random.default_rng(0)
    near = rng.uniform(0.3, 0.6, (200, 4))
    far = rng.uniform(1.2, 1.5, (200, 4))
    U = np.vstack([near, far])
    X = pd.DataFrame(U[:, :1], columns=["a"])
    # A different linear law in each situation: one model per region recovers both exactly.
    y = np.where(U.mean(axis=1) < 1.0, 1.0 - 2.0 * U[:, 0], 0.5 * U[:, 0])
    est = {"w": NarmaxRegressor(n_terms=2, input_names=["a"], output_name="w")}
    rc = RegionController(est, n_regions=2, seed=0).fit(U, X, {"w": y})
    assert rc.centres_[0].mean() < rc.centres_[1].mean()  # region A = the nearer view
    np.testing.assert_allclose(rc.predict(U, X)[:, 0], y, atol=1e-8)
    assert list(rc.counts_) == [200, 200]
    loaded = RegionController.from_dict(json.loads(json.dumps(rc.to_dict())), NarmaxRegressor)
    np.testing.assert_allclose(loaded.predict(U, X), rc.predict(U, X))
    np.testing.assert_array_equal(nearest_centre(U, rc.centres_), rc.region(U))
