"""Run independent stages side by side: ``python -m pipeline run --jobs 2``.

Stages whose inputs do not depend on each other (the UCI chain, the laser-log chain, the
simulated demonstrations, each model family's sweep) can run at the same time. The runner
decides, in dependency order, which stages are out of date once everything upstream of them
has finished, and hands each to a worker process that runs it exactly as ``run_stage`` does
in-process (load inputs, run, write outputs atomically, record state). The first failure stops
new work; stages already running finish; the failure is raised as the stage raised it.

Which ready stage goes first matters on few workers: a long chain started late ends the run
alone on one core. A worker that frees up takes the ready stage with the longest *remaining
path* (its expected time plus the longest chain of expected times downstream of it: the
critical-path rule), from each stage's last run time or ``[scheduler.seconds]`` in params.toml
(``Graph.expected_seconds``). Only the order changes: every stage runs exactly as before.

A stage with a pool of its own (``n_workers``/``n_jobs``) gets a *worker budget*
(``$PIPELINE_STAGE_WORKERS``, :mod:`pipeline.parallel`): the free workers when it starts,
shared among the stages starting with it. Started alone it may use all ``jobs`` cores; beside
another stage it gets one and runs its items in the runner's worker, so two cores never carry
three or four processes that each paid their start-up. The budget changes how many processes
run a stage's items, never what they compute.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import pickle
import resource
import sys
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pipeline.graph import Graph

log = logging.getLogger("pipeline")


def _init_worker(level: int) -> None:
    logging.basicConfig(level=level, format="%(levelname)s %(message)s")
    logging.getLogger("pgmpy").setLevel(logging.WARNING)
    logging.captureWarnings(True)


def _portable(err: BaseException) -> BaseException:
    """The exception itself if it survives the trip to the parent process, else its text."""
    try:
        pickle.loads(pickle.dumps(err))  # process-to-process only: never stored
        return err
    except Exception:
        return RuntimeError(f"{type(err).__name__}: {err}")


def cpu_seconds() -> float:
    """CPU time (user + system) of this process and of its children that have ended."""
    own, children = (resource.getrusage(who) for who in (resource.RUSAGE_SELF,
                                                          resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


#: The graph a worker runs its stages with, built at its first stage. A worker lives for one
#: ``run_parallel`` (its pool is that run's), in which params.toml and the code stay as they
#: were: building the graph again for every stage (every stage module's import closure, every
#: parameter table not run yet) cost ~0.5 s of CPU per stage. What a stage's run reads from
#: disk (states, inputs, file hashes by size, time and inode) is read afresh each time.
_GRAPHS: dict[tuple[str, str], Graph] = {}


def _run_in_worker(params_path: str, root: str, name: str, budget: int | None = None
                   ) -> tuple[BaseException | None, float]:
    """(the stage's error or None, the CPU seconds it took, its own pools' processes included).
    ``budget``: the stage's worker budget (``$PIPELINE_STAGE_WORKERS`` while it runs)."""
    from pipeline.graph import Graph
    from pipeline.parallel import ENV_WORKERS

    started = cpu_seconds()
    before = os.environ.get(ENV_WORKERS)
    if budget is not None:
        os.environ[ENV_WORKERS] = str(budget)
    try:
        key = (params_path, root)
        if key not in _GRAPHS:
            _GRAPHS[key] = Graph(params_path, root=root)
        _GRAPHS[key].run_stage(name)
    except BaseException as err:  # reported to the parent, which raises it
        return _portable(err), 0.0
    finally:
        _stop_joblib_workers()
        if before is None:
            os.environ.pop(ENV_WORKERS, None)
        else:
            os.environ[ENV_WORKERS] = before
    return None, cpu_seconds() - started


def _stop_joblib_workers() -> None:
    """Stop the worker processes a stage's joblib calls left waiting for more work.

    A process-pool worker joins its children when it exits, and loky's idle workers never
    exit on their own: left running, they would keep the pool from shutting down."""
    reusable = sys.modules.get("joblib.externals.loky.reusable_executor")
    executor = getattr(reusable, "_executor", None) if reusable is not None else None
    if executor is not None:
        executor.shutdown(wait=True, kill_workers=True)


def remaining_paths(upstream: dict[str, set[str]], names: list[str],
                    seconds: dict[str, float]) -> dict[str, float]:
    """Each stage's expected time plus the longest chain of expected times that depends on it
    (``names`` in run order; ``upstream``: each stage's producers among them)."""
    downstream: dict[str, list[str]] = {name: [] for name in names}
    for name in names:
        for producer in upstream[name]:
            downstream[producer].append(name)
    remaining: dict[str, float] = {}
    for name in reversed(names):
        remaining[name] = seconds[name] + max((remaining[d] for d in downstream[name]),
                                              default=0.0)
    return remaining


def stage_budget(free: int, starting: int) -> int:
    """Each stage's worker budget when ``starting`` stages start on ``free`` idle workers: an
    equal share, at least one. (With 2 jobs: 2 for a stage that starts alone, else 1. A stage
    started alone had nothing else ready, so nothing can start beside it before it ends.)"""
    return max(1, free // max(1, starting))


def run_parallel(graph: Graph, names: list[str], force: bool, jobs: int) -> int:
    """Run the out-of-date stages among ``names`` (in run order) on ``jobs`` workers, the
    ready stage with the longest remaining path first."""
    needed = set(names)
    upstream = {name: {graph.producer[a] for a in graph.by_name[name].inputs
                       if graph.producer.get(a) in needed} for name in names}
    remaining = remaining_paths(upstream, names, {n: graph.expected_seconds(n) for n in names})
    rank = {name: i for i, name in enumerate(names)}
    pending, finished = list(names), set()
    ready: list[tuple[str, str]] = []  # (stage, why it runs): upstream done
    running: dict[Future, str] = {}
    started: dict[str, float] = {}
    took: dict[str, float] = {}
    cpu: dict[str, float] = {}
    failure: BaseException | None = None
    ran = 0
    pool: ProcessPoolExecutor | None = None  # started only when a stage has to run

    def submit(name: str, budget: int) -> Future:
        nonlocal pool
        if pool is None:
            context = multiprocessing.get_context("spawn")  # no fork of a threaded process
            pool = stack.enter_context(ProcessPoolExecutor(
                jobs, mp_context=context, initializer=_init_worker,
                initargs=(log.getEffectiveLevel(),)))
        return pool.submit(_run_in_worker, str(graph.params_path), str(Path(graph.root)), name,
                           budget)

    with contextlib.ExitStack() as stack:
        while pending or ready or running:
            progress = failure is None
            while progress:
                progress = False
                for name in [n for n in pending if upstream[n] <= finished]:
                    pending.remove(name)
                    reason = "forced" if force else graph.status(name)
                    if reason == "up to date":
                        log.info("%s: up to date, skipped", name)
                        finished.add(name)
                        progress = True
                        continue
                    ready.append((name, reason))
            # No more than `jobs` at a time: a stage queued in the pool could not be overtaken.
            ready.sort(key=lambda item: (-remaining[item[0]], rank[item[0]]))
            free = jobs - len(running)
            budget = stage_budget(free, min(free, len(ready)))
            while failure is None and ready and len(running) < jobs:
                name, reason = ready.pop(0)
                log.info("%s: running (%s)", name, reason)
                log.info("%s: worker budget %d", name, budget)
                started[name] = time.perf_counter()
                running[submit(name, budget)] = name
            if not running:
                break
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                name = running.pop(future)
                error, spent = future.result()
                if error is None:
                    took[name], cpu[name] = time.perf_counter() - started[name], spent
                    log.info("%s: finished, %.1f s wall, %.1f s CPU", name, took[name], cpu[name])
                    finished.add(name)
                    ran += 1
                elif failure is None:
                    failure = error
                    log.error("%s failed; waiting for the stages still running", name)
    graph.record_seconds(took, cpu)
    if failure is not None:
        raise failure
    return ran
