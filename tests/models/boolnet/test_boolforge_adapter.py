"""Round trip through boolforge (pinned 1.0.2): the same dynamics, the same Derrida value, the
same attractors as our own batched analysis."""

import numpy as np
import pytest

from pipeline.models.boolnet import random_networks
from pipeline.models.boolnet.analysis import attractor, derrida_value, next_states
from pipeline.models.boolnet.boolforge_adapter import (
    clamped_attractors,
    exact_derrida,
    to_boolforge,
)
from pipeline.models.boolnet.network import Networks


def _one(net: Networks, r: int) -> Networks:
    return Networks(**{k: v[r:r + 1] for k, v in net.to_arrays().items()})


def _with_duplicate_inputs(rng: np.random.Generator) -> Networks:
    """Networks where some nodes read one source twice (what an edit can leave behind)."""
    net = random_networks(rng, 4, 14, 0.5, capacity=18)  # spare capacity stays unconverted
    net.inputs[:, 3, 1] = net.inputs[:, 3, 0]
    net.inputs[:, 7, 2] = net.inputs[:, 7, 0]
    net.inputs[:, 9, 1] = net.inputs[:, 9, 2] = net.inputs[:, 9, 0]
    return net


def test_boolforge_updates_like_our_batched_step():
    rng = np.random.default_rng(0)
    net = _with_duplicate_inputs(rng)
    states = rng.integers(0, 2, (4, 40, net.capacity), dtype=np.uint8)
    states[:, :, 14:] = 0
    ours = next_states(net, states)
    for r in range(4):
        bn = to_boolforge(net, r)
        theirs = np.array([bn.update_network_synchronously(s[:14]) for s in states[r]])
        np.testing.assert_array_equal(theirs, ours[r, :, :14])


def test_exact_derrida_value_is_what_our_sampler_estimates():
    rng = np.random.default_rng(1)
    net = _with_duplicate_inputs(rng)
    for r in range(4):
        exact = exact_derrida(net, r)
        sampled = derrida_value(_one(net, r), np.random.default_rng(r), n_samples=40_000)[0]
        # Hamming distances are at most ~K·outdegree; 40,000 pairs give an SE below 0.01.
        assert abs(sampled - exact) < 0.04, (r, sampled, exact)


def test_exact_derrida_value_orders_frozen_and_chaotic_networks():
    rng = np.random.default_rng(2)
    frozen = random_networks(rng, 1, 30, 0.02)
    chaotic = random_networks(rng, 1, 30, 0.5)
    assert exact_derrida(frozen, 0) < 0.5 < 1.0 < exact_derrida(chaotic, 0)


def test_our_clamped_attractor_is_one_of_boolforges_exact_attractors():
    rng = np.random.default_rng(3)
    net = random_networks(rng, 6, 16, np.array([0.1, 0.21, 0.5, 0.79, 0.9, 0.79]))
    bits = rng.integers(0, 2, (6, 6)).astype(np.uint8)
    ours = attractor(net, bits)
    for r in range(6):
        exact = clamped_attractors(net, r, bits[r], n_starts=0, seed=0, exact=True)
        sampled = clamped_attractors(net, r, bits[r], n_starts=300, seed=1)
        assert sampled["n_found"] <= exact["n_found"]
        assert ours["cycle"][r] in exact["cycle_lengths"]
        cycle = _our_cycle(_one(net, r), bits[r], int(ours["transient"][r]),
                           int(ours["cycle"][r]))
        assert any(cycle == set(a) for a in exact["attractors"]), r


def _our_cycle(net: Networks, bits: np.ndarray, transient: int, length: int) -> set:
    state = net.state.copy()
    state[0, net.input_nodes[0]] = bits
    cycle = set()
    for t in range(transient + length):
        if t >= transient:
            cycle.add(tuple(int(x) for x in state[0, :int(net.n_nodes[0])]))
        state = next_states(net, state[:, None, :])[:, 0]
        state[0, net.input_nodes[0]] = bits
    return cycle


def test_bad_input_bits_are_refused():
    net = random_networks(np.random.default_rng(4), 1, 12, 0.5)
    with pytest.raises(ValueError, match="6 input nodes"):
        clamped_attractors(net, 0, np.zeros(5, np.uint8), n_starts=10, seed=0)
