"""Plain FROLS against sysidentpy 0.9's FROLS on shared examples (optional reference: skipped
when sysidentpy is not installed; it is never a pipeline dependency)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from pipeline.models.narmax import NarmaxRegressor
from pipeline.models.narmax.examples import narx_example
from tests.models.narmax_systems import (
    COLOUR_NAMES,
    COLOUR_TURNING,
    colour_turning_data,
    monomials,
)

sysidentpy = pytest.importorskip("sysidentpy")
from sysidentpy.basis_function import Polynomial  # noqa: E402
from sysidentpy.model_structure_selection import FROLS  # noqa: E402
from sysidentpy.parameter_estimation import LeastSquares  # noqa: E402


@pytest.fixture(autouse=True, scope="module")
def _one_blas_thread():
    """Small matrices on a shared 2-core machine: BLAS threads only spin."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        yield

def _reference_terms(model, names: list[str], output: str) -> list[tuple]:
    """sysidentpy codes (1001 = y(k-1), 2002 = x1(k-2), 0 = none) as our monomials."""
    out = []
    for row in model.final_model:
        factors = []
        for code in (int(c) for c in row if int(c)):
            var, lag = divmod(code, 1000)
            factors.append((output if var == 1 else names[var - 2], lag))
        out.append(tuple(sorted(factors)))
    return out


@pytest.mark.parametrize("mode", ["fixed", "aic"])
def test_same_terms_order_and_err_as_sysidentpy(mode):
    X, y = narx_example(n=1500)
    kw = ({"order_selection": False, "n_terms": 12} if mode == "fixed" else
          {"order_selection": True, "n_info_values": 20, "info_criteria": "aic"})
    ref = FROLS(ylag=2, xlag=[[1, 2]] * 3, basis_function=Polynomial(degree=2),
                estimator=LeastSquares(), model_type="NARMAX", **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref.fit(X=X, y=y[:, None])
    ours = NarmaxRegressor(degree=2, input_lags=(1, 2), output_lags=(1, 2),
                           input_names=["x1", "x2", "x3"],
                           **({"n_terms": 12} if mode == "fixed" else
                              {"criterion": "aic", "criterion_rule": "first",
                               "max_terms": 20})).fit(X, y)
    expected = _reference_terms(ref, ["x1", "x2", "x3"], "y")
    assert [tuple(sorted(t)) for t in monomials(ours)] == expected
    np.testing.assert_allclose(ours.err_, np.ravel(ref.err)[:len(expected)], atol=1e-8)
    np.testing.assert_allclose(ours.coef_, np.ravel(ref.theta), atol=1e-8)


def test_sysidentpy_takes_the_same_impostors_as_plain_frols():
    X, y = colour_turning_data(n=1500)
    # Static map: sysidentpy lags inputs by >= 1, so x(k-1) must be row k: shift the table.
    shifted = np.vstack([X[1:], X[:1]])
    ref = FROLS(xlag=[[1]] * 12, basis_function=Polynomial(degree=2),
                estimator=LeastSquares(), model_type="NFIR", order_selection=False,
                n_terms=21)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref.fit(X=shifted, y=y[:, None])
    ref_terms = set(_reference_terms(ref, COLOUR_NAMES, "w"))
    ours = NarmaxRegressor(degree=2, n_terms=21, input_names=COLOUR_NAMES).fit(X, y)
    ours_terms = {tuple((n, 1) for n, _ in t) for t in monomials(ours)}
    assert ref_terms == ours_terms
    true = {tuple(sorted((f, 1) for f in fs)) for fs, _ in COLOUR_TURNING}
    assert len(true - ref_terms) >= 2  # both miss true terms: the impostors are greedy's
