"""`python -m bench` (`make bench`): every benchmark, as ratios against a reference measured in
the same run. Each `bench/bench_*.py` has `run() -> list[dict]` with entries
{name, what, ours, reference, unit, ratio}; they are merged into reports/bench.json by name.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys
from pathlib import Path

from pipeline.io.artifacts import read_json, write_json

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "reports" / "bench.json"


def main(selected: list[str]) -> int:
    import bench

    entries: dict[str, dict] = {}
    if OUT.exists():
        entries = {e["name"]: e for e in read_json(OUT)}
    for info in sorted(pkgutil.iter_modules(bench.__path__), key=lambda m: m.name):
        if not info.name.startswith("bench_"):
            continue
        if selected and info.name not in selected and info.name[6:] not in selected:
            continue
        module = importlib.import_module(f"bench.{info.name}")
        for entry in module.run():
            entries[entry["name"]] = entry
            print(f"{entry['name']}: ours {entry['ours']:,.1f} {entry['unit']}, reference "
                  f"{entry['reference']:,.1f} {entry['unit']} -> ratio {entry['ratio']:,.1f}x"
                  f"  ({entry['what']})", flush=True)
    write_json(OUT, list(entries.values()))
    print(f"wrote {OUT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
