"""The online (1+1) adaptation loop, for a whole batch of robots at once.

Each test runs the current network for ``test_steps`` control steps; then:

* a challenger that scored *strictly* better than the champion's recorded fitness becomes the
  champion, with the state it has now (the published rule);
* a rejected challenger is replaced by a clone of the champion, with the champion's stale state
  (the state it had when it last ran), and the next challenger is an edit of that clone;
* with ``reevaluate`` > 0 (the (1+1)-online algorithm of Bredeche et al.), a test is, with that
  probability, a re-run of the champion itself whose fitness *replaces* the recorded one: a
  lucky noisy test no longer holds the title for ever.

With ``rerun_winner`` (Braccini et al.'s code), a challenger that has just won is not edited
at once: the next test runs it again, and its record becomes the larger of the two scores
(a draw that can only raise it); it runs again after every win, and is edited only after
a test that did not beat the record.

With ``combine = "mean"`` (a (1+1)-online variant), the champion's record is the mean of all
its evaluations (the test that made it champion, every re-evaluation, and the re-run of a
new winner, which then counts as a re-evaluation), not the last one: one bad spell no longer
wipes a record out, and a lucky one is averaged away.

With ``fitness_lag`` (Braccini et al.'s code), a step's fitness pairs its readings with the
wheels of the *previous* step (the ones that moved the robot there: the output nodes' states
before the update), not the wheels the network now chooses.

With ``confirm`` = n > 1 (resampling before selection, racing as noisy (1+1) strategies do),
a challenger that beats the record is not kept at once: it runs again, unedited, while the mean
of its tests stays above the record, and becomes champion once that mean has held over n tests;
as soon as the mean falls to the record or below, the champion (clone, stale state) comes back
and is edited anew. The confirming tests are the new winner's re-run, so ``rerun_winner`` adds
nothing more; the record starts as the n-test mean (n evaluations under ``combine = "mean"``).
A lucky test no longer evicts a champion.

With ``restart_after`` R > 0 (the restart of (1+1)-online, with the champion kept: a random
immigrant), a champion that no challenger has beaten for R tests faces a whole new random
network (the ``random`` process' edit: wiring, functions, state and coupling) as the next
challenger, then R more tests of ordinary edits: a run stuck in a poor basin (outputs that no
sensor re-mapping reaches) gets a way out, and a good champion loses nothing but a test.

With ``archive`` (an elitist archive), the run keeps the best champion it has seen (its
network and its state) apart from the search, and reports it instead of the last champion:

* ``"mean"``: a champion's score is the mean of *all* its evaluations as champion (its
  confirming tests, the re-run of a new winner, every re-evaluation), and it enters the
  archive only once that mean rests on ``archive_min_evals`` evaluations and beats the
  archive's (not one lucky test: the records the published rule reports are inflated by
  exactly that); while the archived network is the champion, its score follows its mean,
  down as well as up.
* ``"remeasure"``: every ``archive_every`` tests (and after the last test) the champions are
  measured by the ``judge`` callable (``archive_tests`` fresh tests of copies, run apart from
  the robot: the run's own robot goes on where it is), a champion's score is the mean of its
  judged tests, and the archive keeps the best score so judged, from champions judged at
  least ``archive_min_judged`` times; these extra robot-tests are counted in
  ``AdaptationResult.judged_tests``.

With ``fallback`` = δ ≥ 0 (a restart from the elite), a champion whose score has fallen
below the archive's by more than δ is replaced by the archived network (its record and
evaluations restored), and the search goes on from it; δ < 0 (the default) never falls back.

With ``race_tests`` R > 0 (a final race; ``archive = "remeasure"`` only), the archive also
keeps the ``race_top`` k best champions so judged (one entry per champion, its score and
state following it while it is the champion, as the elite's do), and after the last test
each entry present runs R // k more fresh tests through the ``race`` callable; the run
reports the entry with the best race mean (fresh tests only: the judgements that put an
entry in the top k are biased up by that choice). Its robot-tests are counted
(``AdaptationResult.race_tests``); the caller shortens the search to keep the budget.

With ``reset_after`` S > 0 (Montanier & Bredeche's restart of (1+1)-online), a champion that
no challenger has beaten for S tests while its record is below ``reset_below`` is dropped:
the next test runs a whole new random network (the ``random`` process' edit) that starts
the search again as at test 0 (no record: it is kept once its first ``confirm`` tests ran);
the archive keeps the elite (and its top k). Counted in ``AdaptationResult.n_resets``.

The network is never reset, nor is the robot moved between tests. The loop talks to the world
only through an :class:`Environment`, so the model never imports the simulator.

Robot following (``follow_weight`` w > 0) scores (1 − w)·F_avoid + w·F2 per step, F2 the
environment's ``on_target()`` (the thesis: w = 2/3). Robots with ``avoid_only[r]`` = n score
avoidance alone for their first n tests (incremental learning: the first half); at test n the
champion is re-run under the full fitness, so the record it defends is on the same scale.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from pipeline.models.boolnet.edits import PROCESSES, apply_edits
from pipeline.models.boolnet.network import Networks, step


class Environment(Protocol):
    def sense(self) -> tuple[np.ndarray, np.ndarray]:
        """Sensor bits (R, n_in) uint8 and the largest raw proximity value (R,)."""

    def act(self, wheels: np.ndarray) -> None:
        """Wheels (R, n_out) 0/1: off or on at full speed; advances one control step."""


class FollowingEnvironment(Environment, Protocol):
    def on_target(self) -> np.ndarray:
        """(R,) following term F2 (0/1) of the step just sensed."""


@dataclass(frozen=True)
class AdaptationConfig:
    n_tests: int = 30
    test_steps: int = 1200
    unscored_steps: int = 1  # the published runs score 1199 of 1200 ticks
    reevaluate: float = 0.0  # probability of re-running the champion instead of a challenger
    n_edits: int = 1
    n_nodes: int = 25  # size of a fresh network for the "random" process
    follow_weight: float = 0.0  # robot following: weight of F2 (the thesis: 2/3)
    rerun_winner: bool = False  # Braccini et al.: a new champion runs once more, unedited
    combine: str = "replace"  # re-evaluation: "replace" the record or take the "mean"
    fitness_lag: bool = False  # score readings with the previous step's wheels (their code)
    confirm: int = 1  # tests over which a challenger's mean must beat the record (1: one)
    restart_after: int = 0  # a new random challenger after R tests without a win (0: never)
    archive: str = "off"  # the elitist archive: "off", "mean" or "remeasure" (see above)
    archive_min_evals: int = 8  # "mean": evaluations before a champion may enter the archive
    archive_every: int = 50  # "remeasure": tests between two judgements of the champions
    archive_tests: int = 2  # "remeasure": fresh tests per champion and judgement
    archive_min_judged: int = 1  # "remeasure": judgements before a champion may enter
    fallback: float = -1.0  # δ ≥ 0: back to the archived network when δ below it (< 0: never)
    race_tests: int = 0  # a final race of the archive's top entries on R fresh tests (0: off)
    race_top: int = 5  # entries in the race (k), R // k tests each
    reset_after: int = 0  # a new random network after S tests without a win (0: never) ...
    reset_below: float = 1.0  # ... while the champion's record is below this

    def __post_init__(self) -> None:
        if self.combine not in ("replace", "mean"):
            raise ValueError(f"combine must be 'replace' or 'mean', got {self.combine!r}")
        if self.archive not in ("off", "mean", "remeasure"):
            raise ValueError(f"archive must be 'off', 'mean' or 'remeasure', got "
                             f"{self.archive!r}")
        if min(self.archive_min_evals, self.archive_every, self.archive_tests,
               self.archive_min_judged) < 1:
            raise ValueError("archive_min_evals, archive_every, archive_tests and "
                             "archive_min_judged must be ≥ 1")
        if self.fallback >= 0.0 and self.archive == "off":
            raise ValueError("fallback needs an archive")
        if self.restart_after < 0 or self.confirm < 1:
            raise ValueError(f"need restart_after ≥ 0 and confirm ≥ 1, got "
                             f"{self.restart_after}, {self.confirm}")
        if self.race_tests < 0 or self.race_top < 1 or (
                self.race_tests > 0 and (self.archive != "remeasure"
                                         or self.race_tests < self.race_top)):
            raise ValueError(f"race_tests ≥ race_top ≥ 1 with archive = 'remeasure' (or "
                             f"race_tests = 0), got {self.race_tests}, {self.race_top}, "
                             f"{self.archive!r}")
        if self.reset_after < 0:
            raise ValueError(f"need reset_after ≥ 0, got {self.reset_after}")


@dataclass
class AdaptationResult:
    fitness: np.ndarray  # (R, n_tests) fitness of every test
    champion_fitness: np.ndarray  # (R, n_tests) the champion's recorded fitness after each test
    reevaluated: np.ndarray  # (R, n_tests) bool: the test re-ran the champion
    accepted: np.ndarray  # (R, n_tests) bool: the challenger became champion
    n_nodes: np.ndarray  # (R, n_tests) champion size after each test
    champion: Networks  # the reported champion: the archive's best when there is an archive
    # With an archive: the last champion of the search, the reported champion's record (its
    # recorded fitness when it was archived, or now), its archive score (NaN: never scored,
    # the last champion is reported), the fallbacks made and the judge's robot-tests.
    last_champion: Networks | None = None
    reported_record: np.ndarray | None = None
    archive_score: np.ndarray | None = None
    n_fallbacks: np.ndarray | None = None
    judged_tests: int = 0
    # The final race: robot-tests per robot (R // k per entry raced), the reported entry's
    # race mean (NaN: no race), the entries raced; and the resets made (reset_after).
    race_tests: np.ndarray | None = None
    race_score: np.ndarray | None = None
    n_raced: np.ndarray | None = None
    n_resets: np.ndarray | None = None


def step_fitness(pmax: np.ndarray, wheels: np.ndarray) -> np.ndarray:
    """F = (1 − p_max)(1 − √|b_l − b_r|)(b_l + b_r)/2 per robot (wheels as 0..1 values)."""
    left, right = wheels[:, 0].astype(np.float64), wheels[:, 1].astype(np.float64)
    return (1.0 - pmax) * (1.0 - np.sqrt(np.abs(left - right))) * (left + right) / 2.0


def run_test(env: Environment, net: Networks, n_steps: int, unscored: int = 1,
             follow_weight: float | np.ndarray = 0.0, lag: bool = False) -> np.ndarray:
    """Run every robot's network for n_steps; mean step fitness over the scored steps
    (with ``follow_weight`` w, scalar or (R,): (1 − w)·F_avoid + w·F2, F2 = env.on_target();
    with ``lag``, the readings are scored with the previous step's wheels)."""
    total = np.zeros(net.n_robots)
    w = np.broadcast_to(np.asarray(follow_weight, np.float64), (net.n_robots,))
    following = bool(np.any(w > 0.0))
    rows = np.arange(net.n_robots)[:, None]
    for k in range(n_steps):
        bits, pmax = env.sense()
        before = net.state[rows, net.output_nodes] if lag else None
        wheels = step(net, bits)
        if k >= unscored:
            f = step_fitness(pmax, wheels if before is None else before)
            if following:
                f = (1.0 - w) * f + w * env.on_target()
            total += f
        env.act(wheels)
    return total / max(1, n_steps - unscored)


def adapt(env: Environment, net: Networks, process: np.ndarray, bias: np.ndarray,
          config: AdaptationConfig, rng: np.random.Generator,
          avoid_only: np.ndarray | None = None,
          follow_weight: np.ndarray | None = None,
          judge: Callable[[Networks, int], np.ndarray] | None = None,
          race: Callable[[Networks, int], np.ndarray] | None = None) -> AdaptationResult:
    """Online adaptation of ``net`` (changed in place: it is the network under test) for
    ``config.n_tests`` tests; ``process`` (R,) codes into PROCESSES, ``bias`` (R,);
    ``avoid_only`` (R,) tests scored on avoidance alone before following counts (see above);
    ``follow_weight`` (R,) replaces ``config.follow_weight`` robot by robot; ``judge(nets, t)``
    -> (R,) the mean fitness of ``config.archive_tests`` fresh tests of copies of ``nets``
    after test t (``archive = "remeasure"`` only); ``race(nets, j)`` -> (R,) the mean fitness
    of ``race_tests // race_top`` fresh tests of copies of entry j (``race_tests`` > 0)."""
    if config.archive == "remeasure" and judge is None:
        raise ValueError("archive = 'remeasure' needs a judge")
    if config.race_tests > 0 and race is None:
        raise ValueError("race_tests > 0 needs a race")
    r, t_max = net.n_robots, config.n_tests
    switch = np.zeros(r, np.int64) if avoid_only is None else np.asarray(avoid_only, np.int64)
    fitness = np.zeros((r, t_max))
    champ_fit = np.full(r, -np.inf)
    champ_hist = np.zeros((r, t_max))
    reevaluated = np.zeros((r, t_max), bool)
    accepted = np.zeros((r, t_max), bool)
    sizes = np.zeros((r, t_max), np.int64)
    champion = net.copy()
    rerun = np.zeros(r, bool)  # rerun_winner: the network under test is the new champion
    mean = config.combine == "mean"
    n_evals = np.zeros(r, np.int64)  # combine = "mean": the champion's evaluations so far
    tried = np.zeros(r, np.int64)  # confirm: tests the challenger under test has run (ahead)
    total = np.zeros(r)  # confirm: the sum of its scores
    since = np.zeros(r, np.int64)  # restart_after: tests since a challenger last won
    stale = np.zeros(r, np.int64)  # reset_after: the same, for the resets
    n_resets = np.zeros(r, np.int64)
    archive = _Archive(champion, config) if config.archive != "off" else None
    for t in range(t_max):
        again = np.zeros(r, bool)
        pending = tried > 0  # a challenger ahead of the record, not yet confirmed
        reset = np.zeros(r, bool)
        if t > 0 and config.reset_after > 0:  # the search starts again from a random network
            reset = ((stale >= config.reset_after) & (champ_fit < config.reset_below)
                     & ~pending & ~rerun & (switch != t))
            if reset.any():
                rows = np.flatnonzero(reset)
                apply_edits(net, rows, np.full(r, PROCESSES.index("random")), rng, bias,
                            config.n_nodes)
                champion.assign(rows, net)
                champ_fit[reset], n_evals[reset], stale[reset], since[reset] = -np.inf, 0, 0, 0
                n_resets += reset
                if archive is not None:
                    archive.drop_champion(reset)
        if t > 0:
            if config.reevaluate > 0.0:
                again = rng.random(r) < config.reevaluate
            again &= ~pending & ~reset  # a challenger being confirmed runs, not the champion
            cancel = pending & (switch == t)  # a new fitness scale: no confirmation across
            if cancel.any():
                net.assign(np.flatnonzero(cancel), champion)
                pending &= ~cancel
                tried[cancel] = 0
            again |= switch == t  # the fitness changes: the champion is scored anew
            if mean:  # the new winner's re-run is one more evaluation of the champion
                again |= rerun
            edited = ~again & ~rerun & ~pending & ~reset
            codes = process
            if config.restart_after > 0:  # a random immigrant for a stale champion
                immigrant = edited & (since >= config.restart_after)
                codes = np.where(immigrant, PROCESSES.index("random"), process)
                since[immigrant] = 0
            apply_edits(net, np.flatnonzero(edited), codes, rng, bias, config.n_nodes,
                        config.n_edits)
        weight = np.where(t < switch, 0.0,
                          config.follow_weight if follow_weight is None else follow_weight)
        f = run_test(env, net, config.test_steps, config.unscored_steps, weight,
                     config.fitness_lag)
        if config.confirm > 1:  # a win earns more tests; the mean over ``confirm`` decides
            n_now = np.where(pending, tried + 1, 1)
            total = np.where(pending, total + f, f)
            score = total / n_now
            ahead = ~again & (score > champ_fit)
            better = ahead & (n_now >= config.confirm)
            trial = ahead & ~better
            tried = np.where(trial, n_now, 0)
        else:
            n_now = np.ones(r, np.int64)
            score, better, trial = f, ~again & (f > champ_fit), np.zeros(r, bool)
        if mean:
            fresh = again & (switch == t)  # a new fitness scale: the mean starts again
            start = n_now  # a confirmed winner: its tests
            n_evals = np.where(better | fresh, np.where(better, start, 1),
                               np.where(again, n_evals + 1, n_evals))
            old = np.where(np.isfinite(champ_fit), champ_fit, f)
            combined = old + (f - old) / np.maximum(n_evals, 1)
            champ_fit = np.where(better | fresh, score, np.where(again, combined, champ_fit))
        else:
            champ_fit = np.where(better | again, score, champ_fit)
        champion.assign(np.flatnonzero(better | again), net)
        net.assign(np.flatnonzero(~(better | again | trial)), champion)
        since = np.where(better, 0, since + 1)
        stale = np.where(better, 0, stale + 1)
        fitness[:, t], champ_hist[:, t] = f, champ_fit
        reevaluated[:, t], accepted[:, t], sizes[:, t] = again, better & ~rerun, champion.n_nodes
        if config.rerun_winner and config.confirm == 1:  # every win (a re-run's too) is run
            rerun = better  # again before any edit (confirm: the confirming test was it)
        if archive is not None:
            back = archive.update(t, champion, champ_fit, n_evals, f, better, again, n_now,
                                  score, judge)
            if back.any():  # the search goes on from the elite (a clone, its state); a
                # challenger racing the fallen record is dropped
                rows = np.flatnonzero(back)
                champion.assign(rows, archive.elite)
                net.assign(rows, champion)
                champ_fit[back], n_evals[back] = archive.record[back], archive.n_evals[back]
                rerun &= ~back
                tried[back] = 0
                since[back] = 0
            champ_hist[:, t] = champ_fit
    if archive is None:
        return AdaptationResult(fitness, champ_hist, reevaluated, accepted, sizes, champion,
                                n_resets=n_resets if config.reset_after > 0 else None)
    res = archive.result(fitness, champ_hist, reevaluated, accepted, sizes, champion,
                         champ_fit, race)
    res.n_resets = n_resets if config.reset_after > 0 else None
    return res


class _Archive:
    """The elitist archive of :func:`adapt` (one elite per robot, see the module doc)."""

    def __init__(self, champion: Networks, config: AdaptationConfig) -> None:
        r = champion.n_robots
        self.config = config
        self.elite = champion.copy()
        self.score = np.full(r, -np.inf)  # the elite's score (-inf: none yet)
        self.record = np.full(r, -np.inf)  # its recorded fitness (restored on a fallback)
        self.n_evals = np.zeros(r, np.int64)  # its evaluations (restored too)
        self.e_sum, self.e_cnt = np.zeros(r), np.zeros(r)  # its score's sum and count
        self.is_champ = np.zeros(r, bool)  # the elite is the current champion
        self.c_sum, self.c_cnt = np.zeros(r), np.zeros(r)  # the champion's score's terms
        self.n_fallbacks = np.zeros(r, np.int64)
        self.judged = 0
        # The final race's top k: one entry per champion judged (network, state, score,
        # record), ``slot`` the entry of the current champion (-1: none yet).
        k = config.race_top if config.race_tests > 0 else 0
        self.pool = [champion.copy() for _ in range(k)]
        self.pool_score = np.full((r, k), -np.inf)
        self.pool_record = np.full((r, k), -np.inf)
        self.slot = np.full(r, -1, np.int64)

    def drop_champion(self, rows: np.ndarray) -> None:
        """The champions of ``rows`` are gone (a reset): what the archive holds stays."""
        self.is_champ &= ~rows
        self.c_sum[rows], self.c_cnt[rows] = 0.0, 0.0
        self.slot[rows] = -1

    def _pool_update(self, champion: Networks, mean: np.ndarray, scored: np.ndarray,
                     champ_fit: np.ndarray) -> None:
        """The current champion's entry follows it; a champion judged better than the
        worst entry takes its place."""
        worst = np.argmin(self.pool_score, axis=1)
        rows = np.arange(len(mean))
        take = scored & (self.slot < 0) & (mean > self.pool_score[rows, worst])
        self.slot = np.where(take, worst, self.slot)
        keep = scored & (self.slot >= 0)
        for j, entry in enumerate(self.pool):
            sel = keep & (self.slot == j)
            if sel.any():
                entry.assign(np.flatnonzero(sel), champion)
                self.pool_score[sel, j], self.pool_record[sel, j] = mean[sel], champ_fit[sel]

    def update(self, t: int, champion: Networks, champ_fit: np.ndarray, n_evals: np.ndarray,
               f: np.ndarray, better: np.ndarray, again: np.ndarray, n_now: np.ndarray,
               score: np.ndarray,
               judge: Callable[[Networks, int], np.ndarray] | None) -> np.ndarray:
        """After test t: the champion's score, the archive, and the robots that fall back."""
        cfg = self.config
        self.is_champ &= ~better  # a new champion: the elite (if it was the old) stays apart
        self.slot[better] = -1  # and its race entry too
        if cfg.archive == "mean":
            self.c_sum = np.where(better, score * n_now, self.c_sum + np.where(again, f, 0.0))
            self.c_cnt = np.where(better, n_now, self.c_cnt + again)
            scored = self.c_cnt >= cfg.archive_min_evals
        else:
            self.c_sum = np.where(better, 0.0, self.c_sum)
            self.c_cnt = np.where(better, 0.0, self.c_cnt)
            if (t + 1) % cfg.archive_every and t + 1 < cfg.n_tests:
                return np.zeros_like(better)
            judged = np.asarray(judge(champion, t), np.float64)
            self.judged += cfg.archive_tests * champion.n_robots
            self.c_sum += cfg.archive_tests * judged
            self.c_cnt += cfg.archive_tests
            scored = self.c_cnt >= cfg.archive_tests * cfg.archive_min_judged
        mean = np.where(scored, self.c_sum / np.maximum(self.c_cnt, 1), -np.inf)
        if self.pool:
            self._pool_update(champion, mean, scored, champ_fit)
        enter = scored & ~self.is_champ & (mean > self.score)
        self.is_champ |= enter
        keep = self.is_champ  # the elite is the champion: its score and state follow it
        rows = np.flatnonzero(keep)
        self.elite.assign(rows, champion)
        self.score[keep], self.record[keep] = mean[keep], champ_fit[keep]
        self.n_evals[keep] = n_evals[keep]
        self.e_sum[keep], self.e_cnt[keep] = self.c_sum[keep], self.c_cnt[keep]
        if cfg.fallback < 0.0:
            return np.zeros_like(better)
        back = (~self.is_champ & np.isfinite(self.score) & scored
                & (mean < self.score - cfg.fallback))
        self.is_champ |= back
        self.c_sum[back], self.c_cnt[back] = self.e_sum[back], self.e_cnt[back]
        self.n_fallbacks += back
        return back

    def result(self, fitness: np.ndarray, champ_hist: np.ndarray, reevaluated: np.ndarray,
               accepted: np.ndarray, sizes: np.ndarray, champion: Networks,
               champ_fit: np.ndarray,
               race: Callable[[Networks, int], np.ndarray] | None = None) -> AdaptationResult:
        """The result with the elite reported (the last champion where none was scored), or
        with a race, the entry of the archive's top k with the best race mean."""
        none = ~np.isfinite(self.score)
        reported = self.elite.copy()
        reported.assign(np.flatnonzero(none), champion)
        record = np.where(none | self.is_champ, champ_fit, self.record)
        score = np.where(none, np.nan, self.score)
        extra: dict = {}
        if self.pool:
            present = np.isfinite(self.pool_score)  # (R, k) entries to race
            each = self.config.race_tests // self.config.race_top
            means = np.full(present.shape, -np.inf)
            for j, entry in enumerate(self.pool):
                if present[:, j].any():
                    means[:, j] = np.where(present[:, j],
                                           np.asarray(race(entry, j), np.float64), -np.inf)
            best = np.argmax(means, axis=1)
            raced = present.any(axis=1)
            for j, entry in enumerate(self.pool):
                reported.assign(np.flatnonzero(raced & (best == j)), entry)
            rows = np.arange(len(best))
            record = np.where(raced, self.pool_record[rows, best], record)
            score = np.where(raced, self.pool_score[rows, best], score)
            extra = {"race_tests": each * present.sum(axis=1),
                     "race_score": np.where(raced, means[rows, best], np.nan),
                     "n_raced": present.sum(axis=1)}
        return AdaptationResult(
            fitness, champ_hist, reevaluated, accepted, sizes, reported,
            last_champion=champion.copy(), reported_record=record, archive_score=score,
            n_fallbacks=self.n_fallbacks.copy(), judged_tests=self.judged, **extra)
