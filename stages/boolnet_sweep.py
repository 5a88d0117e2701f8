"""Stage boolnet_sweep: random Boolean networks adapt online to avoid obstacles (foot-bot, IR
ring in 6 blocks, binary wheels), over processes × biases × runs × re-evaluation settings.

Every (re-evaluation setting, chunk) is one job whose robots adapt together in one batched
simulation; jobs go through one executor (local processes, or Dask when ``scheduler`` or
$PIPELINE_DASK_SCHEDULER names one), with identical results. ``make all`` runs the reduced
sizes in params.toml; the published sizes are ``[boolnet_sweep] preset = "full"`` (README).
"""

from __future__ import annotations

import io
import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.evaluation.boolnet_params import PROCESS_NAMES, check_common, run_jobs
from pipeline.params import ParamsError, check_full_sizes
from pipeline.stage import Stage

log = logging.getLogger("pipeline")
#: The published sweep: 50 runs of 30 tests of 1,200 steps (3,600 s) per (process, bias) at
#: N = 25, four times as long (120 tests) at N = 100. Incremental runs also start from 9
#: nodes (6 input + 2 output + 1), for 2,160 s (18 tests) and 6,480 s (54 tests).
FULL = {"n_runs": 50, "n_tests": 30}
FULL_TESTS_BY_SIZE = {100: 120}
FROM_9_NODES = 9
FULL_FROM_9_TESTS_BY_SIZE = {25: 18, 100: 54}


@dataclass(frozen=True)
class Params:
    seed: int = 0
    preset: str = "reduced"  # "reduced": the sizes below; "full": 50 runs × 30 tests
    processes: list[str] = field(default_factory=lambda: list(PROCESS_NAMES))
    biases: list[float] = field(default_factory=lambda: [0.1, 0.21, 0.5, 0.79, 0.9])
    reevaluate: list[float] = field(default_factory=lambda: [0.0, 0.2])
    n_nodes: int = 25
    n_runs: int = 2
    n_tests: int = 8
    from_9_tests: int = 5  # tests of the incremental_from_9 runs (reduced preset)
    test_steps: int = 1200
    remeasure_tests: int = 2
    noise: float = 0.03
    arena: str = "arena_thesis"
    generalisation_arena: str = "arena_thesis_clutter"
    generalisation_threshold: float = 0.9
    n_chunks: int = 2  # jobs per re-evaluation setting (results depend on it, not on backend)
    scheduler: str = ""  # "" = local processes (or PIPELINE_DASK_SCHEDULER); tcp://HOST:PORT
    n_workers: int = 2
    full: dict[str, Any] = field(default_factory=dict)  # [.full]: preset = "full"

    def __post_init__(self) -> None:
        check_full_sizes(self, "boolnet_sweep")
        check_common(self.preset, self.processes, self.biases, self.reevaluate)
        if min(self.n_runs, self.n_tests, self.test_steps, self.n_chunks, self.from_9_tests) < 1:
            raise ParamsError("n_runs, n_tests, from_9_tests, test_steps and n_chunks must be ≥ 1")

    def sizes(self) -> dict[str, int]:
        if self.preset == "full":
            n_tests = FULL_TESTS_BY_SIZE.get(self.n_nodes, FULL["n_tests"])
            from_9 = FULL_FROM_9_TESTS_BY_SIZE.get(self.n_nodes, round(0.6 * n_tests))
            return {**FULL, "n_tests": n_tests, "from_9_tests": from_9}
        return {"n_runs": self.n_runs, "n_tests": self.n_tests, "from_9_tests": self.from_9_tests}


def make_jobs(params: Params) -> list:
    """Per re-evaluation setting: ``n_chunks`` jobs of the N-node runs, and one job of the
    incremental runs from 9 nodes (a different size and length, so a batch of its own)."""
    from pipeline.evaluation.boolnet_runs import BoolnetJob

    sizes = params.sizes()
    cells = [(p, b) for p in params.processes if p != "incremental_from_9"
             for b in params.biases for _ in range(sizes["n_runs"])]
    small = [("incremental_from_9", b) for p in params.processes if p == "incremental_from_9"
             for b in params.biases for _ in range(sizes["n_runs"])]
    jobs = []
    for v, reeval in enumerate(params.reevaluate):
        parts = [(c, cells, part, params.n_nodes, sizes["n_tests"]) for c, part in
                 enumerate(np.array_split(np.arange(len(cells)), params.n_chunks))]
        if small:
            parts.append((params.n_chunks, small, np.arange(len(small)), FROM_9_NODES,
                          sizes["from_9_tests"]))
        for c, rows, part, n_nodes, n_tests in parts:
            if len(part) == 0:
                continue
            jobs.append(BoolnetJob(
                seed=params.seed * 1000 + v * 100 + c,
                processes=tuple(rows[i][0] for i in part),
                biases=tuple(float(rows[i][1]) for i in part), reevaluate=float(reeval),
                n_nodes=n_nodes, n_tests=n_tests, test_steps=params.test_steps,
                noise=params.noise, arena=params.arena,
                generalisation_arena=params.generalisation_arena,
                remeasure_tests=params.remeasure_tests))
    return jobs


def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return buffer.getvalue()


def _trace(jobs: list, results: list[dict], robots: list[dict], params: Params) -> bytes:
    """The best and the worst champion (by re-measured fitness) re-run for one test, as an NPZ
    trace (stage record turns it into a recording): trace_champions' arrays, the two labels,
    each one's fitness per adaptation test and the arena."""
    from pipeline.evaluation.boolnet_runs import trace_champions

    where = [(j, i) for j, res in enumerate(results) for i in range(len(res["robots"]))]
    score = np.array([r["remeasured"] for r in robots])
    best, worst = int(np.nanargmax(score)), int(np.nanargmin(score))
    trace = trace_champions([r["champions"] for r in results], [where[best], where[worst]],
                            jobs[0], params.seed)
    labels = [f"best_{robots[best]['process']}_p{robots[best]['bias']:g}",
              f"worst_{robots[worst]['process']}_p{robots[worst]['bias']:g}"]
    fitness = [robots[k]["fitness"] for k in (best, worst)]
    n_tests = max(len(f) for f in fitness)
    tests = np.full((2, n_tests), np.nan)
    for k, f in enumerate(fitness):
        tests[k, :len(f)] = f
    return _npz_bytes({**trace, "labels": np.array(labels), "test_fitness": tests,
                       "remeasured": score[[best, worst]], "arena": np.array(params.arena)})


def _analyse_best(results: list[dict], robots: list[dict], seed: int, n_best: int = 10) -> list:
    """Derrida value and the free-space attractor (all sensor bits 0) of the champions with
    the highest re-measured fitness; beside them boolforge's exact Derrida value and its census
    of free-space attractors from 200 random states (a lower bound on their number)."""
    from pipeline.models.boolnet.analysis import attractor, derrida_value
    from pipeline.models.boolnet.boolforge_adapter import clamped_attractors, exact_derrida
    from pipeline.models.boolnet.network import Networks

    where = [(j, i) for j, res in enumerate(results) for i in range(len(res["robots"]))]
    score = np.nan_to_num(np.array([r["remeasured"] for r in robots]), nan=-1.0)
    order = np.argsort(-score, kind="stable")[:n_best]
    rows = []
    for idx in order:
        j, i = where[idx]
        arrays = {k: v[i:i + 1] for k, v in results[j]["champions"].items()}
        net = Networks(**arrays)
        rng = np.random.default_rng([seed, int(idx)])
        free = attractor(net, np.zeros((1, net.input_nodes.shape[1]), np.uint8))
        census = clamped_attractors(net, 0, np.zeros(net.input_nodes.shape[1], np.uint8),
                                    n_starts=200, seed=seed + int(idx))
        r = robots[idx]
        rows.append({"process": r["process"], "bias": r["bias"], "reevaluate": r["reevaluate"],
                     "remeasured": r["remeasured"], "recorded": r["champion_fitness"][-1],
                     "n_nodes": int(net.n_nodes[0]),
                     "derrida": float(derrida_value(net, rng)[0]),
                     "derrida_exact": exact_derrida(net, 0),
                     "free_attractors": census["n_found"],
                     "free_attractor_lengths": census["cycle_lengths"],
                     "free_cycle": int(free["cycle"][0]),
                     "free_transient": int(free["transient"][0]),
                     "free_both_wheels_on": float(free["both_wheels_on"][0])})
    return rows


def run(inputs: dict, params: Params) -> dict:
    from pipeline.evaluation.boolnet_runs import run_job
    from pipeline.evaluation.boolnet_summary import summarise
    from pipeline.viz import boolnet_figures

    jobs = make_jobs(params)
    results, robots = run_jobs(run_job, jobs, params.scheduler, params.n_workers)
    summary = summarise(robots, params.generalisation_threshold)
    sizes = params.sizes()
    for row in summary["cells"]:
        log.info("boolnet_sweep: reeval %.1f %-15s p=%.2f median recorded %.2f re-measured "
                 "%.2f", row["reevaluate"], row["process"], row["bias"],
                 row["recorded_median"], row["remeasured_median"])
    summary["best_networks"] = _analyse_best(results, robots, params.seed)
    files = boolnet_figures.sweep_figures(summary, robots)
    for k, (job, res) in enumerate(zip(jobs, results, strict=True)):
        files[f"champions_reeval{job.reevaluate:g}_chunk{k}.npz"] = _npz_bytes(res["champions"])
    return {"boolnet_sweep": {"preset": params.preset, **sizes, "n_nodes": params.n_nodes,
                              "test_steps": params.test_steps, "noise": params.noise,
                              "arena": params.arena, "summary": summary, "robots": robots},
            "boolnet_figures": files, "boolnet_trace": _trace(jobs, results, robots, params)}


STAGE = Stage(
    name="boolnet_sweep",
    run=run,
    inputs=(),
    outputs=("boolnet_sweep", "boolnet_figures", "boolnet_trace"),
    params_type=Params,
    description="Boolean-network controllers adapt online to avoid obstacles (sweep)",
)
