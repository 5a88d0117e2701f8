"""``python -m pipeline.boolnet_ceiling_cli``: the lookup-table search of
:mod:`pipeline.evaluation.boolnet_table_search` alone, at the ``[boolnet_reeval.full]`` setting.

Kept out of the search module: a stage's code hash covers what its modules import, and this
command reads the params through the runner (:mod:`pipeline.graph`), which is not stage code.
"""

from __future__ import annotations

import dataclasses


def main(argv: list[str] | None = None) -> int:
    """``python -m pipeline.boolnet_ceiling_cli [--generations G] [--block B]
    [-o OUT]``:
    the search alone at the ``[boolnet_reeval.full]`` setting (its goal setting's arena,
    fitness and re-measurement; the table's block and sizes from the same table), written
    to ``build/full/boolnet/table_ceiling.json``."""
    import argparse
    import json

    from pipeline.graph import Graph
    from pipeline.io import artifacts
    from stages.boolnet_reeval import table_ceiling

    parser = argparse.ArgumentParser(prog="python -m pipeline.boolnet_ceiling_cli")
    parser.add_argument("--params", default="params.toml")
    parser.add_argument("--generations", type=int, default=None)
    parser.add_argument("--block", type=int, default=None, help="sensors per input bit")
    parser.add_argument("-o", "--output", default="build/full/boolnet/table_ceiling.json")
    args = parser.parse_args(argv)
    params = Graph(args.params).params["boolnet_reeval"]
    full = dataclasses.replace(params, **params.full)
    if args.generations is not None:
        full = dataclasses.replace(full, table_generations=args.generations)
    if args.block is not None:
        full = dataclasses.replace(full, table_block=args.block)
    out = table_ceiling(full)
    artifacts.write_json(args.output, out)
    print(json.dumps({k: v for k, v in out.items() if k != "lines"}, indent=1))
    for name, line in out["lines"].items():
        print(name, {k: v for k, v in line.items() if k not in ("table", "history_every_10")})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
