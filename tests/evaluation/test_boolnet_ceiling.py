import numpy as np

from pipeline.evaluation.boolnet_ceiling import ceiling, reactive_wheels
from pipeline.evaluation.boolnet_runs import BoolnetJob


def test_reactive_wheels_turn_away_from_the_side_that_sees():
    bits = np.zeros((4, 24), np.uint8)
    bits[1, 2] = 1  # left front
    bits[2, 22] = 1  # right front
    bits[3, [1, 23]] = 1  # both: the left side first
    bits[0, 12] = 1  # behind, outside the span: straight on
    np.testing.assert_array_equal(reactive_wheels(bits, 4), [[1, 1], [1, 0], [0, 1], [1, 0]])


def test_reactive_avoider_scores_high_on_fresh_tests_and_late_sensing_does_not():
    job = BoolnetJob(seed=0, processes=("input_remap",), biases=(0.79,), n_nodes=100,
                     noise=0.01, arena="arena_braccini", block=1, speed=0.05, saturate=0.9,
                     unscored_steps=0, rerun_winner=True, test_steps=1200)
    out = ceiling(job, spans=(2, 4), n_robots=3, n_tests=1)
    assert out["best_span"] == 4 and out["median_mean"] > 0.8
    assert out["spans"]["2"]["median_mean"] < 0.3  # the two nearest sensors alone: it bumps
    assert out["best_test"] >= out["median_mean"]
