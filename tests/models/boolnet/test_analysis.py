import numpy as np

from pipeline.models.boolnet import random_networks, step
from pipeline.models.boolnet.analysis import attractor, derrida_value, next_states


def test_next_states_matches_the_batched_step():
    rng = np.random.default_rng(0)
    net = random_networks(rng, 5, 20, 0.5)
    expected = net.copy()
    step(expected)
    got = next_states(net, net.state[:, None, :])[:, 0]
    np.testing.assert_array_equal(got, expected.state)


def test_derrida_value_orders_frozen_critical_and_chaotic_networks():
    rng = np.random.default_rng(1)
    values = {p: derrida_value(random_networks(rng, 40, 100, p), rng).mean()
              for p in (0.1, 0.5)}
    # Annealed approximation K·2p(1−p): 0.54 for p = 0.1, 1.5 for p = 0.5.
    assert abs(values[0.1] - 0.54) < 0.15 and abs(values[0.5] - 1.5) < 0.2


def test_attractor_of_a_frozen_network_is_a_fixed_point():
    rng = np.random.default_rng(2)
    net = random_networks(rng, 3, 12, 0.0)  # every non-output function is constant 0
    net.tables[np.arange(3)[:, None], net.output_nodes] = 0
    out = attractor(net, np.zeros((3, 6), np.uint8), max_steps=10)
    assert (out["cycle"] == 1).all() and (out["transient"] <= 1).all()
    assert (out["both_wheels_on"] == 0).all()
