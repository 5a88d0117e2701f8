"""NarmaxRegressor: exact recovery of known polynomial systems, ERR, criteria, storage."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from pipeline.models.narmax import NarmaxRegressor
from pipeline.models.narmax.basis import candidate_terms, dependent_terms, term_matrix
from pipeline.models.narmax.frols import frols, information_criterion
from tests.models.narmax_systems import (
    COLOUR_NAMES,
    COLOUR_TURNING,
    colour_turning_data,
    monomials,
)


@pytest.fixture(autouse=True, scope="module")
def _one_blas_thread():
    """Small matrices on a shared 2-core machine: BLAS threads only spin."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        yield

def _coef_by_monomial(model) -> dict:
    return dict(zip(monomials(model), model.coef_, strict=True))


def test_static_linear_with_correlated_inputs_is_recovered_exactly():
    rng = np.random.default_rng(1)
    a = rng.uniform(0, 1.5, 500)
    X = np.column_stack([a, 0.8 * a + 0.2 * rng.uniform(0, 1.5, 500), rng.uniform(0, 1.5, 500)])
    y = 0.183 - 0.187 * X[:, 0] + 0.265 * X[:, 1]
    model = NarmaxRegressor(degree=1, err_tol=1e-12).fit(X, y)
    coef = _coef_by_monomial(model)
    assert set(coef) == {(), (("u1", 0),), (("u2", 0),)}
    assert coef[()] == pytest.approx(0.183, abs=1e-8)
    assert coef[(("u1", 0),)] == pytest.approx(-0.187, abs=1e-8)
    assert coef[(("u2", 0),)] == pytest.approx(0.265, abs=1e-8)
    assert model.err_.sum() == pytest.approx(1.0, abs=1e-10)


def test_lagged_degree_two_narx_is_recovered_with_prune():
    rng = np.random.default_rng(2)
    n = 3000
    x = rng.uniform(-1, 1, (n, 2))
    y = np.zeros(n)
    for t in range(2, n):
        y[t] = (0.5 * y[t - 1] - 0.2 * y[t - 2] + 0.8 * x[t - 1, 0]
                + 0.3 * x[t - 2, 1] * x[t - 1, 0] - 0.4 * x[t, 1] ** 2)
    model = NarmaxRegressor(degree=2, input_lags=(0, 1, 2), output_lags=(1, 2), n_terms=5,
                            prune=True, input_names=["a", "b"]).fit(x, y)
    coef = _coef_by_monomial(model)
    expected = {(("y", 1),): 0.5, (("y", 2),): -0.2, (("a", 1),): 0.8,
                (("a", 1), ("b", 2)): 0.3, (("b", 0), ("b", 0)): -0.4}
    assert set(coef) == set(expected)
    for term, value in expected.items():
        assert coef[term] == pytest.approx(value, abs=1e-8)
    # Free run from the first two true outputs reproduces the noise-free system.
    sim = model.simulate(x, y)
    np.testing.assert_allclose(sim[2:], y[2:], atol=1e-7)
    assert np.isnan(sim[:2]).all()


def test_degree_three_static_system():
    rng = np.random.default_rng(3)
    X = rng.uniform(0.1, 1.5, (800, 3))
    y = 1.0 - 0.5 * X[:, 0] ** 3 + 0.25 * X[:, 0] * X[:, 1] * X[:, 2] + 0.1 * X[:, 2]
    model = NarmaxRegressor(degree=3, n_terms=4, prune=True).fit(X, y)
    coef = _coef_by_monomial(model)
    assert coef[(("u1", 0),) * 3] == pytest.approx(-0.5, abs=1e-8)
    assert coef[(("u1", 0), ("u2", 0), ("u3", 0))] == pytest.approx(0.25, abs=1e-8)
    assert len(coef) == 4


@pytest.mark.parametrize("low, high", [(0.0, 1.5), (0.0, 1.0)])
def test_greedy_frols_takes_impostors_and_prune_recovers_the_published_21_terms(low, high):
    X, y = colour_turning_data(low=low, high=high)
    true = {tuple(sorted((f, 0) for f in fs)) for fs, _ in COLOUR_TURNING}
    greedy = NarmaxRegressor(degree=2, n_terms=21, input_names=COLOUR_NAMES).fit(X, y)
    missed = true - set(monomials(greedy))
    assert len(missed) >= 2  # the greedy pass alone stands impostors in for true terms
    model = NarmaxRegressor(degree=2, n_terms=21, prune=True, input_names=COLOUR_NAMES).fit(X, y)
    coef = _coef_by_monomial(model)
    assert set(coef) == true
    for fs, value in COLOUR_TURNING:
        assert coef[tuple(sorted((f, 0) for f in fs))] == pytest.approx(value, abs=1e-8)
    # c in {1, 2}: c² = 3c − 2 is dependent and dropped, keeping c.
    assert model.dropped_dependent_ == ["c(n)²"]


def test_dependency_check_keeps_the_lower_degree_term():
    rng = np.random.default_rng(4)
    R = np.column_stack([rng.integers(1, 3, 300).astype(float), rng.uniform(size=300)])
    terms = candidate_terms(2, 2)  # 1, c, u, c², cu, u²
    dropped = [terms[j] for j in dependent_terms(term_matrix(R, terms))]
    assert dropped == [(0, 0)]


def test_one_pass_criterion_equals_refitting_every_size():
    rng = np.random.default_rng(5)
    P = np.column_stack([np.ones(400), rng.normal(size=(400, 6))])
    y = P @ np.array([0.5, 1.0, -0.7, 0.0, 0.2, 0.0, 0.05]) + 0.1 * rng.normal(size=400)
    sel = frols(P, y, 7)
    for k in range(1, 8):
        A = P[:, sel.order[:k]]
        resid = y - A @ np.linalg.lstsq(A, y, rcond=None)[0]
        assert sel.residual_var[k - 1] == pytest.approx(np.var(resid, ddof=1), rel=1e-9)
        np.testing.assert_allclose(sel.coefficients(k), np.linalg.lstsq(A, y, rcond=None)[0],
                                   atol=1e-10)
    aic = information_criterion("aic", sel.residual_var, 400)
    assert int(np.argmin(aic)) + 1 in (3, 4, 5)
    model = NarmaxRegressor(criterion="bic", input_names=[f"x{k}" for k in range(6)]).fit(
        P[:, 1:], y)
    assert {f[0][0] for f in (model.factors(t) for t in model.terms_) if f} >= {"x0", "x1"}


def test_json_round_trip_and_equation_layout():
    rng = np.random.default_rng(6)
    X = pd.DataFrame(rng.uniform(0, 1.5, (300, 2)), columns=["u4", "u8"])
    y = 0.183 - 0.187 * X["u4"] + 0.265 * X["u8"]
    model = NarmaxRegressor(n_terms=3, output_name="ω").fit(X, y)
    text = model.equation()
    assert text.startswith("ω(n) = +0.183 ")
    assert "− 0.187·u4(n)" in text and "+ 0.265·u8(n)" in text
    data = json.loads(model.to_json())
    assert data["output"] == "ω" and data["terms"][0]["factors"] in ([], [["u4", 0, 1]],
                                                                     [["u8", 0, 1]])
    loaded = NarmaxRegressor.from_json(model.to_json())
    np.testing.assert_allclose(loaded.predict(X), model.predict(X))
    np.testing.assert_allclose(loaded.predict_array(X.to_numpy()), model.predict(X))


def test_groups_keep_lags_inside_each_run():
    x = np.arange(10.0)[:, None] ** 1.5
    y = 2.0 * np.r_[0.0, x[:-1, 0]] + 1.0
    y[[0, 5]] = 1000.0  # run starts: a lag reaching across runs would see these
    groups = np.repeat([0, 1], 5)
    model = NarmaxRegressor(input_lags=(1,), n_terms=2).fit(x, y, groups=groups)
    np.testing.assert_allclose(sorted(model.coef_), [1.0, 2.0], atol=1e-8)
    pred = model.predict(x, groups=groups)
    assert np.isnan(pred[[0, 5]]).all()
    np.testing.assert_allclose(pred[1:5], y[1:5], atol=1e-8)


def test_bad_input_is_named():
    X = np.ones((50, 2))
    X[7, 1] = np.nan
    with pytest.raises(ValueError, match=r"'b' is not finite at row 7"):
        NarmaxRegressor(input_names=["a", "b"]).fit(X, np.arange(50.0))
    with pytest.raises(ValueError, match="too few rows"):
        NarmaxRegressor(degree=2, input_lags=(0, 1, 2)).fit(np.ones((10, 3)), np.arange(10.0))
    with pytest.raises(RuntimeError, match="not fitted"):
        NarmaxRegressor().predict(np.ones((3, 1)))


def test_fixing_a_state_flag_yields_the_sub_controller_inside():
    rng = np.random.default_rng(7)
    X = np.column_stack([rng.uniform(0, 1.5, 600), rng.uniform(-1, 1, 600),
                         rng.integers(0, 2, 600)])
    u, w, s = X.T
    y = -0.033 + 1.016 * w + 0.144 * u + 0.394 * s - 1.051 * s * w - 0.145 * s * u
    model = NarmaxRegressor(degree=2, n_terms=6, prune=True,
                            input_names=["u4", "wr", "s"]).fit(X, y)
    route = model.fix({"s": 0.0})
    door = model.fix({"s": 1.0})
    Z = X[:, :2]
    np.testing.assert_allclose(route.predict(Z), -0.033 + 1.016 * w + 0.144 * u, atol=1e-8)
    np.testing.assert_allclose(door.predict(Z), 0.361 - 0.035 * w - 0.001 * u, atol=1e-8)
    assert "s" not in door.equation() and len(route.terms_) == 3
    with pytest.raises(ValueError, match="cannot fix"):
        model.fix({"nope": 1.0})


@pytest.mark.parametrize("low, high", [(0.0, 1.5), (0.5, 1.5)])
def test_iterative_ofr_recovers_the_published_21_terms_from_the_greedy_model(low, high):
    X, y = colour_turning_data(low=low, high=high)
    true = {tuple(sorted((f, 0) for f in fs)) for fs, _ in COLOUR_TURNING}
    model = NarmaxRegressor(degree=2, n_terms=21, iofr=True, input_names=COLOUR_NAMES).fit(X, y)
    assert true - {tuple(sorted(t)) for t in _greedy_monomials(model)}  # greedy missed some
    coef = _coef_by_monomial(model)
    assert set(coef) == true
    for fs, value in COLOUR_TURNING:
        assert coef[tuple(sorted((f, 0) for f in fs))] == pytest.approx(value, abs=1e-8)
    history = model.refinement_history_
    assert history[0] > 1e-10 * float(y @ y) > 100 * history[-1]  # greedy left a residual
    assert all(b < a for a, b in zip(history, history[1:], strict=False))
    assert sum(model.err_) == pytest.approx(1.0, abs=1e-9)


def _greedy_monomials(model) -> list:
    return [tuple((model.regressors_[j][0], model.regressors_[j][1]) for j in term)
            for term in model.greedy_terms_]


def test_iterative_ofr_keeps_a_model_it_cannot_improve_and_checks_its_options():
    rng = np.random.default_rng(4)
    X = rng.uniform(-1, 1, (400, 3))
    y = 0.5 + 2.0 * X[:, 0] - 1.0 * X[:, 1] * X[:, 2]
    model = NarmaxRegressor(degree=2, n_terms=3, iofr=True).fit(X, y)
    assert model.refinement_history_[-1] == pytest.approx(0.0, abs=1e-18)
    assert len(model.refinement_history_) == 1  # greedy was already exact: no iteration
    assert sorted(monomials(model)) == sorted([(), (("u1", 0),), (("u2", 0), ("u3", 0))])
    with pytest.raises(ValueError, match="one refinement"):
        NarmaxRegressor(degree=2, n_terms=3, iofr=True, prune=True).fit(X, y)
    with pytest.raises(ValueError, match="iofr_pool"):
        NarmaxRegressor(degree=2, n_terms=3, iofr=True, iofr_pool="all").fit(X, y)


def test_frols_takes_forced_terms_first():
    rng = np.random.default_rng(5)
    P = rng.standard_normal((200, 6))
    y = P @ np.array([3.0, 0.0, 0.0, 0.0, 0.0, 0.1])
    free = frols(P, y, 2)
    assert free.order.tolist() == [0, 5]
    forced = frols(P, y, 3, forced=(4,))
    assert forced.order[0] == 4 and set(forced.order[1:]) == {0, 5}
    np.testing.assert_allclose(forced.coefficients(), [0.0, 3.0, 0.1][:1] + [
        3.0 if j == 0 else 0.1 for j in forced.order[1:]], atol=1e-10)
