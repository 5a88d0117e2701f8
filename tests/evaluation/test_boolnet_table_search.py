import numpy as np

from pipeline.evaluation.boolnet_ceiling import reactive_wheels
from pipeline.evaluation.boolnet_runs import BoolnetJob
from pipeline.evaluation.boolnet_table_search import (
    pattern_index,
    reactive_table,
    run_tables,
    search,
    table_step,
)


def _job(**kw) -> BoolnetJob:
    base = dict(seed=0, processes=("x",), biases=(0.0,), n_nodes=100, noise=0.01,
                arena="arena_braccini", block=4, speed=0.05, saturate=0.9, unscored_steps=0,
                test_steps=150, collision="slide", remeasure_unscored=0)
    return BoolnetJob(**{**base, **kw})


def test_reactive_table_is_the_reactive_avoider_on_blocks_of_four():
    rng = np.random.default_rng(1)
    sensors = rng.integers(0, 2, size=(300, 24)).astype(np.uint8)
    blocks = sensors.reshape(300, 6, 4).max(axis=2)
    table = np.repeat(reactive_table()[None], 300, axis=0)
    wheels, state, entry = table_step(table, np.zeros(300, np.int64), blocks)
    np.testing.assert_array_equal(wheels, reactive_wheels(sensors, 4))
    assert not state.any() and (entry == pattern_index(blocks)).all()


def test_memory_bit_switches_the_table_row():
    table = np.zeros((1, 2, 64), np.int64)
    table[0, 0, :] = 3 + 4  # state 0: both wheels, go to state 1
    table[0, 1, :] = 0  # state 1: stop, back to state 0
    bits = np.zeros((1, 6), np.uint8)
    s = np.zeros(1, np.int64)
    seen = []
    for _ in range(4):
        w, s, _ = table_step(table, s, bits)
        seen.append(tuple(w[0]))
    assert seen == [(1, 1), (0, 0), (1, 1), (0, 0)]


def test_visits_count_every_step_and_a_stopped_robot_scores_zero():
    job = _job(processes=("x",) * 2, biases=(0.0, 0.0))
    tables = np.stack([reactive_table()[None][0], np.zeros((1, 64), np.int64)])
    scores, visits = run_tables(job.environment(job.arena, 5), tables, 2, 50)
    assert visits.sum(axis=1).tolist() == [100, 100]
    assert scores[:, 1].tolist() == [0.0, 0.0] and (scores[:, 0] > 0.5).all()


def test_search_improves_a_random_table_and_remeasures_on_fresh_tests():
    out = search(_job(), lines=(("random", 1, "random"), ("memory", 2, "random")),
                 robots_per_line=20, parent_copies=3, generations=6, remeasure_robots=3,
                 n_tests=1, seed=3)
    line = out["lines"]["random"]
    assert len(line["table"]) == 64 and len(out["lines"]["memory"]["table"]) == 128
    assert out["robot_tests"] == 6 * 40
    for v in out["lines"].values():
        assert 0 <= v["median_mean"] <= v["best_test"] <= 1
        assert 0 <= v["generalisation_median"] <= 1
    # from a random table to a driver (a random table rarely drives straight most of a test)
    start = np.random.default_rng([3, 10]).integers(0, 4, size=(1, 64))
    job = _job(processes=("x",) * 3, biases=(0.0,) * 3, seed=99)
    base, _ = run_tables(job.environment(job.arena, 5), np.repeat(start[None], 3, 0), 1, 150)
    assert line["median_mean"] > float(np.median(base)) + 0.1
    again = search(_job(), lines=(("random", 1, "random"), ("memory", 2, "random")),
                   robots_per_line=20, parent_copies=3, generations=6, remeasure_robots=3,
                   n_tests=1, seed=3)
    assert again["lines"] == out["lines"]  # deterministic under its seed
