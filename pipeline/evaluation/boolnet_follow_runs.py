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

from pipeline.evaluation.boolnet_runs import BoolnetJob, node_slots, robot_record
from pipeline.models.boolnet import PROCESSES, AdaptationConfig, adapt, random_networks
from pipeline.models.boolnet.adaptation import run_test
from pipeline.sim.follow_coupling import FollowEnvironment, FollowTask

N_INPUTS = 12  # 6 proximity blocks + 6 RAB sectors


@dataclass(frozen=True)
class FollowJob(BoolnetJob):
    """An obstacle-avoidance job's fields, plus the robots' task variants (batched: they
    share the number of preys)."""

    variants: tuple[str, ...] = ()  # one per robot, names in VARIANTS
    n_tests: int = 60  # the published 7,200 s

    def tasks(self) -> list[FollowTask]:
        return [VARIANTS[v][0] for v in self.variants]

    def weights(self) -> np.ndarray:
        return np.array([VARIANTS[v][1] for v in self.variants])


class _CountingTarget:
    """The environment, also summing the following term run_test reads on scored steps."""

    def __init__(self, env: FollowEnvironment) -> None:
        self.env, self.total, self.steps = env, 0.0, 0
        self.sense, self.act = env.sense, env.act

    def on_target(self) -> np.ndarray:
        value = self.env.on_target()
        self.total, self.steps = self.total + value, self.steps + 1
        return value


def _remeasure(job: FollowJob, champion, scenario: str, stream: int) -> tuple[np.ndarray, ...]:
    """Mean fitness of fresh tests of copies of the champions, and the share of those tests'
    scored steps on target (F2, following alone)."""
    nan = np.full(champion.n_robots, np.nan)
    if job.remeasure_tests < 1:
        return nan, nan
    net = champion.copy()
    env = _CountingTarget(FollowEnvironment(
        scenario, net.n_robots, np.random.default_rng([job.seed, stream]), job.tasks(),
        noise=job.noise))
    scores = [run_test(env, net, job.test_steps, follow_weight=job.weights())
              for _ in range(job.remeasure_tests)]
    return np.mean(scores, axis=0), env.total / max(1, env.steps)


def run_follow_job(job: FollowJob) -> dict:
    """Adapt every robot of the job to follow the preys; per robot the same fields as an
    obstacle-avoidance run plus the following share of its re-measured tests."""
    r = len(job.processes)
    codes = np.array([PROCESSES.index(p) for p in job.processes], np.int64)
    bias = np.asarray(job.biases, np.float64)
    edit_rng = np.random.default_rng([job.seed, 0])
    net = random_networks(edit_rng, r, job.n_nodes, bias, n_in=N_INPUTS,
                          capacity=node_slots(job, codes))
    env = FollowEnvironment(job.arena, r, np.random.default_rng([job.seed, 1]), job.tasks(),
                            noise=job.noise)
    config = AdaptationConfig(n_tests=job.n_tests, test_steps=job.test_steps,
                              reevaluate=job.reevaluate, n_nodes=job.n_nodes,
                              n_edits=job.n_edits)
    avoid_only = np.where(codes == PROCESSES.index("incremental"), job.n_tests // 2, 0)
    res = adapt(env, net, codes, bias, config, edit_rng, avoid_only=avoid_only,
                follow_weight=job.weights())
    remeasured, following = _remeasure(job, res.champion, job.arena, 2)
    general, general_following = _remeasure(job, res.champion, job.generalisation_arena, 3)
    robots = [robot_record(job, res, i, variant=job.variants[i],
                           remeasured=float(remeasured[i]),
                           remeasured_following=float(following[i]),
                           generalisation=float(general[i]),
                           generalisation_following=float(general_following[i]))
              for i in range(r)]
    return {"seed": job.seed, "robots": robots, "champions": res.champion.to_arrays()}


#: The published sequence of following variants (the thesis' chapter 4.3), in order:
#: name -> (task, weight of F2). The first batches weighted both terms 0.5 and used a
#: distance < 100 cm with no minimum; then 1/3 + 2/3; one prey; two preys; a minimum
#: distance (two preys); back to one prey; a "less static" prey (minimum wheel speed 5 cm/s,
#: as the public code); a 0.8 m RAB range (no better; set back to 1 m).
VARIANTS: dict[str, tuple[FollowTask, float]] = {
    "equal_weights": (FollowTask(n_preys=1, prey_min_speed=0.0, min_distance=0.0), 0.5),
    "one_prey": (FollowTask(n_preys=1, prey_min_speed=0.0, min_distance=0.0), 2 / 3),
    "two_preys": (FollowTask(n_preys=2, prey_min_speed=0.0, min_distance=0.0), 2 / 3),
    "two_preys_min_distance": (FollowTask(n_preys=2, prey_min_speed=0.0), 2 / 3),
    "one_prey_min_distance": (FollowTask(n_preys=1, prey_min_speed=0.0), 2 / 3),
    "less_static": (FollowTask(n_preys=1, prey_min_speed=0.05), 2 / 3),
    "rab_0_8": (FollowTask(n_preys=1, prey_min_speed=0.05, rab_range=0.8), 2 / 3),
}
