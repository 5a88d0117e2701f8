"""``make closed-loop-full``: the closed loop at the full sizes of ``[replay_closed_loop.full]``.

Kept out of the stage module: this entry point drives the runner (``pipeline.graph``), and a
stage that imported the runner would re-run whenever the runner changed.
"""

from __future__ import annotations

import dataclasses
import logging
import time

from pipeline.graph import Graph
from pipeline.io import artifacts
from stages import replay_closed_loop

log = logging.getLogger("pipeline")


def run_full(params_path: str = "params.toml", out: str = "build/closed_loop_full.json") -> None:
    """The closed loop at the full sizes of ``[replay_closed_loop.full]`` (``make
    closed-loop-full``), from the stored models of the last ``make all``; writes ``out``."""
    graph = Graph(params_path)
    params = graph.params[replay_closed_loop.STAGE.name]
    full = dataclasses.replace(params, **params.full)
    inputs = {a: artifacts.load(graph.path(a)) for a in replay_closed_loop.STAGE.inputs}
    started = time.perf_counter()
    outputs = replay_closed_loop.run(inputs, full)
    artifacts.write_json(out, outputs["closed_loop"])
    log.info("replay_closed_loop (full size: %s) -> %s in %.0f s", params.full, out,
             time.perf_counter() - started)


if __name__ == "__main__":
    import sys

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    run_full(*sys.argv[1:])
