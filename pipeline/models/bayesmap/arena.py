"""BM_arena, the large-scale map: location Env (an environment type recognised from Lum by the
sensorimotor interaction), action Beh ∈ {FWLeft, FWRight}, prediction term
P(Env_t+dt | Env_t Beh) as counts (the published tables), and the behaviour question
P(Beh | Env_t, Env_t+dt = goal) ∝ P(goal | Env_t Beh).

The recogniser is P(Lum | Beh, Env), one table per behaviour (``ForgettingPosterior.table``
(2, n_env, 8)): a type is a place — a board and where the light is — and the same place looks
different when passed the other way (the light ahead under FWLeft is behind under FWRight). The
earlier shortcut, one FWLeft table with the view mirrored under FWRight (``mirrored_tables``),
makes a type the light's place relative to the wall followed; then both behaviours meet the
types in the same cycle (ahead → far side → abeam → behind) and the learned transitions, hence
the policy, cannot tell the behaviours apart.

Hysteresis: the behaviour changes only when the other one's probability beats the current one's
by ``hysteresis`` — the published system, drawing every 900 ms, switched too often.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BEHAVIOURS = ("FWLeft", "FWRight")


def mirror_lum(lum: np.ndarray | int) -> np.ndarray:
    return (8 - np.asarray(lum)) % 8


def mirrored_tables(table: np.ndarray) -> np.ndarray:
    """(2, n_env, 8) from one FWLeft table (n_env, 8): FWRight sees the mirror image."""
    table = np.asarray(table)
    return np.stack([table, table[:, mirror_lum(np.arange(table.shape[1]))]])


@dataclass
class ForgettingPosterior:
    """P(Env | recent Lum): log-likelihoods summed with a forgetting factor, so the type can
    change as the robot moves on (``decay`` 0 = the last observation only)."""

    table: np.ndarray  # (2, n_env, 8) P(Lum | Beh, Env)
    decay: float = 0.7

    def __post_init__(self) -> None:
        if np.ndim(self.table) != 3:
            raise ValueError(f"table must be (n_behaviours, n_env, n_lum), got shape "
                             f"{np.shape(self.table)}")
        self.log_post = np.zeros(np.shape(self.table)[1])

    def update(self, lum: int, behaviour: int) -> np.ndarray:
        self.log_post = self.decay * self.log_post + np.log(self.table[behaviour][:, int(lum)])
        p = np.exp(self.log_post - self.log_post.max())
        return p / p.sum()


def transition_table(counts: np.ndarray, alpha: float = 0.5) -> np.ndarray:
    """P(Env_t+dt | Env_t Beh) (n_env, 2, n_env) from counts with ``alpha`` pseudo-counts."""
    c = np.asarray(counts, dtype=np.float64) + alpha
    return c / c.sum(axis=2, keepdims=True)


def policy_table(transitions: np.ndarray) -> np.ndarray:
    """(n_env, n_env goal, 2) P(Beh | Env_t, Env_t+dt = goal), uniform P(Beh)."""
    q = np.transpose(transitions, (0, 2, 1))  # (Env_t, goal, Beh)
    return q / q.sum(axis=2, keepdims=True)


def behaviour_distribution(transitions: np.ndarray, env_posterior: np.ndarray,
                           goal: int) -> np.ndarray:
    """(2,) P(Beh | Lum so far, Env_t+dt = goal) ∝ Σ_Env_t P(Env_t | Lum) P(goal | Env_t Beh),
    uniform P(Beh): the question asked with the type uncertain, as BM_prox asks with L_t."""
    w = np.asarray(env_posterior) @ np.asarray(transitions)[:, :, goal]
    return w / w.sum()


def choose(p: np.ndarray, current: int, hysteresis: float) -> int:
    """The behaviour to run: the current one unless the other's probability beats it by more
    than ``hysteresis``."""
    other = 1 - current
    return other if p[other] > p[current] + hysteresis else current


def residence_decisions(transitions: np.ndarray, env: int, behaviour: int) -> float:
    """Expected number of decisions spent in ``env`` under ``behaviour`` from the learned
    P(Env_t+dt | Env_t Beh): 1 / (1 − P(stay)), the geometric residence time."""
    stay = float(np.asarray(transitions)[env, behaviour, env])
    return 1.0 / max(1.0 - stay, 1e-9)


def first_passage_decisions(transitions: np.ndarray, goal: int) -> np.ndarray:
    """(n_env, 2) expected number of decisions until the recognised type is ``goal`` (at a
    later decision), the behaviour held, from the learned P(Env_t+dt | Env_t Beh): the mean
    first-passage time m_b(e) = 1 + Σ_{e' ≠ goal} P(e' | e, b) m_b(e') (for e = goal: the
    mean return time). The one-step question P(goal | Env_t Beh) has no answer when the goal
    is two types or more away (both behaviours at the pseudo-count level); this one does."""
    t = np.asarray(transitions, dtype=np.float64)
    n = t.shape[0]
    rest = np.array([e for e in range(n) if e != goal], dtype=np.int64)
    out = np.empty((n, t.shape[1]))
    for b in range(t.shape[1]):
        p = t[:, b, :]
        m = np.linalg.solve(np.eye(len(rest)) - p[np.ix_(rest, rest)], np.ones(len(rest)))
        out[rest, b] = m
        out[goal, b] = 1.0 + p[goal, rest] @ m
    return out


def previous_types(envs: np.ndarray) -> np.ndarray:
    """Env_prev at each decision: the last recognised type (argmax) different from the current
    one, not confirmed (a type passed in one decision counts); the current type until the first
    change."""
    envs = np.asarray(envs, dtype=np.int64)
    out = np.empty_like(envs)
    prev = last = int(envs[0]) if len(envs) else 0
    for i, e in enumerate(envs):
        if e != last:
            prev = last
        last = int(e)
        out[i] = prev
    return out


def previous_type_counts(envs: np.ndarray, behaviours: np.ndarray, n_env: int) -> np.ndarray:
    """(n_env Env_t, n_env Env_prev, 2 Beh, n_env Env_t+dt) counts from a log of decisions
    (recognised type, behaviour), consecutive decisions under the same behaviour only (as the
    first-order counts)."""
    envs = np.asarray(envs, dtype=np.int64)
    behs = np.asarray(behaviours, dtype=np.int64)
    prev = previous_types(envs)
    counts = np.zeros((n_env, n_env, 2, n_env), dtype=np.int64)
    same = behs[:-1] == behs[1:]
    np.add.at(counts, (envs[:-1][same], prev[:-1][same], behs[:-1][same], envs[1:][same]), 1)
    return counts


def previous_type_table(counts: np.ndarray, transitions: np.ndarray,
                        prior_strength: float = 2.0) -> np.ndarray:
    """P(Env_t+dt | Env_t Env_prev Beh) (n, n, 2, n): the counts with a Dirichlet prior of
    ``prior_strength`` pseudo-counts spread as the first-order P(Env_t+dt | Env_t Beh), so a
    (type, previous type) pair rarely met in the log falls back on the first-order map."""
    if prior_strength <= 0:
        raise ValueError(f"prior_strength must be > 0, got {prior_strength}")
    c = np.asarray(counts, dtype=np.float64) + prior_strength * np.asarray(transitions)[:, None]
    return c / c.sum(axis=3, keepdims=True)


def previous_type_passage(transitions_prev: np.ndarray, goal: int) -> np.ndarray:
    """(n Env_t, n Env_prev, 2) expected decisions until the recognised type is ``goal``, the
    behaviour held, on the location L = (Env_t, Env_prev): a type change e -> e' moves
    (e, p) to (e', e), staying keeps (e, p). With Env_prev = the goal (the goal just passed)
    the held behaviour's time is the way round the loop, which the first-order chain cannot
    tell from the time before reaching it."""
    t = np.asarray(transitions_prev, dtype=np.float64)
    n = t.shape[0]
    states = [(e, p) for e in range(n) for p in range(n) if e != goal]
    index = {s: i for i, s in enumerate(states)}
    out = np.empty((n, n, t.shape[2]))
    for b in range(t.shape[2]):
        a = np.eye(len(states))
        for (e, p), i in index.items():
            for e1 in range(n):
                if e1 != goal:
                    a[i, index[(e, p) if e1 == e else (e1, e)]] -= t[e, p, b, e1]
        m = np.linalg.solve(a, np.ones(len(states)))
        for (e, p), i in index.items():
            out[e, p, b] = m[i]
        for p in range(n):   # from the goal: the mean return time
            out[goal, p, b] = 1.0 + sum(t[goal, p, b, e1] * m[index[(e1, goal)]]
                                        for e1 in range(n) if e1 != goal)
    return out


SWITCH_RULES = ("hysteresis", "type_change", "dwell", "first_passage", "previous_type",
                "turn_back", "held_left", "held_right")
#: P(goal | Env_t Beh) from which the goal counts as a next type (the pseudo-count level of
#: the learned tables is about 0.01).
NEXT_TYPE = 0.1


@dataclass
class BehaviourChooser:
    """The behaviour for a goal, asked every decision, with a switching rule:

    * ``hysteresis``: asked at every decision; the other behaviour only when its probability
      beats the current one's by ``hysteresis`` (the posterior's wobble still flips it);
    * ``type_change``: asked only when the recognised type (the posterior's argmax) has
      changed since the last answer and held for ``confirm`` decisions — P(Beh | Env_t, goal)
      is a function of Env_t, so while the type stays the question has the same answer and a
      new answer is only the recogniser's noise;
    * ``dwell``: a behaviour once started (the first answer or a switch) is held for the
      expected residence time in the current type under it (:func:`residence_decisions`,
      from the learned transitions), then asked as under ``hysteresis``;
    * ``first_passage``: asked when ``type_change`` asks, but the question is which behaviour,
      held, reaches the goal type sooner — the expected first-passage time
      Σ_Env_t P(Env_t | Lum) m_b(Env_t) (:func:`first_passage_decisions`) — and the other
      behaviour is taken only when its time is shorter than the current one's by more than
      the fraction ``passage_margin`` (turning round costs time, and the learned times are
      estimates). Under the one-step question a goal two types away gets
      an arbitrary answer at each type on the way, and the robot turns back and forth;
    * ``previous_type``: the first-passage question on the location (Env_t, Env_prev)
      (``transitions_prev``, :func:`previous_type_passage`; Env_prev the last recognised type
      before the current one, unconfirmed), asked when ``first_passage`` asks and also at once
      when the recognised type leaves the goal before the goal was confirmed (the goal
      passed: E1 lasts about a second, its confirmation three decisions);
    * ``turn_back``: ``first_passage``, and when the recognised type leaves the goal before the
      goal was confirmed (not a start placed on it) and the goal type, by the learned
      transitions, lasts less than ``confirm`` decisions under the current behaviour
      (:func:`residence_decisions`: passed, not the recogniser's flicker of a type that
      lasts), the other behaviour at once — the robot turns back once towards the place just
      passed — held to the end of the run (no more questions);
    * ``held_left`` / ``held_right``: FWLeft (FWRight) from the start, never asked — no map;
      the runs reached by either bound what choosing once at the start can do.

    ``decide_on``: "posterior" asks Σ_Env_t P(Env_t | Lum) P(goal | Env_t Beh); "argmax" the
    policy row of the most probable type.

    Why each switch happened (``goal_next``, ``after_goal``): whether the goal was a next type
    by the learned transitions (Σ P(Env_t | Lum) P(goal | Env_t Beh) ≥ ``NEXT_TYPE`` for a
    behaviour: the one-step question has an answer) and whether the goal type had already been
    recognised in the run (passed without being confirmed)."""

    transitions: np.ndarray
    goal: int
    current: int
    rule: str = "type_change"
    hysteresis: float = 0.2
    confirm: int = 3
    decide_on: str = "posterior"
    passage_margin: float = 0.35
    transitions_prev: np.ndarray | None = None   # (n, n, 2, n) for ``previous_type``

    def __post_init__(self) -> None:
        if self.rule not in SWITCH_RULES:
            raise ValueError(f"rule must be one of {SWITCH_RULES}, got {self.rule!r}")
        if self.confirm < 1:
            raise ValueError(f"confirm must be >= 1, got {self.confirm}")
        if not 0.0 <= self.passage_margin < 1.0:
            raise ValueError(f"passage_margin must be in [0, 1), got {self.passage_margin}")
        if self.rule == "previous_type" and self.transitions_prev is None:
            raise ValueError("rule 'previous_type' needs transitions_prev")
        self.switches = 0
        self.questions = 0
        self._calls = 0
        self._anchor: int | None = None     # the type the last answer was given at
        self._seen, self._run = -1, 0       # the recognised type and for how many decisions
        self._hold = 0
        self._passage: np.ndarray | None = None
        self.goal_next = 0                  # switches with the goal a next type
        self.after_goal = 0                 # switches after the goal had been recognised
        self._goal_seen = False
        self._last: int | None = None       # the recognised type at the last decision
        self._prev: int | None = None       # the last recognised type before the current one
        self._turned = False                # turn_back: the goal passed, the robot turned back

    def _ask(self, p_env: np.ndarray) -> int:
        self.questions += 1
        if self.rule == "previous_type":
            if self._passage is None:
                self._passage = previous_type_passage(self.transitions_prev, self.goal)
            env = int(np.argmax(p_env))
            prev = env if self._prev is None else self._prev
            table = self._passage[:, prev, :]
            m = (np.asarray(p_env) @ table if self.decide_on == "posterior" else table[env])
            other = 1 - self.current
            faster = m[other] < (1.0 - self.passage_margin) * m[self.current]
            return other if faster else self.current
        if self.rule in ("first_passage", "turn_back"):
            if self._passage is None:
                self._passage = first_passage_decisions(self.transitions, self.goal)
            if self.decide_on == "posterior":
                m = np.asarray(p_env) @ self._passage
            else:
                m = self._passage[int(np.argmax(p_env))]
            other = 1 - self.current
            faster = m[other] < (1.0 - self.passage_margin) * m[self.current]
            return other if faster else self.current
        if self.decide_on == "posterior":
            p = behaviour_distribution(self.transitions, p_env, self.goal)
        else:
            p = policy_table(self.transitions)[int(np.argmax(p_env)), self.goal]
        return choose(p, self.current, self.hysteresis)

    def __call__(self, p_env: np.ndarray) -> int:
        env = int(np.argmax(p_env))
        left_goal = (self._last == self.goal and env != self.goal
                     and self._calls >= self.confirm)   # not a start placed on the goal
        if self._last is not None and env != self._last:
            self._prev = self._last
        self._last = env
        self._run = self._run + 1 if env == self._seen else 1
        self._seen = env
        new = self.current
        if self.rule in ("held_left", "held_right"):
            new = 0 if self.rule == "held_left" else 1
        elif self.rule == "turn_back" and self._turned:
            pass                          # turned back once: held to the end of the run
        elif self.rule == "turn_back" and left_goal and (
                residence_decisions(self.transitions, self.goal, self.current) < self.confirm):
            # The goal left before it was confirmed, and by the map the goal type lasts less
            # than the confirmation under this behaviour: passed, not a flicker of the
            # recogniser (a type that lasts, seen for a decision, is the recogniser's noise).
            new, self._turned = 1 - self.current, True
        elif self.rule == "hysteresis":
            new = self._ask(p_env)
        elif self.rule in ("type_change", "first_passage", "previous_type", "turn_back"):
            if self._anchor is None or (env != self._anchor and self._run >= self.confirm) or (
                    self.rule == "previous_type" and left_goal):
                new, self._anchor = self._ask(p_env), env
        elif self._hold > 0:
            self._hold -= 1
        else:
            first = self.questions == 0
            new = self._ask(p_env)
            if first or new != self.current:  # a behaviour (re)started: held its dwell time
                self._hold = max(0, round(residence_decisions(self.transitions, env, new)) - 1)
        # The first answer is given at t = 0, before the robot has moved: it picks the
        # behaviour to start with and is not a switch.
        if new != self.current and self._calls > 0:
            self.switches += 1
            w = np.asarray(p_env) @ np.asarray(self.transitions)[:, :, self.goal]
            self.goal_next += int(w.max() >= NEXT_TYPE)
            self.after_goal += int(self._goal_seen)
        self._goal_seen = self._goal_seen or env == self.goal
        self._calls += 1
        self.current = new
        return new
