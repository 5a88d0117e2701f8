"""Benchmark: the batched Boolean-network update (one gather + one table lookup for the whole
batch) against the same update done robot by robot in a Python loop, measured in the same run;
and the closed loop (foot-bot simulation + network + fitness) in robot-steps/s, batched
against a per-robot network loop, with the full sweep's time estimated from it."""

from __future__ import annotations

import time

import numpy as np

from pipeline.models.boolnet import AdaptationConfig, random_networks, step
from pipeline.models.boolnet.adaptation import run_test
from pipeline.models.boolnet.network import Networks

N_ROBOTS = 1500  # the full N = 25 sweep: 50 runs × 5 biases × 6 processes
N_NODES = 25
FULL_SWEEP_ROBOT_STEPS = 1500 * 30 * 1200 * 2  # two re-evaluation settings


def _per_robot_step(net: Networks, bits: np.ndarray) -> np.ndarray:
    """The reference: the same synchronous update, one robot at a time."""
    out = np.empty((net.n_robots, net.output_nodes.shape[1]), np.uint8)
    for r in range(net.n_robots):
        s = net.state[r]
        s[net.input_nodes[r]] = bits[r]
        g = s[net.inputs[r]]
        index = g[:, 0] | (g[:, 1] << 1) | (g[:, 2] << 2)
        net.state[r] = net.tables[r, np.arange(net.capacity), index]
        out[r] = net.state[r, net.output_nodes[r]]
    return out


def _rate(fn, n_steps: int) -> float:
    start = time.perf_counter()
    for _ in range(n_steps):
        fn()
    return n_steps / (time.perf_counter() - start)


def run() -> list[dict]:
    rng = np.random.default_rng(0)
    net = random_networks(rng, N_ROBOTS, N_NODES, 0.79)
    bits = rng.integers(0, 2, (N_ROBOTS, 6), dtype=np.uint8)
    ref_net = net.copy()
    ours = _rate(lambda: step(net, bits), 200) * N_ROBOTS * N_NODES
    reference = _rate(lambda: _per_robot_step(ref_net, bits), 3) * N_ROBOTS * N_NODES
    entries = [{"name": "boolnet_update", "what": f"node updates/s, {N_ROBOTS} robots × "
                f"{N_NODES} nodes, K = 3: batched vs a per-robot Python loop",
                "ours": ours, "reference": reference, "unit": "node-updates/s",
                "ratio": ours / reference}]

    from pipeline.sim.proximity_coupling import ProximityEnvironment

    n = 300
    env = ProximityEnvironment("arena_thesis", n, np.random.default_rng(1))
    cl_net = random_networks(rng, n, N_NODES, 0.79)
    run_test(env, cl_net, 5)  # compile the simulator's kernels first
    cfg = AdaptationConfig()
    steps = 300
    start = time.perf_counter()
    run_test(env, cl_net, steps, cfg.unscored_steps)
    batched = n * steps / (time.perf_counter() - start)

    slow_net = cl_net.copy()
    ref_steps = 20
    start = time.perf_counter()
    for _ in range(ref_steps):
        b, _p = env.sense()
        env.act(_per_robot_step(slow_net, b))
    looped = n * ref_steps / (time.perf_counter() - start)
    entries.append({"name": "boolnet_closed_loop", "what": f"robot-steps/s, {n} foot-bots in "
                    "arena_thesis (IR ring, noise 0.03) + network + fitness, batched vs the "
                    "network updated per robot; the full N = 25 sweep (2 × 1500 robots × "
                    f"36,000 steps) would take ~{FULL_SWEEP_ROBOT_STEPS / batched / 60:.0f} "
                    "min on one core at this rate", "ours": batched, "reference": looped,
                    "unit": "robot-steps/s", "ratio": batched / looped})
    return entries
