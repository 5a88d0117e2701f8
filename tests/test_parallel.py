"""One executor interface: a seeded sweep gives the same list on every backend."""

from __future__ import annotations

import numpy as np
import pytest
from distributed import LocalCluster

from pipeline.parallel import (
    ENV_SCHEDULER,
    ENV_WORKERS,
    DaskExecutor,
    ProcessExecutor,
    SerialExecutor,
    budgeted,
    get_executor,
)

ITEMS = [(seed, param) for seed in (3, 1, 2, 0) for param in (10.0, 0.1, 1.0)]


def sweep_point(item: tuple[int, float]) -> tuple[int, float, float, list[int]]:
    """A pure function of (seed, param): every backend must give exactly this."""
    seed, param = item
    rng = np.random.default_rng(seed)
    x = rng.normal(param, 1.0, 2000)
    return seed, param, float(np.mean(x ** 2)), rng.integers(0, 10**9, 3).tolist()


def fail_on_negative(x: int) -> int:
    if x < 0:
        raise ValueError(f"negative item {x}")
    return x


@pytest.fixture(scope="module")
def expected() -> list:
    return [sweep_point(item) for item in ITEMS]


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=None) as c:
        yield c


@pytest.fixture(autouse=True)
def no_env_scheduler(monkeypatch):
    monkeypatch.delenv(ENV_SCHEDULER, raising=False)
    monkeypatch.delenv(ENV_WORKERS, raising=False)


def test_serial(expected):
    with get_executor(n_workers=1) as ex:
        assert isinstance(ex, SerialExecutor)
        assert ex.map(sweep_point, ITEMS) == expected
        assert ex.map(sweep_point, iter(ITEMS[:2])) == expected[:2]  # any iterable


def test_local_processes(expected):
    with get_executor(n_workers=2) as ex:
        assert isinstance(ex, ProcessExecutor) and ex.n_workers == 2
        assert ex.map(sweep_point, ITEMS) == expected
        assert ex.map(sweep_point, ITEMS[::-1]) == expected[::-1]  # order kept, pool reused
        assert ex.map(sweep_point, []) == []
        with pytest.raises(ValueError, match="negative item -1"):
            ex.map(fail_on_negative, [1, -1, 2])
    assert ex._pool is None
    with pytest.raises(RuntimeError, match="closed"):
        ex.map(sweep_point, ITEMS)


def test_default_is_processes_with_cpu_count(monkeypatch):
    monkeypatch.setattr("os.cpu_count", lambda: 3)
    with get_executor() as ex:
        assert isinstance(ex, ProcessExecutor) and ex.n_workers == 3
    with get_executor("processes", n_workers=2) as ex:
        assert isinstance(ex, ProcessExecutor) and ex.n_workers == 2


def test_the_runner_budget_caps_local_workers_and_changes_no_result(expected, monkeypatch):
    """``pipeline run --jobs N`` gives each stage a worker budget: a stage's pool never has
    more processes than that, and a budget of 1 runs the items here, with the same results."""
    monkeypatch.setattr("os.cpu_count", lambda: 3)
    assert budgeted(2) == 2 and budgeted(None) is None  # no budget: the stage's own count
    monkeypatch.setenv(ENV_WORKERS, "1")
    assert (budgeted(2), budgeted(None), budgeted(1)) == (1, 1, 1)
    with get_executor(n_workers=2) as ex:
        assert isinstance(ex, SerialExecutor)
        assert ex.map(sweep_point, ITEMS) == expected
    monkeypatch.setenv(ENV_WORKERS, "2")
    assert (budgeted(4), budgeted(None), budgeted(1)) == (2, 2, 1)
    with get_executor("processes", n_workers=4) as ex:
        assert isinstance(ex, ProcessExecutor) and ex.n_workers == 2
        assert ex.map(sweep_point, ITEMS) == expected
    with get_executor() as ex:  # the cpu count (3), capped
        assert isinstance(ex, ProcessExecutor) and ex.n_workers == 2
    for bad in ("0", "two", "-1"):
        monkeypatch.setenv(ENV_WORKERS, bad)
        with pytest.raises(ValueError, match=ENV_WORKERS):
            budgeted(2)


def test_dask_address(expected, cluster):
    with get_executor(cluster.scheduler_address) as ex:
        assert isinstance(ex, DaskExecutor) and ex.n_workers == 2
        assert ex.map(sweep_point, ITEMS) == expected
        assert ex.map(sweep_point, [ITEMS[0]] * 3) == [expected[0]] * 3  # equal items, each run
        with pytest.raises(ValueError, match="negative item -1"):
            ex.map(fail_on_negative, [1, -1, 2])
        client = ex.client
    assert client.status == "closed"
    assert cluster.scheduler.status.name == "running"  # the cluster outlives the executor


def test_environment_variable_selects_dask(expected, cluster, monkeypatch):
    monkeypatch.setenv(ENV_SCHEDULER, cluster.scheduler_address)
    with get_executor() as ex:
        assert isinstance(ex, DaskExecutor) and ex.address == cluster.scheduler_address
        assert ex.map(sweep_point, ITEMS) == expected
    with get_executor("serial") as ex:  # an explicit choice wins over the environment
        assert isinstance(ex, SerialExecutor)


def test_bad_arguments(monkeypatch):
    with pytest.raises(ValueError, match="n_workers"):
        get_executor(n_workers=0)
    with pytest.raises(ValueError, match="'threads'"):
        get_executor("threads")
    monkeypatch.setenv(ENV_SCHEDULER, "localhost:8786")
    with pytest.raises(ValueError, match=ENV_SCHEDULER):
        get_executor()
