import numpy as np
import pytest

from pipeline.models.boolnet import random_networks, step
from pipeline.models.boolnet.network import Networks


def _table(fn) -> list[int]:
    """Truth table of fn(g0, g1, g2) at index g0 | g1<<1 | g2<<2."""
    return [fn(i & 1, (i >> 1) & 1, (i >> 2) & 1) for i in range(8)]


def _four_node_net(state) -> Networks:
    # node 0 = AND of (1, 2, 3); node 1 = OR of (0, 2, 3); node 2 = XOR of (0, 1, 3);
    # node 3 = NOT of its first input, node 0.
    inputs = np.array([[[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]])
    tables = np.array([[_table(lambda a, b, c: a & b & c), _table(lambda a, b, c: a | b | c),
                        _table(lambda a, b, c: a ^ b ^ c), _table(lambda a, b, c: 1 - a)]],
                      np.uint8)
    return Networks(state=np.array([state], np.uint8), inputs=inputs, tables=tables,
                    hidden=np.zeros((1, 1, 8), np.uint8), input_nodes=np.array([[0]]),
                    output_nodes=np.array([[3]]), n_nodes=np.array([4]))


def test_known_tables_reproduce_a_hand_computed_trajectory():
    net = _four_node_net([1, 0, 0, 0])
    # By hand: (1,0,0,0) -> AND(0,0,0)=0, OR(1,0,0)=1, XOR(1,0,0)=1, NOT 1=0 -> (0,1,1,0)
    # -> AND(1,1,0)=0, OR(0,1,0)=1, XOR(0,1,0)=1, NOT 0=1 -> (0,1,1,1)
    # -> AND(1,1,1)=1, OR(0,1,1)=1, XOR(0,1,1)=0, NOT 0=1 -> (1,1,0,1)
    expected = [[0, 1, 1, 0], [0, 1, 1, 1], [1, 1, 0, 1]]
    for row in expected:
        out = step(net)
        assert net.state.tolist() == [row]
        assert out.tolist() == [[row[3]]]


def test_inputs_overwrite_their_nodes_before_the_update():
    net = _four_node_net([0, 0, 0, 0])
    # Node 0 forced to 1 first: OR(1,0,0)=1, XOR(1,0,0)=1, NOT 1=0, AND(0,0,0)=0.
    out = step(net, np.array([[1]], np.uint8))
    assert net.state.tolist() == [[0, 1, 1, 0]] and out.tolist() == [[0]]


def test_batch_update_equals_a_per_node_reference_loop():
    rng = np.random.default_rng(3)
    net = random_networks(rng, 7, 25, 0.5, capacity=30)
    for _ in range(20):
        before = net.state.copy()
        bits = rng.integers(0, 2, (7, 6), dtype=np.uint8)
        step(net, bits)
        for r in range(7):
            s = before[r].copy()
            s[net.input_nodes[r]] = bits[r]
            for n in range(25):
                g = s[net.inputs[r, n]]
                assert net.state[r, n] == net.tables[r, n, g[0] | g[1] << 1 | g[2] << 2]
            assert not net.state[r, 25:].any()  # unused capacity stays 0
        assert net.state.dtype == np.uint8


def test_random_networks_follow_the_published_details():
    rng = np.random.default_rng(0)
    net = random_networks(rng, 200, 25, 0.79)
    nodes = np.arange(25)[None, :, None]
    assert not (net.inputs == nodes).any(), "no self-loops"
    assert all(len(set(row)) == 3 for row in net.inputs.reshape(-1, 3).tolist())
    rows = np.arange(200)[:, None]
    out_tables = net.tables[rows, net.output_nodes]
    assert (out_tables.sum(axis=2) == 4).all(), "output slots: exactly 4 of 8 bits true"
    coupled = np.concatenate([net.input_nodes, net.output_nodes], axis=1)
    assert all(len(set(row)) == 8 for row in coupled.tolist())
    others = np.ones((200, 25), bool)
    others[rows, net.output_nodes] = False
    bias = net.tables[others].mean()
    assert abs(bias - 0.79) < 0.01  # 200 × 23 × 8 = 36,800 bits


def test_bad_sizes_are_rejected():
    with pytest.raises(ValueError, match="n_nodes"):
        random_networks(np.random.default_rng(0), 2, 7, 0.5)
