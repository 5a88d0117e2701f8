"""The ceiling of what a controller can do on the networks' coupling: a batched search over
lookup tables from the input bits to the two binary wheels.

With ``block = 4`` the robot sees 6 bits (blocks of 4 sensors, max > 0.1), so a memoryless
controller is a table of the 64 input patterns to the 4 wheel combinations (4^64 of them); a
one-bit-memory controller maps (state, pattern) -> (wheels, next state): 128 entries of 8
values. Every robot of one batched simulation runs its own table. Several independent search
lines advance together, each a (1+λ) search with re-evaluation: per generation the parent
runs on ``parent_copies`` robots (its score is the mean of all its tests), the pending
challenger (last generation's best child, if it beat the parent) on as many, and the rest are
children of the parent with 1..``max_flips`` entries changed, drawn where the parent's robots
actually go (visited patterns) so that no test is spent on a dead entry. A challenger
replaces the parent only when the mean of its own copies beats the parent's: one lucky test
does not make a champion, the same cure as the protocol's champion re-evaluation.

Every test starts fresh from the scenario's start, noise on, every step scored with the
protocol's fitness. At the end each line's parent is re-measured like the reactive yardstick
(:mod:`pipeline.evaluation.boolnet_ceiling`): ``n_tests`` consecutive fresh tests on
``remeasure_robots`` robots of a seed the search never used, and again in the job's
generalisation arena (a table tuned to one arena may not avoid anything else).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from pipeline.models.boolnet.adaptation import step_fitness

N_WHEELS = 4  # (left, right) in {0, 1}^2: value v -> left = v & 1, right = v >> 1 & 1


def pattern_index(bits: np.ndarray) -> np.ndarray:
    """Input bits (R, n) 0/1 -> pattern number (R,) = Σ bits[:, i] << i."""
    return (bits.astype(np.int64) << np.arange(bits.shape[1])).sum(axis=1)


def table_step(tables: np.ndarray, state: np.ndarray,
               bits: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One control step of R table controllers: ``tables`` (R, S, 2^n) of values
    ``wheels + 4 * next_state`` (S = 1: memoryless, S = 2: one bit of memory), ``state`` (R,).
    Returns wheels (R, 2) uint8, the next state (R,) and the entry index (R,) used."""
    pat = pattern_index(bits)
    rows = np.arange(tables.shape[0])
    v = tables[rows, state, pat]
    wheels = np.stack([v & 1, (v >> 1) & 1], axis=1).astype(np.uint8)
    nxt = (v >> 2) % tables.shape[1]
    return wheels, nxt, state * tables.shape[2] + pat


def run_tables(env, tables: np.ndarray, n_tests: int, test_steps: int,
               unscored: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Fitness (n_tests, R) of every robot's table over consecutive tests in ``env`` (a
    ProximityEnvironment with one robot per table; the memory state starts at 0 and is
    carried between tests), and the visits (R, S * 2^n) of every table entry."""
    r, s, p = tables.shape
    state = np.zeros(r, np.int64)
    visits = np.zeros((r, s * p), np.int64)
    scores = np.zeros((n_tests, r))
    rows = np.arange(r)
    for t in range(n_tests):
        for k in range(test_steps):
            bits, pmax = env.sense()
            if bits.shape[1] != int(np.log2(p)):
                raise ValueError(f"tables of {p} patterns need {int(np.log2(p))} input bits, "
                                 f"the coupling gives {bits.shape[1]}")
            wheels, state, entry = table_step(tables, state, bits)
            visits[rows, entry] += 1
            if k >= unscored:
                scores[t] += step_fitness(pmax, wheels)
            env.act(wheels)
        scores[t] /= max(1, test_steps - unscored)
    return scores, visits


def reactive_table(n_bits: int = 6, n_states: int = 1) -> np.ndarray:
    """The reactive avoider of boolnet_ceiling on blocks: the first block (just left of the
    heading) stops the right wheel, else the last block (just right) stops the left wheel,
    else both run. (S, 2^n) values, the state never changes."""
    pat = np.arange(2 ** n_bits)
    left, right = (pat & 1) > 0, (pat >> (n_bits - 1)) & 1 > 0
    v = np.full(pat.shape, 3, np.int64)
    v[left] = 1  # left wheel on, right off: turn right, away from the left obstacle
    v[~left & right] = 2
    return np.tile(v, (n_states, 1))


def _mutants(parent: np.ndarray, visits: np.ndarray, n: int, n_values: int, max_flips: int,
             rng: np.random.Generator) -> np.ndarray:
    """``n`` children of ``parent`` (S, P): 1..max_flips entries each set to another value,
    entries drawn in proportion to their visits (plus one, so none is out of reach)."""
    flat = parent.reshape(-1)
    weights = visits.astype(np.float64) + 1.0
    weights /= weights.sum()
    kids = np.repeat(flat[None, :], n, axis=0)
    for i in range(n):
        k = int(rng.integers(1, max_flips + 1))
        idx = rng.choice(flat.size, size=k, replace=False, p=weights)
        kids[i, idx] = (kids[i, idx] + rng.integers(1, n_values, size=k)) % n_values
    return kids.reshape(n, *parent.shape)


@dataclasses.dataclass
class _Line:
    name: str
    parent: np.ndarray  # (S, P)
    scores: list  # every test of the parent
    visits: np.ndarray  # (S * P,) visits of the parent's robots
    challenger: np.ndarray | None = None
    history: list = dataclasses.field(default_factory=list)  # parent mean per generation


#: The search lines: (name, memory states, start).
LINES = (("random_a", 1, "random"), ("random_b", 1, "random"), ("reactive", 1, "reactive"),
         ("memory_reactive", 2, "reactive"), ("memory_random", 2, "random"))


def search(job, lines: tuple[tuple[str, int, str], ...] = LINES, robots_per_line: int = 64,
           parent_copies: int = 8, generations: int = 60, max_flips: int = 3,
           remeasure_robots: int = 32, n_tests: int = 3, seed: int = 0) -> dict:
    """Run the batched search on ``job``'s coupling (a BoolnetJob: arena, noise, speed,
    block, saturate, collision, test length, the re-measurement's unscored steps).
    ``lines``: (name, memory states 1 or 2, start "random" or "reactive"). Returns per line
    the parent's search score and its re-measurement, and the best line."""
    rng = np.random.default_rng([seed, 10])
    n_bits = 24 // job.block
    n_pat = 2 ** n_bits
    unscored = job.unscored_steps if job.remeasure_unscored is None else job.remeasure_unscored
    state = []
    for name, s, start in lines:
        if s not in (1, 2) or start not in ("random", "reactive"):
            raise ValueError(f"line {name}: memory states 1 or 2, start random|reactive")
        parent = (reactive_table(n_bits, s) if start == "reactive"
                  else rng.integers(0, N_WHEELS * s, size=(s, n_pat)))
        state.append(_Line(name, parent, [], np.zeros(s * n_pat)))
    n_children = robots_per_line - 2 * parent_copies
    if n_children < 1:
        raise ValueError("robots_per_line must exceed 2 * parent_copies")
    n_robots = robots_per_line * len(lines)
    small = dataclasses.replace(job, processes=("table",) * n_robots,
                                biases=(0.0,) * n_robots, seed=seed)
    width = max(s for _, s, _ in lines)
    started = time.perf_counter()
    for g in range(generations):
        batch, layout = [], []
        for line in state:
            s = line.parent.shape[0]
            kids = _mutants(line.parent, line.visits, n_children + (
                parent_copies if line.challenger is None else 0), N_WHEELS * s, max_flips, rng)
            group = [np.repeat(line.parent[None], parent_copies, axis=0)]
            if line.challenger is not None:
                group.append(np.repeat(line.challenger[None], parent_copies, axis=0))
            group.append(kids)
            group = np.concatenate(group)
            pad = np.zeros((len(group), width, n_pat), np.int64)
            pad[:, :s] = group  # a memoryless table never leaves state 0
            batch.append(pad)
            layout.append(len(group))
        tables = np.concatenate(batch)
        scores, visits = run_tables(small.environment(job.arena, 100 + g), tables, 1,
                                    job.test_steps, unscored)
        scores = scores[0]
        at = 0
        for line, size in zip(state, layout, strict=True):
            s = line.parent.shape[0]
            sc, vi = scores[at:at + size], visits[at:at + size, :s * n_pat]
            at += size
            line.scores.extend(sc[:parent_copies].tolist())
            line.visits = vi[:parent_copies].sum(axis=0)
            kids_from = parent_copies
            if line.challenger is not None:
                mine = sc[parent_copies:2 * parent_copies]
                if mine.mean() > np.mean(line.scores[-4 * parent_copies:]):
                    line.parent, line.scores = line.challenger, mine.tolist()
                    line.visits = vi[parent_copies:2 * parent_copies].sum(axis=0)
                line.challenger = None
                kids_from = 2 * parent_copies
            best = kids_from + int(np.argmax(sc[kids_from:]))
            if sc[best] > np.mean(line.scores[-4 * parent_copies:]):
                line.challenger = tables[at - size + best, :s].copy()
            line.history.append(float(np.mean(line.scores[-4 * parent_copies:])))
    searched = time.perf_counter() - started
    # The re-measurement: fresh robots, a seed the search never used, consecutive tests.
    out = {}
    final = np.concatenate([np.repeat(
        np.pad(line.parent, ((0, width - line.parent.shape[0]), (0, 0)))[None],
        remeasure_robots, axis=0) for line in state])
    check = dataclasses.replace(small, processes=("table",) * len(final),
                                biases=(0.0,) * len(final), seed=seed + 7919)
    re, _ = run_tables(check.environment(job.arena, 5), final, n_tests, job.test_steps,
                       unscored)
    # Try to break it: the same tables in the generalisation arena (small obstacles).
    gen, _ = run_tables(check.environment(job.generalisation_arena, 6), final, n_tests,
                        job.test_steps, unscored)
    for i, line in enumerate(state):
        s = re[:, i * remeasure_robots:(i + 1) * remeasure_robots]
        g = gen[:, i * remeasure_robots:(i + 1) * remeasure_robots].mean(axis=0)
        per_robot = s.mean(axis=0)
        out[line.name] = {
            "memory_states": int(line.parent.shape[0]),
            "search_score": line.history[-1],
            "history_every_10": line.history[9::10],
            "median_mean": float(np.median(per_robot)), "mean": float(per_robot.mean()),
            "frac_ge_0_7": float(np.mean(per_robot >= 0.7)),
            "best_test": float(s.max()), "worst_robot": float(per_robot.min()),
            "generalisation_median": float(np.median(g)),
            "table": line.parent.reshape(-1).tolist()}
    best = max(out, key=lambda k: out[k]["median_mean"])
    return {"lines": out, "best_line": best, **{k: out[best][k] for k in
            ("median_mean", "mean", "frac_ge_0_7", "best_test", "generalisation_median")},
            "generalisation_arena": job.generalisation_arena,
            "generations": generations, "robots": n_robots,
            "robot_tests": generations * n_robots, "test_steps": job.test_steps,
            "block": job.block, "n_inputs": n_bits, "remeasure_robots": remeasure_robots,
            "n_tests": n_tests, "search_seconds": round(searched, 1)}
