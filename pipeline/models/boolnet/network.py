"""A batch of R random Boolean networks, one per robot, updated synchronously in one gather.

Layout (R robots, capacity M ≥ every robot's node count, K inputs per node):

* ``state`` uint8 (R, M): node values 0/1;
* ``inputs`` int64 (R, M, K): the source node of each node's k-th input;
* ``tables`` uint8 (R, M, 2**K): truth tables; entry ``g0 | g1<<1 | g2<<2`` is the next value
  for input values g (bit k = input k);
* ``input_nodes`` (R, n_in) and ``output_nodes`` (R, n_out): which nodes the sensors overwrite
  and which drive the wheels;
* ``hidden`` uint8 (R, n_out, 2**K): the own functions of the nodes that are outputs now.

Output functions belong to the output *slot*, not to the node (the published code "overrides"
an output node's function with a bias-0.5 one that moves with the slot). Keeping the slot's
function in ``tables`` at the output node and the node's own function aside in ``hidden`` keeps
the update one gather plus one lookup; output rewiring swaps them back (see edits.py).

Nodes at index ≥ ``n_nodes[r]`` are unused capacity (for node addition): their tables are
zero and nothing reads them, so they stay 0.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

K_DEFAULT = 3


@dataclass
class Networks:
    state: np.ndarray
    inputs: np.ndarray
    tables: np.ndarray
    hidden: np.ndarray
    input_nodes: np.ndarray
    output_nodes: np.ndarray
    n_nodes: np.ndarray

    @property
    def n_robots(self) -> int:
        return self.state.shape[0]

    @property
    def capacity(self) -> int:
        return self.state.shape[1]

    @property
    def k(self) -> int:
        return self.inputs.shape[2]

    def copy(self) -> Networks:
        return Networks(**{f.name: getattr(self, f.name).copy() for f in fields(self)})

    def assign(self, rows: np.ndarray, source: Networks) -> None:
        """Rows ``rows`` become copies of the same rows of ``source`` (state included)."""
        for f in fields(self):
            getattr(self, f.name)[rows] = getattr(source, f.name)[rows]

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Plain arrays for an NPZ file (models are never pickled)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def biased_tables(rng: np.random.Generator, shape: tuple[int, ...], bias: float) -> np.ndarray:
    """Truth tables whose bits are independently 1 with probability ``bias``."""
    return (rng.random(shape) < bias).astype(np.uint8)


def half_true_tables(rng: np.random.Generator, n: int, width: int) -> np.ndarray:
    """n tables of ``width`` bits with exactly width/2 ones (the published output functions)."""
    keys = rng.random((n, width))
    ranks = np.argsort(np.argsort(keys, axis=1), axis=1)
    return (ranks < width // 2).astype(np.uint8)


def _distinct_others(rng: np.random.Generator, r: int, n: int, k: int) -> np.ndarray:
    """(r, n, k) sources: for each node, k distinct other nodes (no self-loop), uniformly."""
    keys = rng.random((r, n, n))
    keys[:, np.arange(n), np.arange(n)] = np.inf  # a node never reads itself
    return np.argsort(keys, axis=2)[:, :, :k].astype(np.int64)


def random_networks(rng: np.random.Generator, n_robots: int, n_nodes: int, bias: float | np.ndarray,
                    n_in: int = 6, n_out: int = 2, k: int = K_DEFAULT,
                    capacity: int | None = None) -> Networks:
    """R networks of ``n_nodes`` nodes: k distinct non-self inputs per node, tables of bias
    ``bias`` (a scalar or one per robot), output-slot tables with exactly half their bits
    true, random initial states, and n_in input / n_out output nodes, all distinct."""
    if n_nodes < n_in + n_out or n_nodes <= k:
        raise ValueError(f"need n_nodes > k and ≥ n_in + n_out, got n_nodes={n_nodes}, "
                         f"k={k}, n_in={n_in}, n_out={n_out}")
    m = capacity or n_nodes
    if m < n_nodes:
        raise ValueError(f"capacity {m} < n_nodes {n_nodes}")
    width = 2 ** k
    bias = np.broadcast_to(np.asarray(bias, dtype=np.float64), (n_robots,))
    state = np.zeros((n_robots, m), np.uint8)
    inputs = np.zeros((n_robots, m, k), np.int64)
    tables = np.zeros((n_robots, m, width), np.uint8)
    state[:, :n_nodes] = rng.integers(0, 2, (n_robots, n_nodes), dtype=np.uint8)
    inputs[:, :n_nodes] = _distinct_others(rng, n_robots, n_nodes, k)
    tables[:, :n_nodes] = (rng.random((n_robots, n_nodes, width))
                           < bias[:, None, None]).astype(np.uint8)
    order = np.argsort(rng.random((n_robots, n_nodes)), axis=1)
    input_nodes, output_nodes = order[:, :n_in], order[:, n_in:n_in + n_out]
    rows = np.arange(n_robots)[:, None]
    hidden = tables[rows, output_nodes].copy()
    tables[rows, output_nodes] = half_true_tables(rng, n_robots * n_out, width).reshape(
        n_robots, n_out, width)
    return Networks(state, inputs, tables, hidden, input_nodes.astype(np.int64),
                    output_nodes.astype(np.int64), np.full(n_robots, n_nodes, np.int64))


def step(net: Networks, sensor_bits: np.ndarray | None = None) -> np.ndarray:
    """Overwrite the input nodes with ``sensor_bits`` (R, n_in) when given, then update every
    node of every robot synchronously; returns the output nodes' new values (R, n_out).

    One gather of all input values, one index per node, one truth-table lookup: no Python
    loop over robots or nodes."""
    r, m, k = net.inputs.shape
    rows = np.arange(r)
    if sensor_bits is not None:
        net.state[rows[:, None], net.input_nodes] = sensor_bits
    # Only the first w slots can be in use (spare slots of incremental runs stay 0): update
    # those, indexing into the full contiguous arrays so that nothing is copied.
    w = int(net.n_nodes.max()) if r else m
    flat = net.state.reshape(-1)
    gathered = flat[net.inputs[:, :w] + (rows * m)[:, None, None]]  # (R, w, K), one gather
    index = gathered[..., 0].copy()
    for j in range(1, k):  # K is 3: a fixed, tiny unrolled loop over input positions
        index |= gathered[..., j] << j
    cell = _cell_base(r, m, 2 ** k)[:, :w] + index
    net.state[:, :w] = net.tables.reshape(-1)[cell]  # one lookup; (R, w) uint8
    return net.state[rows[:, None], net.output_nodes]


_BASES: dict[tuple[int, int, int], np.ndarray] = {}


def _cell_base(r: int, m: int, width: int) -> np.ndarray:
    """Flat offset of each node's table, (R, M): cached, since a sweep reuses one shape."""
    key = (r, m, width)
    if key not in _BASES:
        _BASES.clear()
        _BASES[key] = (np.arange(r * m, dtype=np.intp) * width).reshape(r, m)
    return _BASES[key]
