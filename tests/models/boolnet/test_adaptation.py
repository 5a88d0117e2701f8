import numpy as np
import pytest

from pipeline.models.boolnet import PROCESSES, AdaptationConfig, adapt, random_networks
from pipeline.models.boolnet.adaptation import step_fitness


class NoisyWorld:
    """A world without geometry: random sensor bits, random proximity; fitness then depends
    only on how often a network switches both wheels on, plus the noise of the draws."""

    def __init__(self, n: int, seed: int) -> None:
        self.rng, self.n = np.random.default_rng(seed), n

    def sense(self):
        return (self.rng.integers(0, 2, (self.n, 6), dtype=np.uint8),
                self.rng.random(self.n) * 0.5)

    def act(self, wheels):
        assert wheels.shape == (self.n, 2)


def _run(reevaluate: float, seed: int = 0):
    r = 60
    rng = np.random.default_rng(seed)
    process = np.arange(r) % len(PROCESSES)
    bias = np.full(r, 0.79)
    net = random_networks(rng, r, 12, bias, capacity=12 + 15)
    config = AdaptationConfig(n_tests=15, test_steps=40, reevaluate=reevaluate, n_nodes=12)
    return net, adapt(NoisyWorld(r, seed), net, process, bias, config, rng)


def test_step_fitness_formula():
    pmax = np.array([0.0, 0.5, 0.2, 0.0])
    wheels = np.array([[1, 1], [1, 1], [1, 0], [0, 0]], np.uint8)
    np.testing.assert_allclose(step_fitness(pmax, wheels), [1.0, 0.5, 0.0, 0.0])
    np.testing.assert_allclose(step_fitness(np.array([0.0]), np.array([[0.5, 0.25]])),
                               [(1 - 0.5) * 0.375])


def test_champion_is_kept_only_when_strictly_better():
    net, res = _run(0.0)
    assert not res.reevaluated.any()
    np.testing.assert_array_equal(res.champion_fitness, np.maximum.accumulate(res.fitness, 1))
    prev = res.champion_fitness[:, :-1]
    np.testing.assert_array_equal(res.accepted[:, 1:], res.fitness[:, 1:] > prev)
    # A tie is not an improvement.
    ties = res.fitness[:, 1:] == prev
    assert not (res.accepted[:, 1:] & ties).any()


def test_rejected_challenger_becomes_a_clone_of_the_champion_with_its_state():
    net, res = _run(0.0)
    for name, value in res.champion.to_arrays().items():
        np.testing.assert_array_equal(getattr(net, name), value, err_msg=name)


def test_reevaluation_replaces_the_champion_fitness():
    _, res = _run(0.2, seed=1)
    share = res.reevaluated[:, 1:].mean()
    assert 0.1 < share < 0.3
    again = res.reevaluated
    np.testing.assert_array_equal(res.champion_fitness[again], res.fitness[again])
    assert not res.accepted[again].any()
    # Re-evaluation can lower a record: the champion's fitness is no longer monotone.
    assert (np.diff(res.champion_fitness, axis=1) < 0).any()


def test_incremental_runs_grow_and_others_keep_their_size():
    _, res = _run(0.0)
    process = np.arange(60) % len(PROCESSES)
    inc = process == PROCESSES.index("incremental")
    assert (res.n_nodes[~inc] == 12).all()
    assert (np.diff(res.n_nodes[inc], axis=1) >= 0).all()


def test_same_seed_same_run():
    _, a = _run(0.2, seed=4)
    _, b = _run(0.2, seed=4)
    np.testing.assert_array_equal(a.fitness, b.fitness)


class FollowWorld(NoisyWorld):
    """NoisyWorld with a following term that is 1 on every other step."""

    def __init__(self, n: int, seed: int) -> None:
        super().__init__(n, seed)
        self.k = 0

    def sense(self):
        self.k += 1
        return super().sense()

    def on_target(self):
        return np.full(self.n, float(self.k % 2))


def test_following_weights_the_two_terms_and_incremental_switches_with_a_rerun():
    from pipeline.models.boolnet.adaptation import run_test

    r = 8
    net = random_networks(np.random.default_rng(0), r, 12, 0.79, capacity=20)
    avoid = run_test(NoisyWorld(r, 5), net.copy(), 41)
    follow = run_test(FollowWorld(r, 5), net.copy(), 41, follow_weight=2 / 3)
    # 40 scored steps (1 unscored), F2 = 1 on the 20 odd-numbered of steps 2..41.
    np.testing.assert_allclose(follow, avoid / 3 + 2 / 3 * 0.5)
    process = np.full(r, 0)
    config = AdaptationConfig(n_tests=6, test_steps=20, n_nodes=12, follow_weight=2 / 3)
    res = adapt(FollowWorld(r, 1), net, process, np.full(r, 0.79), config,
                np.random.default_rng(2), avoid_only=np.array([3] * 4 + [0] * 4))
    assert res.reevaluated[:4, 3].all() and not res.reevaluated[4:].any()
    assert not res.reevaluated[:, :3].any()


def test_rerun_winner_runs_a_new_champion_again_unedited_and_keeps_the_larger_score():
    r = 60
    rng = np.random.default_rng(7)
    process = np.full(r, PROCESSES.index("input_rewiring"))
    bias = np.full(r, 0.79)
    net = random_networks(rng, r, 12, bias)
    config = AdaptationConfig(n_tests=15, test_steps=40, n_nodes=12, rerun_winner=True,
                              unscored_steps=0)
    res = adapt(NoisyWorld(r, 7), net, process, bias, config, rng)
    np.testing.assert_array_equal(res.champion_fitness, np.maximum.accumulate(res.fitness, 1))
    won = res.fitness[:, 1:] > res.champion_fitness[:, :-1]  # the record rose at test t
    after_win = np.zeros_like(won)
    after_win[:, 1:] = won[:, :-1]
    after_win[:, 0] = True  # test 0 always sets the first record: test 1 is a re-run
    # A record raised by a re-run is not a new challenger's win.
    assert not (res.accepted[:, 1:] & after_win).any()
    assert (res.accepted[:, 1:] == (won & ~after_win)).all()
    assert (won & after_win).any()  # re-runs do raise some records


def test_mean_reevaluation_keeps_the_mean_of_the_champions_evaluations():
    r = 60
    rng = np.random.default_rng(3)
    process = np.full(r, PROCESSES.index("input_rewiring"))
    bias = np.full(r, 0.79)
    net = random_networks(rng, r, 12, bias)
    config = AdaptationConfig(n_tests=25, test_steps=40, n_nodes=12, reevaluate=0.3,
                              rerun_winner=True, combine="mean", unscored_steps=0)
    res = adapt(NoisyWorld(r, 3), net, process, bias, config, rng)
    for i in range(r):  # replay the record from the test scores and the flags
        evals: list[float] = []
        for t in range(config.n_tests):
            if res.accepted[i, t] or t == 0:
                evals = [res.fitness[i, t]]  # a new champion: its winning test
            elif res.reevaluated[i, t]:
                evals.append(res.fitness[i, t])
            else:  # a rejected challenger: no higher than the record
                assert res.fitness[i, t] <= res.champion_fitness[i, t - 1]
            np.testing.assert_allclose(res.champion_fitness[i, t], np.mean(evals), rtol=1e-12)
    # a new winner's re-run is one of its evaluations, not a second win
    won = res.accepted[:, :-1]
    assert res.reevaluated[:, 1:][won].all()
    # one bad evaluation no longer sets the record to that score
    lowered = res.reevaluated & (res.fitness < np.roll(res.champion_fitness, 1, axis=1))
    lowered[:, 0] = False
    assert lowered.any() and (res.champion_fitness[lowered] > res.fitness[lowered]).all()


def test_fitness_lag_scores_the_readings_with_the_previous_wheels():
    from pipeline.models.boolnet.adaptation import run_test
    from pipeline.models.boolnet.network import step

    r, n_steps = 40, 30
    net = random_networks(np.random.default_rng(4), r, 12, np.full(r, 0.5))
    rows = np.arange(r)[:, None]
    expect_now, expect_lag = np.zeros(r), np.zeros(r)
    replay, world = net.copy(), NoisyWorld(r, 5)
    for _ in range(n_steps):  # the same draws as run_test makes
        bits, pmax = world.sense()
        before = replay.state[rows, replay.output_nodes].copy()
        wheels = step(replay, bits)
        expect_now += step_fitness(pmax, wheels)
        expect_lag += step_fitness(pmax, before)
    lagged = run_test(NoisyWorld(r, 5), net.copy(), n_steps, 0, lag=True)
    plain = run_test(NoisyWorld(r, 5), net.copy(), n_steps, 0)
    np.testing.assert_allclose(lagged, expect_lag / n_steps, rtol=1e-12)
    np.testing.assert_allclose(plain, expect_now / n_steps, rtol=1e-12)
    assert not np.allclose(lagged, plain)


def _replay_confirm(res, combine: str, n: int) -> tuple[int, int]:
    """Replay the confirm rule (n tests) from the test scores and re-evaluation flags; the
    record and the accepted flags must match. Returns (confirmed wins, challengers that won a
    first test and then lost the mean)."""
    confirmed = lost = 0
    for i in range(res.fitness.shape[0]):
        record, scores, evals = -np.inf, [], []
        for t, f in enumerate(res.fitness[i]):
            accepted = False
            if res.reevaluated[i, t]:
                assert not scores  # a challenger being confirmed is never swapped out
                evals.append(f)
                record = float(np.mean(evals)) if combine == "mean" else f
            elif np.mean(scores + [f]) > record:  # ahead: confirmed after n tests
                scores.append(f)
                if len(scores) == n:
                    record, evals, scores, accepted = float(np.mean(scores)), scores, [], True
                    confirmed += 1
            else:
                lost += len(scores) > 0
                scores = []
            assert res.accepted[i, t] == accepted, (i, t)
            np.testing.assert_allclose(res.champion_fitness[i, t], record, rtol=1e-12)
    return confirmed, lost


def test_confirm_keeps_a_challenger_only_when_its_mean_stays_ahead_over_n_tests():
    r = 60
    for combine, seed, n in (("replace", 11, 2), ("mean", 12, 2), ("mean", 13, 3)):
        rng = np.random.default_rng(seed)
        process = np.full(r, PROCESSES.index("input_rewiring"))
        bias = np.full(r, 0.79)
        net = random_networks(rng, r, 12, bias)
        config = AdaptationConfig(n_tests=30, test_steps=40, n_nodes=12, reevaluate=0.2,
                                  rerun_winner=True, combine=combine, unscored_steps=0,
                                  confirm=n)
        res = adapt(NoisyWorld(r, seed), net, process, bias, config, rng)
        confirmed, lost = _replay_confirm(res, combine, n)
        assert confirmed > r and lost > r // 2  # both outcomes happen, often
        # no network holds the title on fewer than n tests: not even the first one
        assert not res.accepted[:, :n - 1].any() and res.accepted[:, n - 1].all()


class BlindingWorld:
    """Every sensor saturated: every step scores 0, so no challenger ever beats the first
    record. It watches the network under test (``net``, changed in place by adapt) and keeps,
    per test, whether its truth tables differ from the first network's."""

    def __init__(self, net, n_steps: int) -> None:
        self.net, self.n_steps, self.k = net, n_steps, 0
        self.first = net.tables.copy()
        self.changed: list[np.ndarray] = []

    def sense(self):
        if self.k % self.n_steps == 0:
            self.changed.append((self.net.tables != self.first).any(axis=(1, 2)))
        self.k += 1
        r = self.net.n_robots
        return np.ones((r, 6), np.uint8), np.ones(r)

    def act(self, wheels):
        pass


def adapt_blind(seed: int, r: int, n_tests: int, steps: int, **options):
    """Input rewiring (it never touches the truth tables) of r 12-node networks in the
    BlindingWorld; returns the world (which tests ran changed tables) and the result."""
    rng = np.random.default_rng(seed)
    process = np.full(r, PROCESSES.index("input_rewiring"))
    bias = np.full(r, 0.5)
    net = random_networks(rng, r, 12, bias)
    world = BlindingWorld(net, steps)
    config = AdaptationConfig(n_tests=n_tests, test_steps=steps, n_nodes=12, unscored_steps=0,
                              **options)
    return world, adapt(world, net, process, bias, config, rng)


def test_restart_after_sends_a_random_challenger_every_r_tests_without_a_win():
    r, n_tests, steps = 8, 14, 3
    for restart_after in (0, 4):
        world, res = adapt_blind(5, r, n_tests, steps, restart_after=restart_after)
        assert res.accepted[:, 0].all() and not res.accepted[:, 1:].any()
        changed = np.array(world.changed).T  # (R, n_tests): a new random network ran
        expected = np.zeros(n_tests, bool)
        if restart_after:  # the record was set at test 0: tests 5, 9, 13 are immigrants
            expected[restart_after + 1::restart_after] = True
        assert (changed == expected).all()
        # a rejected immigrant leaves the champion untouched
        np.testing.assert_array_equal(res.champion.tables, world.first)


def _archive_run(seed: int, **archive):
    r = 40
    rng = np.random.default_rng(seed)
    process = np.full(r, PROCESSES.index("bit_flip"))
    bias = np.full(r, 0.79)
    net = random_networks(rng, r, 12, bias)
    config = AdaptationConfig(n_tests=40, test_steps=30, n_nodes=12, reevaluate=0.2,
                              combine="mean", unscored_steps=0, confirm=2, **archive)
    calls = []

    def judge(champion, t):  # a deterministic judge: how many truth-table bits are on
        value = champion.tables.mean(axis=(1, 2))
        calls.append((t, value.copy(), champion.copy()))
        return value

    res = adapt(NoisyWorld(r, seed), net, process, bias, config, rng, judge=judge)
    return res, calls


def _same_network(a, b) -> np.ndarray:
    """(R,) rows where two batches hold the same network (wiring, functions, coupling)."""
    names = ("inputs", "tables", "hidden", "input_nodes", "output_nodes")
    return np.all([(getattr(a, n) == getattr(b, n)).reshape(a.n_robots, -1).all(axis=1)
                   for n in names], axis=0)


def test_an_archive_without_fallback_leaves_the_search_unchanged():
    plain, _ = _archive_run(21)
    for archive in (dict(archive="mean", archive_min_evals=3),
                    dict(archive="remeasure", archive_every=7)):
        res, _ = _archive_run(21, **archive)
        for name in ("fitness", "champion_fitness", "accepted", "reevaluated"):
            np.testing.assert_array_equal(getattr(res, name), getattr(plain, name))
        assert _same_network(res.last_champion, plain.champion).all()
        assert res.n_fallbacks.sum() == 0
    assert plain.last_champion is None and plain.archive_score is None


def test_mean_archive_keeps_the_champion_with_the_best_mean_over_enough_evaluations():
    m = 4
    res, _ = _archive_run(22, archive="mean", archive_min_evals=m)
    moved = 0
    for i in range(res.fitness.shape[0]):  # replay: a stint = one champion's evaluations
        evals, best, best_stint, stint, elite_is_current = [], -np.inf, -1, -1, False
        for t, f in enumerate(res.fitness[i]):
            if res.reevaluated[i, t]:
                evals.append(f)
            elif res.accepted[i, t]:  # its two confirming tests (confirm = 2)
                evals, stint, elite_is_current = list(res.fitness[i, t - 1:t + 1]), stint + 1, False
            if res.accepted[i, t] or res.reevaluated[i, t]:
                mean = float(np.mean(evals)) if evals else -np.inf
                if elite_is_current:
                    best = mean
                elif len(evals) >= m and mean > best:
                    best, best_stint, elite_is_current = mean, stint, True
        np.testing.assert_allclose(res.archive_score[i], best if best_stint >= 0 else np.nan)
        moved += best_stint >= 0 and not elite_is_current
    assert moved > 3  # runs whose reported champion is not the last one
    kept = ~np.isnan(res.archive_score)
    # the reported record is the archived network's mean: an honest score, never one test
    np.testing.assert_allclose(res.reported_record[kept], res.archive_score[kept])
    assert (res.archive_score[kept] <= res.fitness[kept].max(axis=1)).all()
    last = _same_network(res.champion, res.last_champion)
    assert (~last).sum() == moved


def test_remeasure_archive_reports_the_best_judged_champion_and_counts_its_tests():
    res, calls = _archive_run(23, archive="remeasure", archive_every=6, archive_tests=2)
    assert [t for t, _, _ in calls] == [5, 11, 17, 23, 29, 35, 39]  # and after the last test
    assert res.judged_tests == 2 * 40 * len(calls)
    values = np.array([v for _, v, _ in calls])  # (judgements, R): deterministic scores
    # every judged champion is scored by its judgements; the archive holds the best of them
    np.testing.assert_allclose(res.archive_score, values.max(axis=0))
    np.testing.assert_allclose(res.champion.tables.mean(axis=(1, 2)), values.max(axis=0))
    assert (values.max(axis=0) > values[-1]).sum() > 3  # often not the last champion


def test_fallback_hands_the_run_back_to_the_archived_network():
    res, calls = _archive_run(24, archive="remeasure", archive_every=4, archive_tests=1,
                              fallback=0.0)
    assert res.n_fallbacks.sum() > 5
    values = np.array([v for _, v, _ in calls])
    times = [t for t, _, _ in calls]
    for k in range(1, len(calls)):  # no new champion since the last judgement: the champion
        quiet = ~res.accepted[:, times[k - 1] + 1:times[k] + 1].any(axis=1)  # is the elite
        np.testing.assert_allclose(values[k, quiet], values[:k, quiet].max(axis=0))
    with_fallback = _same_network(res.champion, res.last_champion)
    assert with_fallback.mean() > 0.5  # the search mostly ends on the elite it went back to


def test_remeasure_archive_can_ask_for_several_judgements_first():
    res, calls = _archive_run(25, archive="remeasure", archive_every=3, archive_tests=1,
                              archive_min_judged=2)
    times = [t for t, _, _ in calls]
    values = np.array([v for _, v, _ in calls])
    expected = np.full(values.shape[1], -np.inf)
    run = np.zeros(values.shape[1], np.int64)  # judgements of the current champion so far
    for k, t in enumerate(times):
        new = res.accepted[:, (times[k - 1] + 1 if k else 0):t + 1].any(axis=1)
        run = np.where(new, 1, run + 1)
        expected = np.where(run >= 2, np.maximum(expected, values[k]), expected)
    assert np.isnan(res.archive_score).sum() == np.isinf(expected).sum()
    assert (values.max(axis=0) > expected).sum() > 3  # champions judged once are left out
    kept = np.isfinite(expected)
    np.testing.assert_allclose(res.archive_score[kept], expected[kept])
    np.testing.assert_allclose(res.champion.tables.mean(axis=(1, 2))[kept], expected[kept])


def test_race_reports_the_best_of_the_judged_top_k_by_its_fresh_tests():
    k, each = 3, 2
    plain, _ = _archive_run(26, archive="remeasure", archive_every=4, archive_tests=1)
    raced = []

    def race(entries, j):  # deterministic, and not the judge's order: the first bits
        value = entries.tables[:, :, 0].mean(axis=1)
        raced.append((j, value.copy()))
        return value

    r = 40
    rng = np.random.default_rng(26)
    process, bias = np.full(r, PROCESSES.index("bit_flip")), np.full(r, 0.79)
    net = random_networks(rng, r, 12, bias)
    config = AdaptationConfig(n_tests=40, test_steps=30, n_nodes=12, reevaluate=0.2,
                              combine="mean", unscored_steps=0, confirm=2,
                              archive="remeasure", archive_every=4, archive_tests=1,
                              race_tests=k * each, race_top=k)
    calls = []

    def judge(champion, t):
        calls.append((t, champion.copy()))
        return champion.tables.mean(axis=(1, 2))

    res = adapt(NoisyWorld(r, 26), net, process, bias, config, rng, judge=judge, race=race)
    for name in ("fitness", "champion_fitness", "accepted"):  # the race leaves the search
        np.testing.assert_array_equal(getattr(res, name), getattr(plain, name))
    assert [j for j, _ in raced] == list(range(k))
    times = [t for t, _ in calls]
    # replay: one entry per champion (its judged score and race value), the k best judged
    for i in range(r):
        pool: dict[int, tuple[float, float]] = {}
        stint = 0
        for c, (t, champ) in enumerate(calls):
            start = times[c - 1] + 1 if c else 0
            stint += int(res.accepted[i, start:t + 1].any())
            score = float(champ.tables[i].mean())
            value = float(champ.tables[i, :, 0].mean())
            if stint in pool or len(pool) < k:
                pool[stint] = (score, value)
            else:
                worst = min(pool, key=lambda s: pool[s][0])
                if score > pool[worst][0]:
                    del pool[worst]
                    pool[stint] = (score, value)
        best = max(v for _, v in pool.values())
        assert res.n_raced[i] == len(pool) and res.race_tests[i] == each * len(pool)
        np.testing.assert_allclose(res.race_score[i], best)
        np.testing.assert_allclose(res.champion.tables[i, :, 0].mean(), best)
        assert np.isclose(res.archive_score[i], [s for s, v in pool.values() if v == best]).any()
    # the race often reports another champion than the elite judged best
    assert (~_same_network(res.champion, plain.champion)).sum() > 3
    with pytest.raises(ValueError, match="race"):
        AdaptationConfig(race_tests=4, race_top=2)  # needs the judged archive


def test_reset_starts_the_search_again_from_a_random_network_below_a_level():
    r, n_tests, steps = 8, 14, 3
    # BlindingWorld: every test scores 0, so the first record (0) is never beaten
    for confirm, reset_below, resets in ((1, 0.5, [5, 10]), (2, 0.5, [6, 12]),
                                         (1, 0.0, [])):
        world, res = adapt_blind(7, r, n_tests, steps, confirm=confirm, reset_after=4,
                                 reset_below=reset_below)
        changed = np.array(world.changed).T  # (R, n_tests): the tables are not the first
        first_new = resets[0] if resets else n_tests
        assert not changed[:, :first_new].any() and changed[:, first_new:].all()
        assert (res.n_resets == len(resets)).all()
        # a reset network has no record: it is kept once its first `confirm` tests ran
        kept = [confirm - 1] + [t + confirm - 1 for t in resets]
        expected = np.zeros(n_tests, bool)
        expected[kept] = True
        assert (res.accepted == expected).all()
    with pytest.raises(ValueError, match="reset_after"):
        AdaptationConfig(reset_after=-1)
