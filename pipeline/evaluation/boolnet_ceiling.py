"""How high the re-measured fitness can go: a hand-written reactive controller on the same
coupling, arena and fitness as the protocol's networks.

The controller drives straight and, when one of the ``span`` sensors nearest the heading on
one side reads above the threshold (the input bits the networks see), stops the wheel on the
other side (turns away; the left side first). It is scored like a champion being re-measured:
from the scenario's start, ``n_tests`` consecutive tests, every step scored. The best ``span``
gives a yardstick for the goal (a re-measured median of 0.87): what a simple, robust obstacle
avoider scores on fresh tests, against its best single test.
"""

from __future__ import annotations

import numpy as np

from pipeline.models.boolnet.adaptation import step_fitness


def reactive_wheels(bits: np.ndarray, span: int) -> np.ndarray:
    """Wheels (R, 2) 0/1 from the 24 sensor bits (R, 24), sensor 0 just left of the heading
    and counting anticlockwise: an obstacle seen on the left stops the right wheel, else one
    on the right stops the left wheel, else both run."""
    left = bits[:, :span].any(axis=1)
    right = bits[:, bits.shape[1] - span:].any(axis=1)
    wheels = np.ones((bits.shape[0], 2), np.uint8)
    wheels[left, 1] = 0
    wheels[~left & right, 0] = 0
    return wheels


def reactive_scores(env, span: int, n_tests: int, test_steps: int,
                    unscored: int = 0) -> np.ndarray:
    """Fitness (n_tests, R) of the reactive controller over consecutive tests in ``env`` (a
    :class:`~pipeline.sim.proximity_coupling.ProximityEnvironment` with one input per
    sensor)."""
    scores = np.zeros((n_tests, env.sim.n_robots))
    for t in range(n_tests):
        for k in range(test_steps):
            bits, pmax = env.sense()
            if bits.shape[1] != 24:
                raise ValueError("the reactive controller reads every sensor (block = 1)")
            wheels = reactive_wheels(bits, span)
            if k >= unscored:
                scores[t] += step_fitness(pmax, wheels)
            env.act(wheels)
        scores[t] /= max(1, test_steps - unscored)
    return scores


def ceiling(job, spans: tuple[int, ...] = (3, 4, 5, 6), n_robots: int = 10,
            n_tests: int = 3, seed: int = 0) -> dict:
    """Per span: the median over robots of the mean of their fresh tests, and the best single
    test; ``best`` is the span with the highest median mean. ``job``: a BoolnetJob (its
    coupling, arena, test length and unscored steps of the re-measurement)."""
    import dataclasses

    small = dataclasses.replace(job, processes=("reactive",) * n_robots,
                                biases=(0.0,) * n_robots, seed=seed)
    unscored = job.unscored_steps if job.remeasure_unscored is None else job.remeasure_unscored
    rows = {}
    for span in spans:
        s = reactive_scores(small.environment(job.arena, 5), span, n_tests, job.test_steps,
                            unscored)
        rows[str(span)] = {"median_mean": float(np.median(s.mean(axis=0))),
                           "best_test": float(s.max())}
    best = max(rows, key=lambda k: rows[k]["median_mean"])
    return {"spans": rows, "best_span": int(best), **rows[best],
            "n_robots": n_robots, "n_tests": n_tests}
