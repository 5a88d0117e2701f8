"""Published NARMAX inputs from scans, and the sector-policy controller adapter."""

from __future__ import annotations

import math

import numpy as np

from pipeline.features.narmax_inputs import input_matrix, sector_matrix
from pipeline.sim.controllers import SectorPolicyController


def _scan(n_beams: int = 241):
    angle_min = -math.radians(120)
    return angle_min, math.radians(240) / (n_beams - 1)


def test_sectors_rightmost_first_and_reduced_inputs():
    angle_min, inc = _scan()
    ranges = np.full((1, 241), np.inf)
    angles = angle_min + inc * np.arange(241)
    ranges[0, angles < -math.radians(100)] = 0.5  # something near, far right only
    U = sector_matrix(ranges, angle_min, inc, 0.02, 4.0)
    assert U.shape == (1, 11)
    assert U[0, 0] < 0.6 and np.allclose(U[0, 2:], 1.5)  # clipped at 1.5 m elsewhere
    X = input_matrix(U, ["uhat1", "uhat2", "u11"])
    np.testing.assert_allclose(X[0], [U.min(), U[0, 0], 1.5])


def test_sector_policy_controller_feeds_the_policy_sectors():
    angle_min, inc = _scan()
    seen = []

    def policy(U):
        seen.append(U)
        return np.column_stack([np.full(len(U), 0.1), U[:, 0] - U[:, 10]])

    ctl = SectorPolicyController(policy, angle_min, inc, 0.02, 4.0)
    readings = np.full((2, 241), 3.0)
    readings[1, :20] = 0.4  # robot 1: something near on the right: u1 < u11
    out = ctl(readings)
    assert out.shape == (2, 2) and seen[0].shape == (2, 11)
    assert out[0, 1] == 0.0 and out[1, 1] < 0.0
