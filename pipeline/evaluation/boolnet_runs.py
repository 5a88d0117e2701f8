"""Boolean-network adaptation runs on the simulator: one job = one batch of robots.

A job lists its robots' (process, bias), the champion re-evaluation probability and a seed;
all of them adapt together in one batched simulation (each robot alone in its own copy of
the arena). Then every champion is measured again on fresh tests (new start poses, its own
state carried on) in the training arena and in the generalisation arena. A job is a pure
function of its fields, so the local and Dask executors return identical results.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.models.boolnet import PROCESSES, AdaptationConfig, adapt, random_networks
from pipeline.models.boolnet.adaptation import run_test
from pipeline.sim.proximity_coupling import BLOCK, SPEED, ProximityEnvironment

#: Process labels that run another process' edits: the incremental runs from 9 nodes.
EDITS_OF = {"incremental_from_9": "incremental"}


@dataclass(frozen=True)
class BoolnetJob:
    seed: int
    processes: tuple[str, ...]  # one per robot
    biases: tuple[float, ...]
    reevaluate: float = 0.0
    n_nodes: int = 25
    n_tests: int = 30
    test_steps: int = 1200
    noise: float = 0.03
    arena: str = "arena_thesis"
    generalisation_arena: str = "arena_thesis_clutter"
    remeasure_tests: int = 2
    n_edits: int = 1
    behaviour: bool = False  # also one traced fresh test per champion (boolnet_behaviour)
    # The coupling: sensors per input block, wheel speed (m/s), p_max saturation; the
    # thesis' 4, 0.15, none by default (Braccini et al.: 1, 0.05, 0.9).
    block: int = BLOCK
    speed: float = SPEED
    saturate: float = 1.0
    unscored_steps: int = 1  # the thesis' code scores 1199 of 1200 steps, Braccini's all
    rerun_winner: bool = False  # Braccini et al.'s rule: a new champion runs once more
    collision: str = "stop"  # or "slide" (along the obstacle, as ARGoS' dynamics2d lets it)
    friction: float = 0.0  # "slide": Coulomb coefficient at a wall (ARGoS: 0.7 × 0.1)
    combine: str = "replace"  # re-evaluation: replace the champion's record or average it
    fitness_lag: bool = False  # Braccini et al.'s code: readings scored with the last wheels
    zero_state: bool = False  # Braccini et al.'s code: every node starts at 0
    confirm: int = 1  # tests over which a challenger's mean must beat the record
    restart_after: int = 0  # a random challenger after this many tests without a win
    # Unscored steps of the re-measuring tests (None: ``unscored_steps``); a recovery period
    # belongs to adaptation, not to the measurement.
    remeasure_unscored: int | None = None
    # The elitist archive (pipeline/models/boolnet/adaptation.py): "off", "mean" (by the mean
    # of a champion's evaluations) or "remeasure" (judged every ``archive_every`` tests on
    # ``archive_tests`` fresh tests, like the re-measurement but on their own streams), and
    # the fall-back margin (< 0: never).
    archive: str = "off"
    # Also re-measure every champion from random start poses (``random_starts``), not only
    # from the arena's own start (arena_braccini: one fixed pose): how much it is tuned to it.
    remeasure_random: bool = False
    archive_min_evals: int = 8
    archive_every: int = 50
    archive_tests: int = 2
    archive_min_judged: int = 1
    fallback: float = -1.0
    # The final race (R robot-tests among the archive's top k, ``race_top``), the reset
    # (a new random network after ``reset_after`` tests without a win while the record is
    # below ``reset_below``) and ``within_budget``: the search shortened so that its tests,
    # the judge's and the race's together are at most ``n_tests`` (``search_tests``).
    race_tests: int = 0
    race_top: int = 5
    race_trial: int = 0  # tests per race trial, each from the start with the stored state (0: one)
    reset_after: int = 0
    reset_below: float = 1.0
    within_budget: bool = False

    @property
    def n_inputs(self) -> int:
        return 24 // self.block

    def environment(self, scenario: str, stream: int | list[int]) -> ProximityEnvironment:
        """The job's robots in ``scenario``, seeded by (seed, *stream), with its coupling."""
        streams = [stream] if isinstance(stream, int) else list(stream)
        return ProximityEnvironment(scenario, len(self.processes),
                                    np.random.default_rng([self.seed, *streams]),
                                    noise=self.noise, speed=self.speed, block=self.block,
                                    saturate=self.saturate, collision=self.collision,
                                    friction=self.friction)


def _remeasure(job: BoolnetJob, champion, scenario: str, stream: int | list[int],
               n_tests: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Mean fitness of fresh tests of the champions (copies) from new start poses (the
    scenario's: arena_braccini has one fixed start), their state carried on, and its spread
    from test to test (standard deviation; NaN under two tests): whether a champion's score
    is noisy or stays in one regime. ``n_tests``: ``job.remeasure_tests`` unless given."""
    n_tests = job.remeasure_tests if n_tests is None else n_tests
    nan = np.full(champion.n_robots, np.nan)
    if n_tests < 1:
        return nan, nan
    net = champion.copy()
    env = job.environment(scenario, stream)
    unscored = job.unscored_steps if job.remeasure_unscored is None else job.remeasure_unscored
    scores = np.array([run_test(env, net, job.test_steps, unscored, lag=job.fitness_lag)
                       for _ in range(n_tests)])
    return scores.mean(axis=0), (scores.std(axis=0) if len(scores) > 1 else nan)


def random_starts(scenario: str, clearance: float = 0.05):
    """``scenario`` with its start poses dropped: random collision-free poses anywhere inside
    its outer wall (``clearance`` from everything), random headings."""
    import dataclasses

    from pipeline.sim.scenario import StartSpec, load_scenario

    world = load_scenario(scenario)
    return dataclasses.replace(world, start=StartSpec(np.array([world.scene.bounds]),
                                                      clearance, "random"))


def archive_judge(job: BoolnetJob):
    """The archive's judge: ``archive_tests`` fresh tests of copies of the champions after
    test t, measured as the re-measurement is (its arena, start and scoring) on streams of
    their own ([5, t]: never the re-measurement's)."""

    def judge(champion, t: int) -> np.ndarray:
        return _remeasure(job, champion, job.arena, [5, t], job.archive_tests)[0]

    return judge


def search_tests(job: BoolnetJob) -> int:
    """Tests of the search itself: ``n_tests``, or with ``within_budget`` the most that
    leave room for the judge's (``archive_tests`` after every ``archive_every`` tests and
    after the last) and the race's tests within ``n_tests`` robot-tests in all."""
    if not job.within_budget:
        return job.n_tests
    for n in range(job.n_tests, 0, -1):
        judged = (job.archive_tests * -(-n // job.archive_every)
                  if job.archive == "remeasure" else 0)
        if n + judged + job.race_tests <= job.n_tests:
            return n
    raise ValueError(f"no search fits the budget of {job.n_tests} tests")


def race_judge(job: BoolnetJob):
    """The final race: ``race_tests // race_top`` fresh tests of copies of entry j, measured
    as the re-measurement is, on streams of their own ([7, j, trial]): one run of them, or
    (``race_trial`` = m) runs of m tests, each from the arena's start and the entry's stored
    state (the re-measurement's situation, sampled again), their mean."""
    each = job.race_tests // job.race_top
    trial = job.race_trial or each

    def race(entries, j: int) -> np.ndarray:
        means = [_remeasure(job, entries, job.arena, [7, j, k], trial)[0]
                 for k in range(each // trial)]
        return np.mean(means, axis=0)

    return race


def _or_none(value: float) -> float | None:
    """JSON has no NaN: a value that was not measured is null."""
    return None if np.isnan(value) else float(value)


def node_slots(job, codes: np.ndarray) -> int:
    """Node slots per network: incremental runs add at most one node per test. Only a batch
    with incremental runs gets the spare slots: every update costs all slots (a 100-node
    network with 1,200 spare slots updates 13 times slower)."""
    spare = job.n_tests if np.any(codes == PROCESSES.index("incremental")) else 0
    return job.n_nodes + spare


def robot_record(job: BoolnetJob, res, i: int, **measured: float | str | None) -> dict:
    """Robot i's record: its cell, test and champion histories, and the ``measured`` values."""
    return {"process": job.processes[i], "bias": float(job.biases[i]),
            "reevaluate": job.reevaluate, "fitness": res.fitness[i].tolist(),
            "champion_fitness": res.champion_fitness[i].tolist(),
            "n_reevaluated": int(res.reevaluated[i].sum()),
            "n_accepted": int(res.accepted[i].sum()), "n_nodes": res.n_nodes[i].tolist(),
            **measured}


def initial_networks(job: BoolnetJob, codes: np.ndarray, rng: np.random.Generator):
    """The job's random networks; with ``zero_state`` every node starts at 0 (the states are
    drawn all the same, so the networks and every later draw are those of a random start)."""
    net = random_networks(rng, len(job.processes), job.n_nodes,
                          np.asarray(job.biases, np.float64), n_in=job.n_inputs,
                          capacity=node_slots(job, codes))
    if job.zero_state:
        net.state[:] = 0
    return net


def run_job(job: BoolnetJob) -> dict:
    """Adapt every robot of the job; per robot: test fitness history, champion record, the
    re-measured champion fitness in both arenas, the champion's node count history."""
    r = len(job.processes)
    codes = np.array([PROCESSES.index(EDITS_OF.get(p, p)) for p in job.processes], np.int64)
    bias = np.asarray(job.biases, np.float64)
    edit_rng = np.random.default_rng([job.seed, 0])
    net = initial_networks(job, codes, edit_rng)
    env = job.environment(job.arena, 1)
    config = AdaptationConfig(archive=job.archive, archive_min_evals=job.archive_min_evals,
                              archive_every=job.archive_every,
                              archive_tests=job.archive_tests, fallback=job.fallback,
                              archive_min_judged=job.archive_min_judged,
                              race_tests=job.race_tests, race_top=job.race_top,
                              reset_after=job.reset_after, reset_below=job.reset_below,
                              n_tests=search_tests(job), test_steps=job.test_steps,
                              reevaluate=job.reevaluate, n_edits=job.n_edits,
                              n_nodes=job.n_nodes, unscored_steps=job.unscored_steps,
                              rerun_winner=job.rerun_winner, combine=job.combine,
                              fitness_lag=job.fitness_lag, confirm=job.confirm,
                              restart_after=job.restart_after)
    res = adapt(env, net, codes, bias, config, edit_rng,
                judge=archive_judge(job) if job.archive == "remeasure" else None,
                race=race_judge(job) if job.race_tests > 0 else None)
    results = []
    remeasured, spread = _remeasure(job, res.champion, job.arena, 2)
    archived = {}
    if job.remeasure_random:
        archived["remeasured_random"] = _remeasure(job, res.champion,
                                                   random_starts(job.arena), 6)[0]
    if res.last_champion is not None:  # the archive's: the last champion on the same tests
        last, _ = _remeasure(job, res.last_champion, job.arena, 2)
        archived |= {"remeasured_last": last, "recorded_reported": res.reported_record,
                     "archive_score": res.archive_score, "n_fallbacks": res.n_fallbacks}
    if res.race_tests is not None:
        archived |= {"race_score": res.race_score, "race_tests": res.race_tests,
                     "n_raced": res.n_raced}
    if res.n_resets is not None:
        archived["n_resets"] = res.n_resets
    general, _ = _remeasure(job, res.champion, job.generalisation_arena, 3)
    traced = None
    if job.behaviour:
        from pipeline.evaluation.boolnet_behaviour import behaviour

        env = job.environment(job.arena, 4)
        traced = behaviour(env, res.champion.copy(), job.test_steps)
    for i in range(r):
        results.append(robot_record(job, res, i, remeasured=float(remeasured[i]),
                                    generalisation=float(general[i]),
                                    remeasured_spread=_or_none(spread[i]),
                                    **{k: _or_none(float(v[i])) for k, v in archived.items()}))
        if archived:
            results[-1]["judged_tests"] = res.judged_tests // r
            # the run's robot-tests in all: its search, the judge's and the race's
            results[-1]["robot_tests"] = (res.fitness.shape[1] + res.judged_tests // r
                                          + int(0 if res.race_tests is None
                                                else res.race_tests[i]))
        if traced is not None:
            results[-1]["behaviour"] = {k: (str(v[i]) if k == "kind" else float(v[i]))
                                        for k, v in traced.items()}
    return {"seed": job.seed, "robots": results,
            "champions": res.champion.to_arrays()}


def trace_champions(champions: list[dict[str, np.ndarray]], picks: list[tuple[int, int]],
                    job: BoolnetJob, seed: int) -> dict:
    """Re-run chosen champions (``picks`` = (job index, row) into ``champions``) for one test
    from fresh start poses, recording what a viewer shows: poses (T, P, 3), raw IR readings
    (T, P, 24), network states (T, P, M), wheels (T, P, 2) and step fitness (T, P)."""
    from pipeline.models.boolnet.adaptation import step_fitness
    from pipeline.models.boolnet.network import Networks, step

    capacity = max(c["state"].shape[1] for c in champions)

    def row(name: str, j: int, i: int) -> np.ndarray:
        value = champions[j][name][i]
        if name in ("state", "inputs", "tables") and value.shape[0] < capacity:
            pad = [(0, capacity - value.shape[0])] + [(0, 0)] * (value.ndim - 1)
            value = np.pad(value, pad)
        return value

    names = ("state", "inputs", "tables", "hidden", "input_nodes", "output_nodes", "n_nodes")
    net = Networks(**{n: np.stack([row(n, j, i) for j, i in picks]) for n in names})
    env = ProximityEnvironment(job.arena, len(picks), np.random.default_rng([seed, 9]),
                               noise=job.noise, speed=job.speed, block=job.block,
                               saturate=job.saturate, collision=job.collision,
                               friction=job.friction)
    t_max = job.test_steps
    poses = np.empty((t_max, len(picks), 3))
    readings = np.empty((t_max, len(picks), 24))  # the raw ring, whatever the coupling
    states = np.empty((t_max, len(picks), capacity), np.uint8)
    wheels = np.empty((t_max, len(picks), 2), np.uint8)
    fit = np.empty((t_max, len(picks)))
    for k in range(t_max):
        poses[k] = env.sim.poses
        bits, pmax = env.sense()
        readings[k] = env.last_readings
        wheels[k] = step(net, bits)
        states[k] = net.state
        fit[k] = step_fitness(pmax, wheels[k])
        env.act(wheels[k])
    return {"t": np.arange(t_max) * env.sim.dt, "poses": poses, "readings": readings,
            "states": states, "wheels": wheels, "step_fitness": fit,
            "n_nodes": net.n_nodes.copy()}
