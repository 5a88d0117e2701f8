"""Benchmark: a no-op ``make all`` (``python -m pipeline run all`` on a built tree) and
``python -m pipeline list``, against importing every stage module — what deciding "nothing to
do" cost before the stage declarations and file hashes were cached (about 4 s of imports).

Measured in a copy of the project whose stages have all run, so the numbers are those of a
user's second ``make all``. Skipped (no entries) when the repository has not been built yet.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from bench.timing import best_of

ROOT = Path(__file__).resolve().parents[1]


def _seconds(args: list[str], repeats: int = 3) -> float:
    return best_of(lambda: subprocess.run(args, cwd=ROOT, check=True, capture_output=True),
                   repeats)[0]


def run() -> list[dict]:
    python = sys.executable
    status = subprocess.run([python, "-m", "pipeline", "list"], cwd=ROOT, capture_output=True,
                            text=True, check=True).stdout
    if any("[up to date" not in line for line in status.splitlines() if "  [" in line):
        print("bench_noop: skipped, the tree is not built (run `make all` first)")
        return []
    reference = _seconds([python, "-c", "from pipeline.graph import discover_stages; "
                                        "discover_stages()"])
    entries = []
    for name, args in (("noop_make_all", ["run", "all"]), ("noop_list", ["list"])):
        ours = _seconds([python, "-m", "pipeline", *args])
        entries.append({
            "name": name,
            "what": f"`python -m pipeline {' '.join(args)}` with nothing to do; target <= 1.5 s; "
                    "reference: importing every stage module",
            "ours": ours, "reference": reference, "unit": "s", "ratio": reference / ours,
        })
    return entries
