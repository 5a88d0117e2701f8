"""Our batched networks as boolforge networks: the maintained library's analysis beside ours.

The only module that imports boolforge (pinned 1.0.2: its API changes between releases). The
offline analysis (analysis.py) stays our own numpy code, batched over robots; boolforge gives
what a sampled estimate cannot: the exact Derrida value (the mean average sensitivity of the
update functions) and an attractor census under clamped inputs, so the report's numbers are
checked by a second, independent implementation.

Conventions bridged here:

* boolforge reads a truth table with its *first* input as the most significant bit; ours has
  input k at bit k (``g0 | g1<<1 | g2<<2``).
* An edited node may read the same source twice; boolforge would treat the two as separate
  variables and miscount the sensitivity, so each function is rewritten over its distinct sources.
* Only the robot's active nodes (index < ``n_nodes``) are converted.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pipeline.models.boolnet.network import Networks

if TYPE_CHECKING:
    import boolforge


def _function_over_distinct(sources: np.ndarray, table: np.ndarray) -> tuple[list[int], list[int]]:
    """(boolforge inputs, boolforge truth table) of one node reading ``sources`` (K,)."""
    distinct = list(dict.fromkeys(int(s) for s in sources))  # first-seen order
    m = len(distinct)
    position = {s: p for p, s in enumerate(distinct)}
    out = []
    for b in range(2 ** m):
        value = {s: (b >> (m - 1 - p)) & 1 for s, p in position.items()}  # first input = MSB
        ours = sum(value[int(s)] << k for k, s in enumerate(sources))
        out.append(int(table[ours]))
    return distinct, out


def to_boolforge(net: Networks, robot: int) -> boolforge.BooleanNetwork:
    """Robot ``robot``'s network (active nodes only, outputs with their slot's functions) as a
    ``boolforge.BooleanNetwork``; node i keeps index i."""
    import boolforge

    n = int(net.n_nodes[robot])
    sources = net.inputs[robot, :n]
    if sources.min() < 0 or sources.max() >= n:
        raise ValueError(f"robot {robot}: an active node reads a node outside 0..{n - 1}")
    functions, wiring = [], []
    for j in range(n):
        inputs, table = _function_over_distinct(sources[j], net.tables[robot, j])
        wiring.append(inputs)
        functions.append(table)
    return boolforge.BooleanNetwork(functions, wiring)


def exact_derrida(net: Networks, robot: int) -> float:
    """The exact Derrida value: the expected Hamming distance after one synchronous step between
    two states one uniformly chosen flip apart (what ``analysis.derrida_value`` samples)."""
    return float(to_boolforge(net, robot).get_derrida_value(exact=True))


def clamped_attractors(net: Networks, robot: int, input_bits: np.ndarray, n_starts: int,
                       seed: int, exact: bool = False) -> dict:
    """Attractors with the input nodes clamped to ``input_bits`` (n_in,): boolforge's census from
    ``n_starts`` random states (a lower bound on their number), or every state if ``exact``.

    Returns the number found, their cycle lengths (sorted) and each attractor as a set of states
    over the robot's n_nodes (clamped nodes included), for comparison with ``analysis.attractor``.
    """
    bn = to_boolforge(net, robot)
    clamped = [int(i) for i in net.input_nodes[robot]]
    values = [int(v) for v in np.asarray(input_bits).ravel()]
    if len(values) != len(clamped):
        raise ValueError(f"input_bits has {len(values)} values for {len(clamped)} input nodes")
    controlled = bn.get_network_with_node_controls(clamped, values)
    if exact:
        found = controlled.get_attractors_synchronous_exact()
        timeouts = 0
    else:
        found = controlled.get_attractors_synchronous(
            n_simulations=n_starts, use_numba=False, rng=np.random.default_rng(seed))
        timeouts = int(found["NumberOfTimeouts"])
    free = [i for i in range(int(net.n_nodes[robot])) if i not in set(clamped)]
    cycles = [[_full_state(int(code), free, clamped, values, int(net.n_nodes[robot]))
               for code in cycle] for cycle in found["Attractors"]]
    return {"n_found": len(cycles), "cycle_lengths": sorted(len(c) for c in cycles),
            "timeouts": timeouts, "attractors": cycles}


def _full_state(code: int, free: list[int], clamped: list[int], values: list[int],
                n: int) -> tuple[int, ...]:
    """boolforge's decimal state of the controlled network (first remaining node = MSB) as a
    full node vector of the original network."""
    state = [0] * n
    for p, node in enumerate(free):
        state[node] = (code >> (len(free) - 1 - p)) & 1
    for node, v in zip(clamped, values, strict=True):
        state[node] = v
    return tuple(state)
