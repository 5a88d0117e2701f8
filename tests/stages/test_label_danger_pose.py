"""label_danger takes the scanner's pose from the scan table; params override its yaw."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from stages.label_danger import Params, laser_pose


def table(x: float, y: float, yaw: float, n: int = 3) -> pd.DataFrame:
    return pd.DataFrame({"laser_x": [x] * n, "laser_y": [y] * n, "laser_yaw": [yaw] * n})


def test_the_tables_pose_is_used_unless_params_name_a_yaw() -> None:
    assert laser_pose(table(0.1, -0.2, 0.3), "log", Params()) == (0.3, (0.1, -0.2))
    override = Params(yaw_offset_deg={"log": 90.0})
    assert laser_pose(table(0.1, -0.2, 0.3), "log", override) == (math.pi / 2, (0.1, -0.2))
    assert laser_pose(table(np.nan, np.nan, np.nan), "log", Params()) == (0.0, (0.0, 0.0))
    assert laser_pose(pd.DataFrame({"v": [0.0]}), "log", Params()) == (0.0, (0.0, 0.0))


def test_a_pose_that_changes_within_a_log_is_an_error() -> None:
    moving = pd.concat([table(0.1, 0.0, 0.0, 2), table(0.2, 0.0, 0.0, 2)])
    with pytest.raises(ValueError, match="log: the laser pose changes within the log"):
        laser_pose(moving, "log", Params())
