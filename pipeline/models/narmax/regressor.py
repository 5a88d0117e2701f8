"""``NarmaxRegressor``: a polynomial ARMAX/NARX model chosen by FROLS, readable as an equation.

Pipeline of pure functions: lagged regressors (:mod:`.lags`) -> candidate monomials with exact
linear dependencies dropped (:mod:`.basis`) -> FROLS with ERR and a stopping rule
(:mod:`.frols`) -> optional backward elimination from a superset (:mod:`.prune`) or the
iterative OFR of Guo, Guo, Billings and Wei 2015 (:mod:`.iofr`) -> least
squares (:mod:`.estimate`) -> one-step and free-run simulation (:mod:`.simulate`).
Stored as JSON (terms as [variable, lag, power] factors, coefficients, ERR), never pickled.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import numpy as np

from pipeline.models.narmax import basis, frols, iofr, lags, prune, simulate

MINUS = "\u2212"


def _as_array(X: Any, names: Sequence[str] | None) -> tuple[np.ndarray, list[str]]:
    columns = getattr(X, "columns", None)
    if columns is not None:
        cols = [str(c) for c in columns]
        if names is not None:
            missing = [c for c in names if c not in cols]
            if missing:
                raise ValueError(f"X lacks the model's inputs {missing}; it has {cols}")
            return X[list(names)].to_numpy(dtype=np.float64), list(names)
        return X.to_numpy(dtype=np.float64), cols
    A = np.asarray(X, dtype=np.float64)
    if A.ndim == 1:
        A = A[:, None]
    if A.ndim != 2:
        raise ValueError(f"X must be 2-D (samples x inputs), got shape {A.shape}")
    names = list(names) if names is not None else [f"u{k + 1}" for k in range(A.shape[1])]
    if len(names) != A.shape[1]:
        raise ValueError(f"{len(names)} input names for {A.shape[1]} columns")
    return A, names


class NarmaxRegressor:
    """Polynomial NARX/ARMAX model y(n) = Σ θ_i · term_i(n), terms chosen by FROLS.

    Stopping (first that applies): ``n_terms``; ``criterion`` ("aic", "bic", "fpe", "lilc")
    over up to ``max_terms`` sizes (``criterion_rule`` "global" minimum or "first" minimum as
    sysidentpy); ``err_tol`` (stop when 1 − ΣERR ≤ err_tol). ``prune=True`` first selects
    ``superset`` more terms, then eliminates backwards to ``n_terms`` (or while removing a term
    costs at most ``prune_tol`` of the output energy). ``iofr=True`` instead refines the
    greedy model of the chosen size by the iterative OFR (each term in turn pre-selected
    first, over ``iofr_pool`` "model" terms or all "candidates", up to ``iofr_iterations``).
    """

    def __init__(self, degree: int = 1, input_lags: Sequence[int] = (0,),
                 output_lags: Sequence[int] = (), n_terms: int | None = None,
                 err_tol: float | None = None, criterion: str | None = None,
                 criterion_rule: str = "global", max_terms: int | None = None,
                 prune: bool = False, prune_tol: float = 1e-10, superset: int = 10,
                 dependency_tol: float = 1e-9, input_names: Sequence[str] | None = None,
                 output_name: str = "y", iofr: bool = False, iofr_pool: str = "model",
                 iofr_iterations: int = 10) -> None:
        self.degree = degree
        self.input_lags = input_lags
        self.output_lags = output_lags
        self.n_terms = n_terms
        self.err_tol = err_tol
        self.criterion = criterion
        self.criterion_rule = criterion_rule
        self.max_terms = max_terms
        self.prune = prune
        self.prune_tol = prune_tol
        self.superset = superset
        self.dependency_tol = dependency_tol
        self.input_names = input_names
        self.output_name = output_name
        self.iofr = iofr
        self.iofr_pool = iofr_pool
        self.iofr_iterations = iofr_iterations

    # --- fitting ------------------------------------------------------------------------------

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        return {k: getattr(self, k) for k in (
            "degree", "input_lags", "output_lags", "n_terms", "err_tol", "criterion",
            "criterion_rule", "max_terms", "prune", "prune_tol", "superset", "dependency_tol",
            "input_names", "output_name", "iofr", "iofr_pool", "iofr_iterations")}

    def set_params(self, **params: Any) -> NarmaxRegressor:
        for key, value in params.items():
            if key not in self.get_params():
                raise ValueError(f"unknown parameter {key!r} for NarmaxRegressor")
            setattr(self, key, value)
        return self

    def _validate(self, X: np.ndarray, y: np.ndarray, names: list[str]) -> None:
        if self.criterion is not None and self.criterion not in frols.CRITERIA:
            raise ValueError(f"criterion {self.criterion!r} is not one of {frols.CRITERIA}")
        if self.prune and self.iofr:
            raise ValueError("choose one refinement: prune=True or iofr=True, not both")
        if self.iofr and self.iofr_pool not in iofr.POOLS:
            raise ValueError(f"iofr_pool {self.iofr_pool!r} is not one of {iofr.POOLS}")
        if self.n_terms is not None and int(self.n_terms) < 1:
            raise ValueError(f"n_terms must be >= 1, got {self.n_terms}")
        if len(y) != len(X):
            raise ValueError(f"X has {len(X)} rows but y has {len(y)}")
        for k, name in enumerate(names):
            bad = np.flatnonzero(~np.isfinite(X[:, k]))
            if len(bad):
                raise ValueError(f"input {name!r} is not finite at row {int(bad[0])} "
                                 f"({X[bad[0], k]}); {len(bad)} such rows")
        bad = np.flatnonzero(~np.isfinite(y))
        if len(bad):
            raise ValueError(f"output {self.output_name!r} is not finite at row {int(bad[0])}")

    def fit(self, X: Any, y: Any, groups: Any = None) -> NarmaxRegressor:
        """Fit on rows of X (inputs) and y (output); ``groups`` labels runs (lags stay
        inside a run)."""
        A, names = _as_array(X, self.input_names)
        y = np.asarray(y, dtype=np.float64).ravel()
        self._validate(A, y, names)
        regs = lags.regressor_list(names, self.input_lags, self.output_name, self.output_lags)
        R, rows = lags.lagged_matrix(A, y, names, self.output_name, regs,
                                     None if groups is None else np.asarray(groups))
        target = y[rows]
        candidates = basis.candidate_terms(len(regs), self.degree)
        if len(rows) <= len(candidates):
            raise ValueError(f"{len(rows)} usable rows (after lags of up to "
                             f"{lags.max_lag(regs)}) for {len(candidates)} candidate terms: "
                             "too few rows for these lags and degree")
        P = basis.term_matrix(R, candidates)
        dependent = basis.dependent_terms(P, self.dependency_tol)
        allowed = np.ones(len(candidates), dtype=bool)
        allowed[dependent] = False
        n_allowed = int(allowed.sum())
        limit = n_allowed if self.max_terms is None else min(int(self.max_terms), n_allowed)
        target_terms, err_tol, curve = None, None, None
        if self.n_terms is not None:
            target_terms = min(int(self.n_terms), n_allowed)
            wanted = target_terms + (self.superset if self.prune else 0)
            sel = frols.frols(P, target, min(wanted, n_allowed), None, allowed)
        elif self.criterion is not None:
            sel = frols.frols(P, target, limit, None, allowed)
            curve = frols.information_criterion(self.criterion, sel.residual_var, len(target))
            size = frols.best_size(curve, self.criterion_rule)
            target_terms = size
            keep = min(size + (self.superset if self.prune else 0), len(sel.order))
            sel = sel.head(keep)
        else:
            err_tol = 1e-6 if self.err_tol is None else float(self.err_tol)
            sel = frols.frols(P, target, limit, err_tol, allowed)
            if self.prune:
                extra = frols.frols(P, target, min(len(sel.order) + self.superset, limit), None,
                                    allowed)
                sel = extra
        chosen = sel.order
        self.greedy_terms_ = [candidates[j] for j in sel.order]
        self.refinement_history_ = None
        if self.iofr:
            size = len(sel.order) if target_terms is None else min(target_terms, len(sel.order))
            best, self.refinement_history_ = iofr.iterative_ofr(
                P, target, size, allowed, int(self.iofr_iterations), self.iofr_pool,
                initial=sel.head(size))
            mask = np.zeros(len(candidates), dtype=bool)
            mask[best.order] = True
            sel = frols.frols(P, target, len(best.order), None, mask)  # re-rank by ERR
            chosen = sel.order
        elif self.prune:
            kept = prune.backward_eliminate(P, target, chosen, 1, target_terms, self.prune_tol)
            mask = np.zeros(len(candidates), dtype=bool)
            mask[kept] = True
            sel = frols.frols(P, target, len(kept), None, mask)  # re-rank the survivors by ERR
            chosen = sel.order
        elif target_terms is not None and len(chosen) > target_terms:
            sel = sel.head(target_terms)
            chosen = sel.order
        self.regressors_ = regs
        self.feature_names_in_ = names
        self.terms_ = [candidates[j] for j in chosen]
        self.err_ = np.asarray(sel.err[:len(chosen)], dtype=np.float64)
        self.coef_ = sel.coefficients()
        self.max_lag_ = lags.max_lag(regs)
        self.n_candidates_ = len(candidates)
        self.dropped_dependent_ = [self._term_text(candidates[j]) for j in dependent]
        self.criterion_values_ = None if curve is None else curve
        return self

    # --- prediction ---------------------------------------------------------------------------

    def _check(self) -> None:
        if not hasattr(self, "coef_"):
            raise RuntimeError("this NarmaxRegressor is not fitted yet: call fit(X, y) first")

    def predict(self, X: Any, y: Any = None, groups: Any = None) -> np.ndarray:
        """One step ahead (measured past outputs from y); NaN for rows without a history."""
        self._check()
        A, _ = _as_array(X, self.feature_names_in_)
        yy = None if y is None else np.asarray(y, dtype=np.float64).ravel()
        return simulate.one_step(A, yy, self.feature_names_in_, self.output_name,
                                 self.regressors_, self.terms_, self.coef_,
                                 None if groups is None else np.asarray(groups))

    def predict_array(self, A: np.ndarray) -> np.ndarray:
        """Static models on a plain (n, n_inputs) array in ``feature_names_in_`` order: the
        fast path for a controller, called every simulator step."""
        self._check()
        if self.max_lag_:
            raise ValueError("predict_array serves static models (all lags 0) only")
        R = np.asarray(A, dtype=np.float64)[:, [self.feature_names_in_.index(n)
                                                 for n, _ in self.regressors_]]
        return basis.term_matrix(R, self.terms_) @ self.coef_

    def simulate(self, X: Any, y: Any = None, groups: Any = None) -> np.ndarray:
        """Free run: own past outputs fed back (y gives only the first max_lag values)."""
        self._check()
        A, _ = _as_array(X, self.feature_names_in_)
        yy = None if y is None else np.asarray(y, dtype=np.float64).ravel()
        return simulate.free_run(A, yy, self.feature_names_in_, self.output_name,
                                 self.regressors_, self.terms_, self.coef_,
                                 None if groups is None else np.asarray(groups))

    def fix(self, values: dict[str, float]) -> NarmaxRegressor:
        """The sub-model with some inputs held at fixed values (e.g. a state flag s = 0 or 1):
        their factors fold into the coefficients and equal monomials merge. Fixing a state
        variable of a bootstrapped polynomial yields the sub-controller it contains."""
        self._check()
        unknown = [k for k in values if k not in self.feature_names_in_]
        if unknown:
            raise ValueError(f"cannot fix {unknown}: the inputs are {self.feature_names_in_}")
        keep = [r for r in self.regressors_ if r[0] not in values]
        index = {r: j for j, r in enumerate(keep)}
        merged: dict[tuple[int, ...], list[float]] = {}
        for term, c, e in zip(self.terms_, self.coef_, self.err_, strict=True):
            factor, rest = float(c), []
            for j in term:
                name, lag = self.regressors_[j]
                if name in values:
                    factor *= float(values[name])
                else:
                    rest.append(index[(name, lag)])
            key = tuple(sorted(rest))
            slot = merged.setdefault(key, [0.0, 0.0])
            slot[0] += factor
            slot[1] += float(e)
        out = NarmaxRegressor(**self.get_params())
        out.input_names = [n for n in self.feature_names_in_ if n not in values]
        out.regressors_, out.feature_names_in_ = keep, list(out.input_names)
        items = [(k, v) for k, v in merged.items() if v[0] != 0.0]
        out.terms_ = [k for k, _ in items]
        out.coef_ = np.array([v[0] for _, v in items])
        out.err_ = np.array([v[1] for _, v in items])  # ERR of the parent's terms, summed
        out.max_lag_ = lags.max_lag(keep)
        out.dropped_dependent_, out.n_candidates_ = [], self.n_candidates_
        return out

    # --- reading ------------------------------------------------------------------------------

    def factors(self, term: basis.Term) -> list[list[Any]]:
        """[[variable, lag, power], ...] of a term (empty for the constant)."""
        counts: dict[int, int] = {}
        for j in term:
            counts[j] = counts.get(j, 0) + 1
        return [[self.regressors_[j][0], self.regressors_[j][1], p] for j, p in counts.items()]

    def _term_text(self, term: basis.Term, mult: str = "·") -> str:
        parts = []
        for name, lag, power in self.factors(term):
            text = f"{name}(n)" if lag == 0 else f"{name}(n-{lag})"
            parts.append(text + ("" if power == 1 else {2: "²", 3: "³"}.get(power, f"^{power}")))
        return mult.join(parts) if parts else "1"

    def equation(self, digits: int = 3, output_label: str | None = None,
                 order: str = "degree") -> str:
        """The model as printed in the published work: ``ω(n) = +0.183 − 0.187·u4(n) …``;
        terms by degree then regressor (``order="degree"``) or in FROLS order ("err")."""
        self._check()
        pairs = list(zip(self.terms_, self.coef_, strict=True))
        if order == "degree":
            pairs.sort(key=lambda tc: (len(tc[0]), tc[0]))
        elif order != "err":
            raise ValueError(f"order must be 'degree' or 'err', got {order!r}")
        pieces = []
        for k, (term, c) in enumerate(pairs):
            sign = MINUS if c < 0 else "+"
            body = f"{abs(c):.{digits}f}" + ("" if not term else "·" + self._term_text(term))
            pieces.append(f"{sign}{body}" if k == 0 else f"{sign} {body}")
        label = output_label or self.output_name
        return f"{label}(n) = " + (" ".join(pieces) if pieces else "0")

    def term_table(self) -> list[dict[str, Any]]:
        """Terms in FROLS order with coefficient and ERR (fraction of output energy)."""
        self._check()
        return [{"term": self._term_text(t), "factors": self.factors(t), "coefficient": float(c),
                 "err": float(e)} for t, c, e in zip(self.terms_, self.coef_, self.err_,
                                                     strict=True)]

    # --- storage ------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        self._check()
        return {"kind": "narmax", "output": self.output_name, "inputs": self.feature_names_in_,
                "regressors": [list(r) for r in self.regressors_],
                "params": {k: (list(v) if isinstance(v, tuple) else v)
                           for k, v in self.get_params().items()},
                "terms": [{"factors": self.factors(t), "coefficient": float(c), "err": float(e)}
                          for t, c, e in zip(self.terms_, self.coef_, self.err_, strict=True)],
                "dropped_dependent": self.dropped_dependent_, "n_candidates": self.n_candidates_}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> NarmaxRegressor:
        if data.get("kind") != "narmax":
            raise ValueError(f"not a stored NARMAX model (kind {data.get('kind')!r})")
        model = cls(**data["params"])
        model.regressors_ = [(str(n), int(k)) for n, k in data["regressors"]]
        model.feature_names_in_ = list(data["inputs"])
        model.output_name = data["output"]
        index = {r: j for j, r in enumerate(model.regressors_)}
        terms = []
        for term in data["terms"]:
            idx: list[int] = []
            for name, lag, power in term["factors"]:
                if (name, int(lag)) not in index:
                    raise ValueError(f"term factor {name}(n-{lag}) is not a regressor of the "
                                     f"stored model ({model.regressors_})")
                idx += [index[(name, int(lag))]] * int(power)
            terms.append(tuple(sorted(idx)))
        model.terms_ = terms
        model.coef_ = np.array([t["coefficient"] for t in data["terms"]], dtype=np.float64)
        model.err_ = np.array([t["err"] for t in data["terms"]], dtype=np.float64)
        model.max_lag_ = lags.max_lag(model.regressors_)
        model.dropped_dependent_ = list(data.get("dropped_dependent", []))
        model.n_candidates_ = int(data.get("n_candidates", 0))
        return model

    @classmethod
    def from_json(cls, text: str) -> NarmaxRegressor:
        return cls.from_dict(json.loads(text))
