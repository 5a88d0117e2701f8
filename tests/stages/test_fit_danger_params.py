"""fit_danger's forecast parameters: a gap too short to keep folds apart, and misnamed
ordinal-warning settings, fail when the params are read."""

from __future__ import annotations

import pytest

from pipeline.params import ParamsError, build
from stages.fit_danger import Params, warning_columns

VARIANTS = {"early_warning_ordinal": ["ordinal"], "persistence": ["persistence"]}
MODELS = {"persistence": {"kind": "majority"}}


def test_the_repo_params_build(repo_graph):
    params = repo_graph.params["fit_danger"]
    assert params.forecast_gap_s >= max(params.history_s) + params.horizon_s


def test_a_gap_shorter_than_history_and_horizon_is_refused():
    with pytest.raises(ParamsError, match="forecast_gap_s"):
        build(Params, {"forecast_gap_s": 0.9, "variants": VARIANTS, "models": MODELS},
              "fit_danger")


def test_ordinal_variants_name_their_one_model():
    with pytest.raises(ParamsError, match="ordinal"):
        build(Params, {"variants": {"early_warning_ordinal": ["persistence"]},
                       "models": MODELS}, "fit_danger")
    with pytest.raises(ParamsError, match="danger_ous"):
        build(Params, {"variants": VARIANTS, "models": MODELS,
                       "warning": {"goals": {"danger_ous": 0.8}}}, "fit_danger")


def test_warning_columns_keep_the_forecasts_and_drop_the_copies():
    columns = ["state_now", "left_inner_nearest", "left_inner_nearest_lag0.5",
               "left_inner_nearest_delta0.5", "left_inner_p10_delta0.5", "left_inner_p10",
               "left_inner_rate0.2", "left_inner_rate0.5", "left_inner_ttc0.2",
               "left_inner_ttc0.5", "left_inner_ahead0.5", "left_inner_rrate",
               "ego_left_inner_d0.25", "ego_left_inner_d0.5", "ego_state0.25",
               "kinematic_state0.2", "bnd2", "bnd2_lag0.5", "bnd3_slope0.2", "bnd3_ego1"]
    # issue 11a: the boundary distances (bnd*, their lags included) are kept; the parts'
    # rates and extrapolations, and the ego part distances off the horizon, are left out
    assert warning_columns(columns, (0.2, 0.5), 0.5) == [
        "state_now", "left_inner_nearest", "left_inner_ttc0.5", "left_inner_rrate",
        "ego_left_inner_d0.5", "ego_state0.25", "kinematic_state0.2", "bnd2", "bnd2_lag0.5",
        "bnd3_slope0.2", "bnd3_ego1"]
