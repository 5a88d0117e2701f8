"""``python -m pipeline narmax TABLE ...``: fit a NARMAX model to any table and print its terms
(in FROLS order, with coefficient and ERR), or the model as JSON with ``--json``."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from typing import Any

import numpy as np

log = logging.getLogger("pipeline")
EXIT_BAD_INPUT = 4


def add_narmax_parser(sub: Any) -> None:
    p = sub.add_parser("narmax", help="fit a polynomial NARMAX model (FROLS, ERR) to a table")
    p.add_argument("table", help="a .parquet or .csv table")
    p.add_argument("--output", required=True, help="the column to model")
    p.add_argument("--inputs", required=True, help="input columns, comma-separated")
    p.add_argument("--degree", type=int, default=1)
    p.add_argument("--input-lags", type=int, default=0,
                   help="inputs at lags 0..L (default 0: static)")
    p.add_argument("--output-lags", type=int, default=0, help="output at lags 1..L")
    stop = p.add_mutually_exclusive_group()
    stop.add_argument("--n-terms", type=int)
    stop.add_argument("--err-tol", type=float, help="stop when 1 - sum(ERR) <= E")
    stop.add_argument("--criterion", choices=("aic", "bic", "fpe", "lilc"))
    refine = p.add_mutually_exclusive_group()
    refine.add_argument("--prune", action="store_true",
                        help="superset + backward elimination (fixes greedy impostors)")
    refine.add_argument("--iofr", action="store_true",
                        help="iterative OFR (Guo, Guo, Billings and Wei 2015)")
    p.add_argument("--json", action="store_true", help="machine-readable model")
    p.set_defaults(func=cmd_narmax)


def _columns(table: Any, path: str, names: list[str], min_rows: int) -> np.ndarray:
    from pipeline.io.tables import TableError

    missing = [c for c in names if c not in table.columns]
    if missing:
        raise TableError(f"{path}: no column {missing[0]!r}; the table has "
                         f"{', '.join(map(str, table.columns))}")
    if len(table) < min_rows:
        raise TableError(f"{path}: {len(table)} rows, too few for the lags and candidates "
                         f"(need more than {min_rows - 1})")
    out = np.empty((len(table), len(names)))
    for k, name in enumerate(names):
        try:
            col = table[name].to_numpy(dtype=np.float64)
        except (TypeError, ValueError):
            raise TableError(f"{path}: column {name!r} is not numeric") from None
        bad = np.flatnonzero(~np.isfinite(col))
        if len(bad):
            raise TableError(f"{path}: column {name!r} has NaN/inf at row {int(bad[0])} "
                             f"({len(bad)} rows)")
        if np.all(col == col[0]):
            raise TableError(f"{path}: column {name!r} is constant ({col[0]}): it cannot "
                             "explain or be explained")
        out[:, k] = col
    return out


def cmd_narmax(args: argparse.Namespace) -> int:
    from math import comb

    from pipeline.io.tables import TableError, read_table
    from pipeline.models.narmax import NarmaxRegressor

    try:
        inputs = [c.strip() for c in args.inputs.split(",") if c.strip()]
        table = read_table(args.table)
        n_regressors = len(inputs) * (args.input_lags + 1) + args.output_lags
        n_candidates = comb(n_regressors + args.degree, args.degree)
        min_rows = max(args.input_lags, args.output_lags) + n_candidates + 1
        X = _columns(table, args.table, inputs, min_rows)
        y = _columns(table, args.table, [args.output], min_rows)[:, 0]
    except TableError as err:
        log.error("%s", err)
        return EXIT_BAD_INPUT
    model = NarmaxRegressor(degree=args.degree, input_lags=tuple(range(args.input_lags + 1)),
                            output_lags=tuple(range(1, args.output_lags + 1)),
                            n_terms=args.n_terms, err_tol=args.err_tol,
                            criterion=args.criterion, prune=args.prune, iofr=args.iofr,
                            input_names=inputs,
                            output_name=args.output).fit(X, y)
    if args.json:
        data = model.to_dict()
        json.dump({"output": data["output"], "terms": data["terms"],
                   "dropped_dependent": data["dropped_dependent"]}, sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0
    print(model.equation(order="err"))
    print(f"{'term':<32} {'coefficient':>12} {'ERR (%)':>9}")
    for row in model.term_table():
        print(f"{row['term']:<32} {row['coefficient']:>12.6f} {100 * row['err']:>9.4f}")
    print(f"sum ERR {100 * float(model.err_.sum()):.4f} %; {model.n_candidates_} candidates"
          + (f"; dropped as dependent: {', '.join(model.dropped_dependent_)}"
             if model.dropped_dependent_ else ""))
    return 0
