"""Benchmark: our FROLS against sysidentpy 0.9's FROLS on the same candidate set.

5,000 samples, 3 inputs, input and output lags 1–2, degree 2 (45 candidates), least squares.
(1) 15 terms fixed; (2) order selection by AIC over all 45 sizes (sysidentpy refits once per
size; ours scores every size in one forward pass). Both must select the same terms; the time is
the whole fit (lagging, candidates, selection, parameters), best of several repeats, one BLAS
thread each. sysidentpy is a bench-only extra; without it the benchmark is skipped.
"""

from __future__ import annotations

import warnings

from bench.timing import best_of
from pipeline.models.narmax import NarmaxRegressor
from pipeline.models.narmax.examples import narx_example


def _ref_terms(model) -> list[tuple]:
    names = ["x1", "x2", "x3"]
    out = []
    for row in model.final_model:
        f = []
        for code in (int(c) for c in row if int(c)):
            var, lag = divmod(code, 1000)
            f.append(("y" if var == 1 else names[var - 2], lag))
        out.append(tuple(sorted(f)))
    return out


def _our_terms(model) -> list[tuple]:
    return [tuple(sorted((f[0], f[1]) for f in model.factors(t) for _ in range(f[2])))
            for t in model.terms_]


def run() -> list[dict]:
    try:
        from sysidentpy.basis_function import Polynomial
        from sysidentpy.model_structure_selection import FROLS
        from sysidentpy.parameter_estimation import LeastSquares
    except ImportError:
        print("bench_frols: sysidentpy not installed (pip install '.[bench]'): skipped")
        return []
    from threadpoolctl import threadpool_limits

    X, y = narx_example(n=5000)
    cases = [
        ("frols_fixed_15_terms", "15 terms fixed",
         {"order_selection": False, "n_terms": 15}, {"n_terms": 15}, 20, 10),
        ("frols_aic_45_sizes", "order by AIC over all 45 sizes",
         {"order_selection": True, "n_info_values": 45, "info_criteria": "aic"},
         {"criterion": "aic", "criterion_rule": "first"}, 3, 10),
    ]
    entries = []
    with threadpool_limits(1), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, what, ref_kw, our_kw, ref_repeats, our_repeats in cases:
            def reference(kw=ref_kw):
                return FROLS(ylag=2, xlag=[[1, 2]] * 3, basis_function=Polynomial(degree=2),
                             estimator=LeastSquares(), model_type="NARMAX", **kw).fit(
                    X=X, y=y[:, None])

            def ours(kw=our_kw):
                return NarmaxRegressor(degree=2, input_lags=(1, 2), output_lags=(1, 2),
                                       input_names=["x1", "x2", "x3"], **kw).fit(X, y)

            t_ref, ref_model = best_of(reference, ref_repeats)
            t_ours, our_model = best_of(ours, our_repeats)
            same = _ref_terms(ref_model) == _our_terms(our_model)
            entries.append({
                "name": name,
                "what": f"FROLS fit, 5000 samples, 45 candidates, {what}; "
                        f"{len(our_model.terms_)} terms, same terms as sysidentpy 0.9: {same}",
                "ours": t_ours * 1e3, "reference": t_ref * 1e3, "unit": "ms",
                "ratio": t_ref / t_ours, "same_terms": same})
    return entries
