"""Boolean-network robot-following runs (the thesis' chapter 4.3): one job = one batch.

Like :mod:`pipeline.evaluation.boolnet_runs`, with the following coupling: 12 input bits (6
proximity blocks, 6 range-and-bearing sectors), fitness F_avoid/3 + 2/3·F2 (the published
weights), the preys of :class:`~pipeline.sim.follow_coupling.FollowTask`. Incremental runs
score avoidance alone for their first half, as published. After adaptation every champion is
measured again on fresh tests (new starts, new preys) in the training arena, then in the
generalisation arena; the share of steps on target of those tests is kept too (following
alone, F2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.models.boolnet import PROCESSES, AdaptationConfig, adapt, random_networks
from pipeline.models.boolnet.adaptation import run_test
from pipeline.sim.follow_coupling import FollowEnvironment, FollowTask

N_INPUTS = 12  # 6 proximity blocks + 6 RAB sectors


@dataclass(frozen=True)
class FollowJob:
    seed: int
    processes: tuple[str, ...]  # one per robot
    biases: tuple[float, ...]
    variant: str = "less_static"
    task: FollowTask = FollowTask()
    reevaluate: float = 0.0
    n_nodes: int = 25
    n_tests: int = 60
    test_steps: int = 1200
    follow_weight: float = 2 / 3
    noise: float = 0.03
    arena: str = "arena_thesis"
    generalisation_arena: str = "arena_thesis_clutter"
    remeasure_tests: int = 2


def _remeasure(job: FollowJob, champion, scenario: str, stream: int) -> tuple[np.ndarray, ...]:
    """Mean full fitness and mean F2 (following alone) of fresh tests of copies of the
    champions."""
    nan = np.full(champion.n_robots, np.nan)
    if job.remeasure_tests < 1:
        return nan, nan
    net = champion.copy()
    env = FollowEnvironment(scenario, net.n_robots, np.random.default_rng([job.seed, stream]),
                            job.task, noise=job.noise)
    full, follow = [], []
    for _ in range(job.remeasure_tests):
        full.append(run_test(env, net, job.test_steps, follow_weight=job.follow_weight))
        # The following term alone, from the same kind of fresh test: weight 1 on F2.
        follow.append(run_test(env, net, job.test_steps, follow_weight=1.0))
    return np.mean(full, axis=0), np.mean(follow, axis=0)


def run_follow_job(job: FollowJob) -> dict:
    """Adapt every robot of the job to follow the preys; per robot the same fields as an
    obstacle-avoidance run plus the following share of its re-measured tests."""
    r = len(job.processes)
    codes = np.array([PROCESSES.index(p) for p in job.processes], np.int64)
    bias = np.asarray(job.biases, np.float64)
    edit_rng = np.random.default_rng([job.seed, 0])
    net = random_networks(edit_rng, r, job.n_nodes, bias, n_in=N_INPUTS,
                          capacity=job.n_nodes + job.n_tests)
    env = FollowEnvironment(job.arena, r, np.random.default_rng([job.seed, 1]), job.task,
                            noise=job.noise)
    config = AdaptationConfig(n_tests=job.n_tests, test_steps=job.test_steps,
                              reevaluate=job.reevaluate, n_nodes=job.n_nodes,
                              follow_weight=job.follow_weight)
    avoid_only = np.where(codes == PROCESSES.index("incremental"), job.n_tests // 2, 0)
    res = adapt(env, net, codes, bias, config, edit_rng, avoid_only=avoid_only)
    remeasured, following = _remeasure(job, res.champion, job.arena, 2)
    general, general_following = _remeasure(job, res.champion, job.generalisation_arena, 3)
    robots = [{
        "variant": job.variant, "process": job.processes[i], "bias": float(bias[i]),
        "reevaluate": job.reevaluate,
        "fitness": res.fitness[i].tolist(),
        "champion_fitness": res.champion_fitness[i].tolist(),
        "n_reevaluated": int(res.reevaluated[i].sum()),
        "n_accepted": int(res.accepted[i].sum()),
        "n_nodes": res.n_nodes[i].tolist(),
        "remeasured": float(remeasured[i]), "remeasured_following": float(following[i]),
        "generalisation": float(general[i]),
        "generalisation_following": float(general_following[i]),
    } for i in range(r)]
    return {"seed": job.seed, "robots": robots, "champions": res.champion.to_arrays()}
