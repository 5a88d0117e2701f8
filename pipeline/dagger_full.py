"""``make dagger-full``: DAgger at the full sizes of ``[dagger.full]`` (more iterations, longer
runs, more training rooms, denser labels), written to ``build/full/dagger`` (or ``out``).

Kept out of the stage module, like :mod:`pipeline.closed_loop_full`: it drives the runner, and
a stage that imported the runner would re-run whenever the runner changed. The folder has the
stage's layout (``dagger.json`` and one ``.npz`` per model), so
``python -m pipeline.closed_loop_full`` can drive it by pointing ``[artifacts] dagger_models``
at it in a copy of params.toml.
"""

from __future__ import annotations

import dataclasses
import logging
import time

from pipeline.graph import Graph
from pipeline.io import artifacts
from stages import dagger

log = logging.getLogger("pipeline")


def run_full(params_path: str = "params.toml", out: str = "build/full/dagger") -> None:
    """The dagger stage at ``[dagger.full]`` sizes, from the ingested UCI logs of the last
    ``make all``; writes the model folder ``out``."""
    graph = Graph(params_path)
    params = graph.params[dagger.STAGE.name]
    full = dataclasses.replace(params, **params.full)
    inputs = {a: artifacts.load(graph.path(a)) for a in dagger.STAGE.inputs}
    started = time.perf_counter()
    artifacts.save(out, dagger.run(inputs, full)["dagger_models"])
    log.info("dagger (full size: %s) -> %s in %.0f s", params.full, out,
             time.perf_counter() - started)


if __name__ == "__main__":
    import sys

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    run_full(*sys.argv[1:])
