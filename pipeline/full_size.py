"""Run one stage at its full (published) size, beside the pipeline's reduced-size run.

``make all`` runs the Bayesian-map stages at reduced sizes (stated in params.toml); the full
size is one command per stage, e.g. ``python -m stages.bayes_maps --full``: the stage's
parameters from params.toml, overridden by the stage's ``FULL`` sizes, inputs read from the
pipeline's artifacts, outputs written (atomically) under ``build/full/`` so the pipeline's own
artifacts and its up-to-date checks are untouched.
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path
from typing import Any

from pipeline.io import artifacts
from pipeline.params import build, read_toml
from pipeline.stage import Stage

ROOT = Path(__file__).resolve().parents[1]


def main(stage: Stage, full: dict[str, Any], argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog=f"python -m stages.{stage.name}")
    parser.add_argument("--full", action="store_true", required=True,
                        help=f"run at the full size: {full}")
    parser.add_argument("--params", default=str(ROOT / "params.toml"))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    raw = read_toml(args.params)
    params = build(stage.params_type, {**raw.get(stage.name, {}), **full},
                   f"{args.params} [{stage.name}] + full size")
    paths = raw["artifacts"]
    inputs = {name: artifacts.load(ROOT / paths[name]) for name in stage.inputs}
    start = time.perf_counter()
    outputs = stage.run(inputs, params)
    for name, value in outputs.items():
        target = ROOT / "build" / "full" / Path(paths[name]).name
        artifacts.save(target, value)
        logging.info("%s (full size): wrote %s -> %s", stage.name, name, target)
    logging.info("%s (full size): done in %.1f s", stage.name, time.perf_counter() - start)
