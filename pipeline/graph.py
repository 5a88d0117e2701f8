"""The stage graph: which stage turns which named artifacts into which, and when to re-run it.

Stages live in ``stages/``, one module each, declaring ``STAGE = Stage(...)`` with artifact
*names*; ``params.toml`` maps every name to a path (``[artifacts]``) and holds each stage's
parameters (``[<stage name>]``). The graph is the dependency order of those names. A stage
re-runs only when the content hash of an input, its parameters, or its code changed, or an
output is missing or was altered: a second ``make all`` with nothing changed does no work.

A stage's *code* is exactly the project files it imports, transitively, and the data files they
declare (``pipeline/code_deps.py``). Deciding that nothing needs to run imports no stage module
and no heavy library: the declarations (names, inputs, outputs) of every stage whose code is
unchanged are read from ``build/.state/stages.json``, a parameter table is checked against its
stage's dataclass only when its text changed, and file hashes are reused while a file's size
and modification time stay the same (``pipeline/file_cache.py``).
"""

from __future__ import annotations

import hashlib
import importlib
import json
import logging
import os
import pkgutil
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipeline.build_lock import build_lock
from pipeline.code_deps import CodeIndex
from pipeline.file_cache import FileCache
from pipeline.io import artifacts
from pipeline.params import (
    ParamsError,
    as_plain,
    build,
    close_match_hint,
    read_toml,
    reject_unknown,
)
from pipeline.stage import Stage

__all__ = ["Graph", "Stage", "StageInfo", "discover_stages", "ROOT", "STATE_DIR"]

log = logging.getLogger("pipeline")

ROOT = Path(__file__).resolve().parents[1]
#: Where ``pipeline/`` and ``stages/`` live (the project root, unless a test relocates build/).
CODE_ROOT = ROOT
STATE_DIR = "build/.state"
LOCK_FILE = "build/.lock"
#: Top-level tables of params.toml that are not a stage's.
OTHER_TABLES = ("artifacts", "gate", "scheduler")
#: The expected run time of a stage neither ``[scheduler.seconds]`` nor an earlier run knows.
DEFAULT_SECONDS = 1.0
#: The last run time of every stage that ran here (``Graph.record_seconds``).
SECONDS_FILE = "seconds.json"
#: ... and the CPU time it took (its own worker processes included): what a change saves.
CPU_SECONDS_FILE = "cpu_seconds.json"


def _without_full(params: Any) -> Any:
    """A stage's parameters without its ``full`` table: the sizes of ``python -m pipeline full``
    runs do not change what ``make all`` makes, so editing them re-runs nothing."""
    return {k: v for k, v in params.items() if k != "full"} if isinstance(params, dict) else params


@dataclass(frozen=True)
class StageInfo:
    """What the graph needs to know of a stage without importing it."""

    name: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    description: str
    module: str  # the stage module's file
    optional_inputs: tuple[str, ...] = ()


def _stage_modules() -> list[tuple[str, Path]]:
    import stages

    return [(info.name, Path(stages.__path__[0]) / f"{info.name}.py")
            for info in sorted(pkgutil.iter_modules(stages.__path__), key=lambda m: m.name)]


def _import_stage(module_name: str) -> Stage | None:
    module = importlib.import_module(f"stages.{module_name}")
    stage = getattr(module, "STAGE", None)
    if isinstance(stage, Stage):
        return Stage(**{**stage.__dict__, "module": module.__file__})
    return None


def discover_stages() -> list[Stage]:
    """Import every module of the ``stages`` package and collect its ``STAGE``."""
    return [s for name, _file in _stage_modules() if (s := _import_stage(name)) is not None]


def _digest(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()


class _LazyParams(Mapping):
    """Each stage's typed parameters, built (importing the stage) when first asked for."""

    def __init__(self, graph: Graph):
        self._graph = graph
        self._built: dict[str, Any] = {}

    def __getitem__(self, name: str) -> Any:
        if name not in self._built:
            if name not in self._graph.by_name:
                raise KeyError(name)
            stage = self._graph.load(name)
            where = f"{self._graph.params_path} [{name}]"
            self._built[name] = build(stage.params_type, self._graph.raw_params(name), where)
        return self._built[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._graph.by_name)

    def __len__(self) -> int:
        return len(self._graph.by_name)


class Graph:
    """Stages in dependency order, bound to a params file and a project root."""

    def __init__(self, params_path: str | Path, root: str | Path | None = None):
        # A project is the folder of its params file: relative artifact paths, the stage state
        # and the build lock live there.
        self.params_path = Path(params_path)
        self.root = Path(root) if root is not None else self.params_path.resolve().parent
        self.files = FileCache(self.root / STATE_DIR / "files.json")
        self.code = CodeIndex(CODE_ROOT, cache=self.files)
        self._code_files: dict[str, dict[str, str]] = {}
        self._loaded: dict[str, Stage] = {}
        self.raw = read_toml(self.params_path)
        self.stages: list[StageInfo | Stage] = self._declarations()
        self.by_name = {s.name: s for s in self.stages}
        reject_unknown(self.raw, [*OTHER_TABLES, *self.by_name], str(self.params_path))
        paths = self.raw.get("artifacts", {})
        if not isinstance(paths, dict):
            raise ParamsError(f"{self.params_path}: [artifacts] must be a table, got {paths!r}")
        self.paths: dict[str, str] = dict(paths)
        self.params: Mapping[str, Any] = _LazyParams(self)
        # A table whose text changed since its stage last ran is checked now, so a typo fails
        # at once; an unchanged one was checked when the stage ran.
        for stage in self.stages:
            state = self._state(stage.name)
            if state is None or state.get("params_raw") != self._raw_hash(stage.name):
                self.params[stage.name]
        self.producer = self._check_wiring()
        self.order = self._topological_order()
        self.expected = self._check_expected_seconds()
        self.files.save()

    # --- declarations ------------------------------------------------------------------------

    def _declarations(self) -> list[StageInfo | Stage]:
        """Every stage's declaration: from the cache when its code is unchanged, else imported."""
        cache_path = self.root / STATE_DIR / "stages.json"
        try:
            cached = artifacts.read_json(cache_path)
        except (OSError, ValueError):
            cached = {}
        found: list[StageInfo | Stage] = []
        fresh: dict[str, Any] = {}
        for module_name, file in _stage_modules():
            code = _digest(self.code_files_of(file))
            entry = cached.get(module_name)
            if entry is None or entry.get("code") != code:
                stage = _import_stage(module_name)
                entry = {"code": code, "stage": None if stage is None else {
                    "name": stage.name, "inputs": list(stage.inputs),
                    "outputs": list(stage.outputs), "description": stage.description,
                    "optional_inputs": list(stage.optional_inputs)}}
                if stage is not None:
                    self._loaded[stage.name] = stage
            fresh[module_name] = entry
            if entry["stage"] is not None:
                d = entry["stage"]
                found.append(StageInfo(d["name"], tuple(d["inputs"]), tuple(d["outputs"]),
                                       d["description"], str(file),
                                       tuple(d.get("optional_inputs", ()))))
        if fresh != cached:
            artifacts.write_json(cache_path, fresh)
        return found

    def load(self, name: str) -> Stage:
        """The stage itself (its run function and params type), importing its module."""
        declared = self.by_name[name]
        if isinstance(declared, Stage):
            return declared
        if name not in self._loaded:
            stage = _import_stage(Path(declared.module).stem)
            if stage is None or stage.name != name:
                raise RuntimeError(f"{declared.module} no longer declares stage {name!r}")
            self._loaded[name] = stage
        return self._loaded[name]

    def code_files_of(self, module: str | Path) -> dict[str, str]:
        """{project-relative path: hash} of a module and everything it imports or reads."""
        key = str(module)
        if key not in self._code_files:
            self._code_files[key] = {
                file.relative_to(CODE_ROOT).as_posix(): self.files.hash(file)
                for file in self.code.closure(module)
            }
        return self._code_files[key]

    def code_files(self, name: str) -> dict[str, str]:
        module = self.by_name[name].module
        if not module:  # a stage made in a test, not from a module
            return {}
        return self.code_files_of(module)

    def raw_params(self, name: str) -> dict[str, Any]:
        table = self.raw.get(name, {})
        if not isinstance(table, dict):
            raise ParamsError(f"{self.params_path} [{name}]: expected a table, got {table!r}")
        return table

    def _raw_hash(self, name: str) -> str:
        return _digest(_without_full(self.raw.get(name, {})))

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
            for name in (*stage.inputs, *stage.optional_inputs, *stage.outputs):
                if name not in self.paths:
                    raise ParamsError(
                        f"{self.params_path} [artifacts]: stage {stage.name} needs a path "
                        f"for {name!r}"
                    )
        reject_unknown(
            self.paths,
            {n for s in self.stages for n in (*s.inputs, *s.optional_inputs, *s.outputs)},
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

    def _check_expected_seconds(self) -> dict[str, float]:
        """``[scheduler.seconds]``: each listed stage's usual run time (``make all``, 2 jobs)."""
        table = self.raw.get("scheduler", {})
        where = f"{self.params_path} [scheduler]"
        if not isinstance(table, dict):
            raise ParamsError(f"{where}: expected a table, got {table!r}")
        reject_unknown(table, ["seconds"], where)
        seconds = table.get("seconds", {})
        if not isinstance(seconds, dict):
            raise ParamsError(f"{where}.seconds: expected a table, got {seconds!r}")
        reject_unknown(seconds, self.by_name, f"{where}.seconds")
        for name, value in seconds.items():
            if isinstance(value, bool) or not isinstance(value, int | float) or value < 0:
                raise ParamsError(f"{where}.seconds.{name}: expected seconds >= 0, got {value!r}")
        return {name: float(value) for name, value in seconds.items()}

    def _last_seconds(self, file: str = SECONDS_FILE) -> dict[str, Any]:
        try:
            last = artifacts.read_json(self.root / STATE_DIR / file)
        except (OSError, ValueError):
            return {}
        return last if isinstance(last, dict) else {}

    def expected_seconds(self, name: str) -> float:
        """How long the stage is expected to run: its last run here, else
        ``[scheduler.seconds]``, else ``DEFAULT_SECONDS``. Only orders the work of a parallel
        run (``pipeline/scheduler.py``); it never decides whether a stage runs."""
        last = self._last_seconds().get(name)
        if isinstance(last, int | float) and not isinstance(last, bool) and last >= 0:
            return float(last)
        return self.expected.get(name, DEFAULT_SECONDS)

    def record_seconds(self, seconds: Mapping[str, float],
                       cpu: Mapping[str, float] | None = None) -> None:
        """Remember how long stages took, and (``cpu``) how much CPU time (caches beside the
        state: never compared, and written by the one process that runs or hands out the
        stages)."""
        for file, values in ((SECONDS_FILE, seconds), (CPU_SECONDS_FILE, cpu or {})):
            if values:
                last = self._last_seconds(file)
                last.update({name: round(value, 1) for name, value in values.items()})
                artifacts.write_json(self.root / STATE_DIR / file, last)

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

    def downstream(self, names: list[str]) -> list[str]:
        """The stages that consume, directly or not, what ``names`` produce, in run order."""
        affected = set(names)
        for name in self.order:
            stage = self.by_name[name]
            if any(self.producer.get(a) in affected for a in stage.inputs):
                affected.add(name)
        return [name for name in self.order if name in affected]

    # --- up-to-date checks -------------------------------------------------------------------

    def _paths_hash(self, name: str) -> dict[str, str]:
        stage = self.by_name[name]
        return {a: self.paths[a] for a in (*stage.inputs, *stage.optional_inputs, *stage.outputs)}

    def _params_hash(self, name: str) -> str:
        return _digest({"params": _without_full(as_plain(self.params[name])),
                        "paths": self._paths_hash(name)})

    def fingerprint(self, name: str) -> dict[str, Any]:
        """What a run of the stage depends on: input hashes, parameters, code files."""
        stage = self.by_name[name]
        inputs = {}
        for artifact in (*stage.inputs, *stage.optional_inputs):
            path = self.path(artifact)
            inputs[artifact] = self.files.content_hash(path) if path.exists() else None
        return {
            "inputs": inputs,
            "params": self._params_hash(name),
            "params_raw": self._raw_hash(name),
            "paths": self._paths_hash(name),
            "code": self.code_files(name),
        }

    def _state_path(self, name: str) -> Path:
        return self.root / STATE_DIR / f"{name}.json"

    def _state(self, name: str) -> dict[str, Any] | None:
        try:
            state = artifacts.read_json(self._state_path(name))
        except (OSError, ValueError):
            return None
        return state if isinstance(state, dict) and isinstance(state.get("code"), dict) else None

    def status(self, name: str) -> str:
        """'up to date', or the reason the stage would run (naming what changed)."""
        try:
            return self._status(name)
        finally:
            self.files.save()

    def _status(self, name: str) -> str:
        state = self._state(name)
        if state is None:
            return "never run"
        stage = self.by_name[name]
        for artifact in stage.inputs:
            path = self.path(artifact)
            if not path.exists():
                return f"input {artifact} missing"
            if state["inputs"].get(artifact) != self.files.content_hash(path):
                return f"input {artifact} changed"
        for artifact in stage.optional_inputs:
            path = self.path(artifact)
            now = self.files.content_hash(path) if path.exists() else None
            if state["inputs"].get(artifact) != now:
                return f"optional input {artifact} {'changed' if now else 'removed'}"
        if state.get("paths") != self._paths_hash(name):
            return "params changed"
        # The table's text is unchanged: the typed parameters are too, unless the code (and
        # with it a default) changed, which the code check below catches.
        if state.get("params_raw") != self._raw_hash(name) and \
                state.get("params") != self._params_hash(name):
            return "params changed"
        changed = self.code_changes(name, state)
        if changed:
            more = f" (+{len(changed) - 1} more)" if len(changed) > 1 else ""
            return f"code changed: {changed[0]}{more}"
        for artifact, digest in state["outputs"].items():
            path = self.path(artifact)
            if not path.exists():
                return f"output {artifact} missing"
            if self.files.content_hash(path) != digest:
                return f"output {artifact} altered"
        return "up to date"

    def code_changes(self, name: str, state: dict[str, Any] | None = None) -> list[str]:
        """Code files of the stage added, removed or edited since it last ran."""
        state = state if state is not None else self._state(name)
        if state is None:
            return []
        code = self.code_files(name)
        return sorted(f for f in set(code) | set(state["code"])
                      if code.get(f) != state["code"].get(f))

    # --- running -----------------------------------------------------------------------------

    def run_stage(self, name: str) -> None:
        stage = self.load(name)
        missing = [a for a in stage.inputs if not self.path(a).exists()]
        if missing:
            raise FileNotFoundError(
                f"stage {name}: missing input {', '.join(f'{a} ({self.path(a)})' for a in missing)}"
            )
        fingerprint = self.fingerprint(name)
        inputs = {a: artifacts.load(self.path(a)) for a in stage.inputs}
        inputs.update({a: artifacts.load(self.path(a)) if self.path(a).exists() else None
                       for a in stage.optional_inputs})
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
        fingerprint["outputs"] = {a: self.files.content_hash(self.path(a))
                                  for a in stage.outputs}
        artifacts.write_json(self._state_path(name), fingerprint)
        self.files.save()
        log.info("%s: done in %.1f s", name, time.perf_counter() - started)

    def run(self, targets: list[str] | None = None, force: bool = False, jobs: int = 1) -> int:
        """Run the targets (all stages if none) and what they need; return how many ran.

        ``jobs`` > 1 runs independent stages side by side in worker processes
        (``pipeline/scheduler.py``). Holds the project's build lock throughout: a second run
        started meanwhile stops with the holder's pid instead of racing on the same files."""
        names = self.upstream(list(targets)) if targets else list(self.order)
        if jobs < 1:
            raise ValueError(f"jobs must be at least 1, got {jobs}")
        ran = 0
        with build_lock(self.root / LOCK_FILE, command=f"run {' '.join(names)}"):
            if jobs > 1:
                from pipeline.scheduler import run_parallel

                ran = run_parallel(self, names, force, jobs)
            else:
                from pipeline.scheduler import cpu_seconds

                for name in names:
                    reason = "forced" if force else self.status(name)
                    if reason == "up to date":
                        log.info("%s: up to date, skipped", name)
                        continue
                    log.info("%s: running (%s)", name, reason)
                    started, cpu = time.perf_counter(), cpu_seconds()
                    self.run_stage(name)
                    self.record_seconds({name: time.perf_counter() - started},
                                        {name: cpu_seconds() - cpu})
                    ran += 1
        if ran == 0:
            log.info("nothing to do: every stage is up to date")
        return ran
