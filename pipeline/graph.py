"""The stage graph: which stage turns which named artifacts into which, and when to re-run it.

Stages live in ``stages/``, one module each, declaring ``STAGE = Stage(...)`` with artifact
*names*; ``params.toml`` maps every name to a path (``[artifacts]``) and holds each stage's
parameters (``[<stage name>]``). The graph is the dependency order of those names. A stage
re-runs only when the content hash of an input, its parameters, or the code changed, or an output
is missing or was altered: a second ``make all`` with nothing changed does no work.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import logging
import os
import pkgutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pipeline.io import artifacts
from pipeline.params import (
    ParamsError,
    as_plain,
    build,
    close_match_hint,
    read_toml,
    reject_unknown,
)

log = logging.getLogger("pipeline")

ROOT = Path(__file__).resolve().parents[1]
STATE_DIR = "build/.state"


@dataclass(frozen=True)
class Stage:
    """A pure function from named input artifacts and typed parameters to named outputs."""

    name: str
    run: Callable[[dict[str, Any], Any], dict[str, Any]]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    params_type: type
    description: str = ""
    module: str = field(default="", compare=False)


def discover_stages() -> list[Stage]:
    """Import every module of the ``stages`` package and collect its ``STAGE``."""
    import stages

    found = []
    for info in sorted(pkgutil.iter_modules(stages.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"stages.{info.name}")
        stage = getattr(module, "STAGE", None)
        if isinstance(stage, Stage):
            found.append(Stage(**{**stage.__dict__, "module": module.__file__}))
    return found


def _code_hash(stage: Stage) -> str:
    """Hash of the stage module and the whole library it may call (conservative, and cheap)."""
    digest = hashlib.sha256()
    # Scenario files (*.toml) are code too: a changed world must re-run the replays.
    library = [*(ROOT / "pipeline").rglob("*.py"), *(ROOT / "pipeline").rglob("*.toml")]
    files = [Path(stage.module), *sorted(library)]
    for file in files:
        digest.update(file.read_bytes())
    return digest.hexdigest()


class Graph:
    """Stages in dependency order, bound to a params file and a project root."""

    def __init__(self, params_path: str | Path, root: str | Path = ROOT):
        self.root = Path(root)
        self.params_path = Path(params_path)
        self.stages = discover_stages()
        self.by_name = {s.name: s for s in self.stages}
        raw = read_toml(self.params_path)
        reject_unknown(raw, ["artifacts", *self.by_name], str(self.params_path))
        paths = raw.get("artifacts", {})
        if not isinstance(paths, dict):
            raise ParamsError(f"{self.params_path}: [artifacts] must be a table, got {paths!r}")
        self.paths: dict[str, str] = dict(paths)
        self.params = {
            s.name: build(s.params_type, raw.get(s.name, {}), f"{self.params_path} [{s.name}]")
            for s in self.stages
        }
        self.producer = self._check_wiring()
        self.order = self._topological_order()

    def _check_wiring(self) -> dict[str, str]:
        producer: dict[str, str] = {}
        for stage in self.stages:
            for name in stage.outputs:
                if name in producer:
                    raise ParamsError(
                        f"artifact {name!r} is produced by {producer[name]} and {stage.name}"
                    )
                producer[name] = stage.name
        for stage in self.stages:
            for name in (*stage.inputs, *stage.outputs):
                if name not in self.paths:
                    raise ParamsError(
                        f"{self.params_path} [artifacts]: stage {stage.name} needs a path "
                        f"for {name!r}"
                    )
        reject_unknown(
            self.paths,
            {n for s in self.stages for n in (*s.inputs, *s.outputs)},
            f"{self.params_path} [artifacts]",
        )
        # Two names for one file would let one stage silently overwrite another's artifact.
        seen: dict[str, str] = {}
        for name, value in self.paths.items():
            if not isinstance(value, str) or not value:
                raise ParamsError(
                    f"{self.params_path} [artifacts].{name}: expected a path, got {value!r}"
                )
            key = os.path.normpath(value)
            if key in seen:
                raise ParamsError(
                    f"{self.params_path} [artifacts]: {seen[key]!r} and {name!r} are both {value!r}"
                )
            seen[key] = name
        return producer

    def _topological_order(self) -> list[str]:
        order: list[str] = []
        visiting: set[str] = set()

        def visit(name: str) -> None:
            if name in order:
                return
            if name in visiting:
                raise ParamsError(f"the stage graph has a cycle through {name}")
            visiting.add(name)
            for artifact in self.by_name[name].inputs:
                if artifact in self.producer:
                    visit(self.producer[artifact])
            visiting.discard(name)
            order.append(name)

        for stage in self.stages:
            visit(stage.name)
        return order

    def path(self, artifact: str) -> Path:
        return self.root / self.paths[artifact]

    def upstream(self, targets: list[str]) -> list[str]:
        """The targets and every stage they depend on, in run order."""
        for target in targets:
            if target not in self.by_name:
                raise KeyError(f"unknown stage {target!r}{close_match_hint(target, self.by_name)}")
        needed: set[str] = set()
        stack = list(targets)
        while stack:
            name = stack.pop()
            if name in needed:
                continue
            needed.add(name)
            stack.extend(self.producer[a] for a in self.by_name[name].inputs if a in self.producer)
        return [name for name in self.order if name in needed]

    # --- up-to-date checks -------------------------------------------------------------------

    def fingerprint(self, name: str) -> dict[str, Any]:
        stage = self.by_name[name]
        inputs = {}
        for artifact in stage.inputs:
            path = self.path(artifact)
            inputs[artifact] = artifacts.content_hash(path) if path.exists() else None
        params = json.dumps(
            {"params": as_plain(self.params[name]), "paths": {a: self.paths[a] for a in
             (*stage.inputs, *stage.outputs)}}, sort_keys=True
        )
        return {
            "inputs": inputs,
            "params": hashlib.sha256(params.encode()).hexdigest(),
            "code": _code_hash(stage),
        }

    def _state_path(self, name: str) -> Path:
        return self.root / STATE_DIR / f"{name}.json"

    def status(self, name: str) -> str:
        """'up to date', or the reason the stage would run."""
        state_path = self._state_path(name)
        if not state_path.exists():
            return "never run"
        state = artifacts.read_json(state_path)
        current = self.fingerprint(name)
        for artifact, digest in current["inputs"].items():
            if digest is None:
                return f"input {artifact} missing"
            if state["inputs"].get(artifact) != digest:
                return f"input {artifact} changed"
        if state["params"] != current["params"]:
            return "params changed"
        if state["code"] != current["code"]:
            return "code changed"
        for artifact, digest in state["outputs"].items():
            path = self.path(artifact)
            if not path.exists():
                return f"output {artifact} missing"
            if artifacts.content_hash(path) != digest:
                return f"output {artifact} altered"
        return "up to date"

    # --- running -----------------------------------------------------------------------------

    def run_stage(self, name: str) -> None:
        stage = self.by_name[name]
        missing = [a for a in stage.inputs if not self.path(a).exists()]
        if missing:
            raise FileNotFoundError(
                f"stage {name}: missing input {', '.join(f'{a} ({self.path(a)})' for a in missing)}"
            )
        fingerprint = self.fingerprint(name)
        inputs = {a: artifacts.load(self.path(a)) for a in stage.inputs}
        started = time.perf_counter()
        outputs = stage.run(inputs, self.params[name])
        if set(outputs) != set(stage.outputs):
            raise RuntimeError(
                f"stage {name} returned {sorted(outputs)}, declared {sorted(stage.outputs)}"
            )
        # Forget the old state first: if saving stops half-way, the stage is re-run next time.
        self._state_path(name).unlink(missing_ok=True)
        for artifact, value in outputs.items():
            artifacts.save(self.path(artifact), value)
            log.info("%s: wrote %s -> %s", name, artifact, self.paths[artifact])
        fingerprint["outputs"] = {a: artifacts.content_hash(self.path(a)) for a in stage.outputs}
        artifacts.write_json(self._state_path(name), fingerprint)
        log.info("%s: done in %.1f s", name, time.perf_counter() - started)

    def run(self, targets: list[str] | None = None, force: bool = False) -> int:
        """Run the targets (all stages if none) and what they need; return how many ran."""
        names = self.upstream(list(targets)) if targets else list(self.order)
        ran = 0
        for name in names:
            reason = "forced" if force else self.status(name)
            if reason == "up to date":
                log.info("%s: up to date, skipped", name)
                continue
            log.info("%s: running (%s)", name, reason)
            self.run_stage(name)
            ran += 1
        if ran == 0:
            log.info("nothing to do: every stage is up to date")
        return ran
