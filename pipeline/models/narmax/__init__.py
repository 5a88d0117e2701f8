"""Polynomial NARMAX/ARMAX models chosen by FROLS with error reduction ratios."""

from pipeline.models.narmax.regressor import NarmaxRegressor

__all__ = ["NarmaxRegressor"]
