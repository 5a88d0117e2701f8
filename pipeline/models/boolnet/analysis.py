"""Offline analysis of adapted networks: attractors under fixed inputs and the Derrida value.

Own numpy code (the networks are batched arrays already; cana and boolforge take one network
at a time as Python objects): the attractor reached from the network's current state with
its input nodes clamped to given bits, and the Derrida value — the mean Hamming distance after
one synchronous step between random states that differ in one node (≈ 1 for critical
networks, < 1 ordered, > 1 chaotic; K·2p(1−p) in the annealed approximation).
"""

from __future__ import annotations

import numpy as np

from pipeline.models.boolnet.network import Networks


def next_states(net: Networks, states: np.ndarray) -> np.ndarray:
    """Synchronous update of S states per robot: states (R, S, M) -> (R, S, M)."""
    r, s, m = states.shape
    k = net.k
    g = np.take_along_axis(states, net.inputs.reshape(r, 1, m * k).repeat(s, 1), axis=2)
    g = g.reshape(r, s, m, k)
    index = np.zeros((r, s, m), np.intp)
    for j in range(k):
        index |= g[..., j].astype(np.intp) << j
    tables = np.broadcast_to(net.tables[:, None], (r, s, m, net.tables.shape[2]))
    return np.take_along_axis(tables, index[..., None], axis=3)[..., 0]


def derrida_value(net: Networks, rng: np.random.Generator, n_samples: int = 200) -> np.ndarray:
    """(R,) mean Hamming distance after one step between random state pairs one flip apart
    (the flipped node uniform among each robot's active nodes)."""
    r, m = net.n_robots, net.capacity
    active = np.arange(m)[None, :] < net.n_nodes[:, None]
    a = (rng.integers(0, 2, (r, n_samples, m), dtype=np.uint8) & active[:, None, :])
    b = a.copy()
    flip = np.floor(rng.random((r, n_samples)) * net.n_nodes[:, None]).astype(np.intp)
    np.put_along_axis(b, flip[..., None], 1 - np.take_along_axis(b, flip[..., None], 2), 2)
    return (next_states(net, a) != next_states(net, b)).sum(axis=2).mean(axis=1)


def attractor(net: Networks, input_bits: np.ndarray, max_steps: int = 2000) -> dict:
    """From each robot's current state, with the input nodes clamped to ``input_bits``
    (R, n_in) before every update: transient length, cycle length (0 = none found within
    ``max_steps``) and the share of steps both output nodes are 1 on the cycle."""
    work = net.copy()
    r = work.n_robots
    rows = np.arange(r)[:, None]
    history = np.empty((max_steps + 1, r, work.capacity), np.uint8)
    work.state[rows, work.input_nodes] = input_bits
    history[0] = work.state
    for t in range(1, max_steps + 1):
        nxt = next_states(work, work.state[:, None, :])[:, 0]
        nxt[rows, work.input_nodes] = input_bits
        work.state = nxt
        history[t] = nxt
    packed = np.packbits(history, axis=2)
    transient = np.zeros(r, np.int64)
    cycle = np.zeros(r, np.int64)
    both_on = np.full(r, np.nan)
    for i in range(r):  # one dict per robot: first repeat of a packed state
        seen: dict[bytes, int] = {}
        for t in range(max_steps + 1):
            key = packed[t, i].tobytes()
            if key in seen:
                transient[i], cycle[i] = seen[key], t - seen[key]
                on = history[seen[key]:t, i][:, work.output_nodes[i]]
                both_on[i] = float(on.all(axis=1).mean())
                break
            seen[key] = t
    return {"transient": transient, "cycle": cycle, "both_wheels_on": both_on}
