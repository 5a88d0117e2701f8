"""``python -m pipeline.full_size STAGE``: one stage at the full sizes of its ``[STAGE.full]``
table, from the inputs of the last ``make all``; its outputs go to ``build/full/`` under their
artifact file names (``make all``'s artifacts are not touched). ``make dagger-full`` and
``make people-full`` are this for ``dagger`` and ``replay_people``.

Kept out of the stage modules, like :mod:`pipeline.closed_loop_full`: it drives the runner,
and a stage that imported the runner would re-run whenever the runner changed.
"""

from __future__ import annotations

import dataclasses
import importlib
import logging
import time
from pathlib import Path

from pipeline.graph import Graph
from pipeline.io import artifacts

log = logging.getLogger("pipeline")


def run_full(stage_name: str, params_path: str = "params.toml", out: str = "build/full") -> None:
    """Run ``stage_name`` with its params updated by their ``full`` table; write its outputs
    to ``out``/<artifact file name>."""
    graph = Graph(params_path)
    stage = importlib.import_module(f"stages.{stage_name}").STAGE
    params = graph.params[stage.name]
    if not getattr(params, "full", None):
        raise SystemExit(f"[{stage.name}.full] in {params_path} is empty or missing: no full "
                         f"size to run")
    full = dataclasses.replace(params, **params.full)
    inputs = {a: artifacts.load(graph.path(a)) for a in stage.inputs}
    started = time.perf_counter()
    outputs = stage.run(inputs, full)
    for name, value in outputs.items():
        target = Path(out) / Path(graph.path(name)).name
        artifacts.save(target, value)
        log.info("%s (full size: %s): %s -> %s", stage.name, params.full, name, target)
    log.info("%s at full size in %.0f s", stage.name, time.perf_counter() - started)


def main(stage, full: dict, argv: list[str] | None = None) -> None:
    """``python -m stages.<stage> --full``: the stages that keep their full sizes in a module
    constant ``FULL`` rather than a ``[STAGE.full]`` table (the Bayesian-map and wayfinding
    stages) run here with their params.toml table updated by ``full``; inputs from the last
    ``make all``, outputs under ``build/full/`` as in :func:`run_full`."""
    import argparse

    parser = argparse.ArgumentParser(prog=f"python -m stages.{stage.name}")
    parser.add_argument("--full", action="store_true", required=True,
                        help=f"run at the full size: {full}")
    parser.add_argument("--params", default="params.toml")
    parser.add_argument("--out", default="build/full")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    graph = Graph(args.params)
    params = dataclasses.replace(graph.params[stage.name], **full)
    inputs = {a: artifacts.load(graph.path(a)) for a in stage.inputs}
    started = time.perf_counter()
    outputs = stage.run(inputs, params)
    for name, value in outputs.items():
        target = Path(args.out) / Path(graph.path(name)).name
        artifacts.save(target, value)
        log.info("%s (full size: %s): %s -> %s", stage.name, full, name, target)
    log.info("%s at full size in %.0f s", stage.name, time.perf_counter() - started)


if __name__ == "__main__":
    import sys

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    if len(sys.argv) < 2:
        raise SystemExit("usage: python -m pipeline.full_size STAGE [PARAMS [OUT]]")
    run_full(*sys.argv[1:])
