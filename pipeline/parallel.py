"""One executor interface for parameter sweeps and per-log stages.

``get_executor()`` returns an ``Executor`` whose ``map(fn, items)`` returns ``[fn(x) for x in
items]``, in order, whichever backend runs it:

- ``"serial"`` (or ``n_workers=1``): in this process, one item after another (debugging,
  profiling, tiny jobs);
- ``"processes"`` (the default): a ``concurrent.futures.ProcessPoolExecutor`` of ``n_workers``
  (default ``os.cpu_count()``) processes started with ``spawn``: a fresh interpreter per worker,
  so nothing inherited from this process (threads, open files, RNG state) can change a result,
  and the same start method on every platform;
- Dask: ``distributed.Client(address)`` when ``scheduler`` is an address (``tcp://HOST:PORT``,
  or any ``protocol://...`` Dask accepts), or when ``scheduler`` is None and the environment
  variable ``PIPELINE_DASK_SCHEDULER`` holds one. The cluster decides the worker count.

The runner (``python -m pipeline run --jobs N``) hands each stage a *worker budget* in the
environment variable ``PIPELINE_STAGE_WORKERS``: its share of the N cores beside the stages
running at the same time. ``get_executor`` and :func:`budgeted` cap a local worker count at it,
so two stages side by side on two cores run one process each (a budget of 1: serial, in the
runner's own worker, whose imports are warm) instead of four processes that each pay their
start-up and imports. The budget is the runner's, not a parameter: it never enters a stage's
parameters hash, and it must not change a result (``fn`` pure, as below).

Results are identical across backends when ``fn`` is pure, i.e. depends only on its argument
(seed randomness from the item: ``np.random.default_rng(seed)``). For processes and Dask, ``fn``
and the items must pickle: a module-level function, importable by the workers (for a remote
cluster, the project installed there too). Scripts that map must guard their entry point with
``if __name__ == "__main__":`` (spawned workers import the main script; ``python -m ...``
entry points are not re-run). Use the executor as a context manager: leaving it shuts the pool
down or closes the Dask client (never the cluster itself).
"""

from __future__ import annotations

import math
import multiprocessing
import os
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from types import TracebackType
from typing import Any, Self

ENV_SCHEDULER = "PIPELINE_DASK_SCHEDULER"
#: The runner's worker budget for the stage it runs (a positive integer; unset: no cap).
ENV_WORKERS = "PIPELINE_STAGE_WORKERS"
BACKENDS = ("serial", "processes", "dask")


def worker_budget() -> int | None:
    """The runner's worker budget for this stage (``$PIPELINE_STAGE_WORKERS``), None if unset."""
    text = os.environ.get(ENV_WORKERS, "").strip()
    if not text:
        return None
    try:
        budget = int(text)
    except ValueError:
        budget = 0
    if budget < 1:
        raise ValueError(f"${ENV_WORKERS} must be a positive integer, got {text!r}")
    return budget


def budgeted(n_workers: int | None) -> int | None:
    """A local worker count (None: ``os.cpu_count()``) capped by the runner's budget: the
    count a stage's own pool (``get_executor``, ``joblib.Parallel(n_jobs=...)``) should use."""
    budget = worker_budget()
    if budget is None:
        return n_workers
    return min(n_workers or os.cpu_count() or 1, budget)


class Executor:
    """Base: ``map``, ``close``, context manager. ``backend`` names the backend, ``n_workers``
    the parallelism (None: unknown)."""

    backend = "?"

    def __init__(self) -> None:
        self.n_workers: int | None = None
        self._closed = False

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> list[Any]:
        if self._closed:
            raise RuntimeError(f"the {self.backend} executor is closed")
        return self._map(fn, list(items))

    def _map(self, fn: Callable[[Any], Any], items: list[Any]) -> list[Any]:
        raise NotImplementedError

    def close(self) -> None:
        self._closed = True

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<{type(self).__name__} backend={self.backend} n_workers={self.n_workers}>"


class SerialExecutor(Executor):
    backend = "serial"

    def __init__(self) -> None:
        super().__init__()
        self.n_workers = 1

    def _map(self, fn: Callable[[Any], Any], items: list[Any]) -> list[Any]:
        return [fn(item) for item in items]


class ProcessExecutor(Executor):
    """Local processes; the pool starts at the first ``map`` (workers on demand) and is reused
    until ``close``."""

    backend = "processes"

    def __init__(self, n_workers: int | None = None, start_method: str = "spawn") -> None:
        super().__init__()
        self.n_workers = n_workers or os.cpu_count() or 1
        self.start_method = start_method
        self._pool: ProcessPoolExecutor | None = None

    def _map(self, fn: Callable[[Any], Any], items: list[Any]) -> list[Any]:
        if not items:
            return []
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self.n_workers,
                mp_context=multiprocessing.get_context(self.start_method))
        # A few chunks per worker: less pickling overhead for many small items, still balanced.
        chunksize = max(1, math.ceil(len(items) / (4 * self.n_workers)))
        return list(self._pool.map(fn, items, chunksize=chunksize))

    def close(self) -> None:
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        super().close()


class DaskExecutor(Executor):
    """A ``distributed.Client`` connected to an existing scheduler (closed with the executor;
    the cluster keeps running)."""

    backend = "dask"

    def __init__(self, address: str, timeout: float | None = None) -> None:
        super().__init__()
        from distributed import Client  # only this backend needs distributed imported

        self.address = address
        kwargs = {} if timeout is None else {"timeout": timeout}
        self._client = Client(address, set_as_default=False, **kwargs)
        self.n_workers = len(self._client.scheduler_info().get("workers", {})) or None

    @property
    def client(self) -> Any:
        return self._client

    def _map(self, fn: Callable[[Any], Any], items: list[Any]) -> list[Any]:
        if not items:
            return []
        # pure=False: equal items still run once each (fn may be impure by mistake; the same
        # count of calls as the other backends).
        futures = self._client.map(fn, items, pure=False)
        try:
            return self._client.gather(futures)
        except BaseException:
            self._client.cancel(futures)  # stop the rest of a failed map
            raise

    def close(self) -> None:
        if not self._closed:
            self._client.close()
        super().close()


def _is_address(text: str) -> bool:
    return "://" in text


def get_executor(scheduler: str | None = None, n_workers: int | None = None) -> Executor:
    """The executor for ``scheduler``: ``"serial"``, ``"processes"``, a Dask scheduler address,
    or None (then ``$PIPELINE_DASK_SCHEDULER`` if set, else serial for ``n_workers=1``, else
    processes). ``n_workers`` sizes the local pool (default ``os.cpu_count()``), capped by the
    runner's worker budget (:func:`budgeted`); a Dask cluster has its own workers and ignores
    it."""
    if n_workers is not None and (isinstance(n_workers, bool) or not isinstance(n_workers, int)
                                  or n_workers < 1):
        raise ValueError(f"n_workers must be a positive integer or None, got {n_workers!r}")
    n_workers = budgeted(n_workers)
    source = "scheduler"
    if scheduler is None:
        env = os.environ.get(ENV_SCHEDULER, "").strip()
        if env:
            scheduler, source = env, f"${ENV_SCHEDULER}"
    if scheduler is None:
        return SerialExecutor() if n_workers == 1 else ProcessExecutor(n_workers)
    if scheduler == "serial":
        return SerialExecutor()
    if scheduler == "processes":
        return ProcessExecutor(n_workers)
    if _is_address(scheduler):
        return DaskExecutor(scheduler)
    raise ValueError(f"{source} {scheduler!r} is neither 'serial', 'processes' nor a Dask "
                     "scheduler address like 'tcp://host:8786'")
