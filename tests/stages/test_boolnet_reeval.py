import numpy as np
import pytest

from pipeline.params import ParamsError, build
from stages.boolnet_reeval import Params, make_jobs


def _params(**kw) -> Params:
    base = dict(n_runs=3, n_tests=2, test_steps=20, n_nodes=100, remeasure_tests=1,
                scheduler="serial")
    return build(Params, {**base, **kw}, "boolnet_reeval")


def test_protocol_jobs_are_braccini_sized_at_full_preset():
    jobs = make_jobs(_params())
    assert [(j.reevaluate, len(j.processes), j.n_nodes) for j in jobs] == [(0.0, 3, 100),
                                                                         (0.2, 3, 100)]
    assert {b for j in jobs for b in j.biases} == {0.79}
    full = make_jobs(_params(preset="full", n_chunks=4))
    assert len(full) == 8 and sum(len(j.processes) for j in full) == 200
    assert all(j.n_tests == 1200 for j in full)


def test_protocol_needs_a_remeasurement():
    with pytest.raises(ParamsError, match="remeasure_tests"):
        _params(remeasure_tests=0)


def test_stage_keeps_recorded_and_remeasured_per_run_without_the_test_lists():
    from stages.boolnet_reeval import run

    out = run({}, _params(n_tests=20))["boolnet_reeval"]
    assert set(out["summary"]["headline"]) == {"reeval_0", "reeval_0.2"}
    for r in out["robots"]:
        assert "fitness" not in r and len(r["champion_every_10"]) == 2
        assert r["recorded"] == r["champion_every_10"][-1] and 0 <= r["remeasured"] <= 1
        if r["reevaluate"] == 0.0:
            assert r["recorded"] == r["best"]  # the published rule keeps the best test


def test_traced_test_classifies_every_champion():
    from pipeline.evaluation.boolnet_behaviour import KINDS
    from stages.boolnet_reeval import run

    out = run({}, _params(reevaluate=[0.2]))["boolnet_reeval"]
    shares = out["summary"]["behaviour"]["reeval_0.2"]
    assert set(shares) == set(KINDS) and abs(sum(shares.values()) - 1.0) < 1e-12
    for r in out["robots"]:
        b = r["behaviour"]
        assert b["kind"] in KINDS
        assert abs(b["both_on"] + b["one_on"] + b["stopped"] - 1.0) < 1e-9
        assert (b["kind"] == "avoids") == (b["fitness"] >= 0.7)


def test_protocol_runs_braccini_coupling_and_the_thesis_one_on_request():
    jobs = make_jobs(_params())
    j = jobs[0]
    assert (j.block, j.n_inputs, j.speed, j.noise, j.arena, j.processes[0]) == (
        1, 24, 0.05, 0.01, "arena_braccini", "input_remap")
    assert j.saturate == 0.9 and j.unscored_steps == 0 and j.rerun_winner
    env = j.environment(j.arena, 1)
    assert env.sense()[0].shape == (3, 24)
    thesis = make_jobs(_params(processes=["input_rewiring"], block=4, speed=0.15, noise=0.03,
                               arena="arena_thesis", saturate=1.0, unscored_steps=1,
                               rerun_winner=False))[0]
    assert thesis.n_inputs == 6 and thesis.environment(thesis.arena, 1).sense()[0].shape == (3, 6)
    with pytest.raises(ParamsError, match="block"):
        _params(block=5)
    with pytest.raises(ParamsError, match="saturate"):
        _params(saturate=0.0)


def test_recovery_steps_go_unscored_only_with_reevaluation():
    plain, reeval = make_jobs(_params(recovery_steps=5, unscored_steps=1))
    assert (plain.reevaluate, plain.unscored_steps) == (0.0, 1)
    assert (reeval.reevaluate, reeval.unscored_steps) == (0.2, 6)
    with pytest.raises(ParamsError, match="recovery_steps"):
        _params(recovery_steps=20)  # the whole 20-step test


def test_spread_between_fresh_tests_is_kept_when_there_are_two():
    from pipeline.viz.boolnet_reeval_report import fragment
    from stages.boolnet_reeval import run

    one = run({}, _params(reevaluate=[0.0]))["boolnet_reeval"]
    assert all(r["remeasured_spread"] is None for r in one["robots"])
    assert one["summary"]["remeasured_spread_median"] == {"reeval_0": None}
    two = run({}, _params(reevaluate=[0.0], remeasure_tests=2))["boolnet_reeval"]
    spreads = [r["remeasured_spread"] for r in two["robots"]]
    assert all(0.0 <= s <= 0.5 for s in spreads)
    assert two["summary"]["remeasured_spread_median"]["reeval_0"] == sorted(spreads)[1]
    assert "Median spread" in fragment(two) and "Median spread" not in fragment(one)


def test_variants_reach_the_jobs_and_the_remeasurement_is_the_same_for_all():
    from pipeline.evaluation.boolnet_runs import initial_networks

    plain = make_jobs(_params(recovery_steps=5))[1]
    variant = make_jobs(_params(recovery_steps=5, collision="slide", friction=0.07,
                                combine="mean", fitness_lag=True, zero_state=True,
                                confirm=3, restart_after=40))[1]
    assert (plain.combine, plain.fitness_lag, plain.zero_state, plain.friction,
            plain.confirm, plain.restart_after) == ("replace", False, False, 0.0, 1, 0)
    assert (variant.combine, variant.fitness_lag, variant.zero_state, variant.friction,
            variant.confirm, variant.restart_after) == ("mean", True, True, 0.07, 3, 40)
    # recovery steps go unscored in adaptation only; the fresh tests score every step
    assert variant.unscored_steps == 5 and variant.remeasure_unscored == 0
    assert variant.environment(variant.arena, 1).sim.friction == 0.07
    codes = np.zeros(3, np.int64)
    a = initial_networks(plain, codes, np.random.default_rng(1))
    b = initial_networks(variant, codes, np.random.default_rng(1))
    assert a.state.any() and not b.state.any()
    np.testing.assert_array_equal(a.tables, b.tables)
    for bad in (dict(combine="median"), dict(friction=-1.0), dict(restart_after=-1),
                dict(confirm=0)):
        with pytest.raises(ParamsError, match=next(iter(bad))):
            _params(**bad)


def test_mean_reevaluation_variant_runs_and_reports_its_settings():
    from stages.boolnet_reeval import run

    out = run({}, _params(n_tests=12, reevaluate=[0.2], combine="mean", fitness_lag=True,
                          zero_state=True, collision="slide", friction=0.07,
                          recovery_steps=4))["boolnet_reeval"]
    assert (out["combine"], out["fitness_lag"], out["zero_state"], out["friction"]) == (
        "mean", True, True, 0.07)
    for r in out["robots"]:
        assert 0 <= r["remeasured"] <= 1 and r["n_reevaluated"] >= 1


def test_variants_run_beside_the_settings_and_can_fill_the_goal_rows():
    from pipeline.viz.boolnet_reeval_report import fragment, reeval_metrics
    from stages.boolnet_reeval import run, setting_jobs

    variants = {"mean_rec": {"reevaluate": 0.2, "combine": "mean", "recovery_steps": 3},
                "friction": {"reevaluate": 0.0, "collision": "slide", "friction": 0.07}}
    p = _params(n_tests=6, variants=variants, goal_setting="mean_rec", ceiling_robots=2)
    named = setting_jobs(p)
    assert [n for n, _ in named] == ["reeval_0", "reeval_0.2", "mean_rec", "friction"]
    plain = make_jobs(_params(n_tests=6))  # the settings' jobs do not change beside variants
    assert [j for _, j in named[:2]] == plain
    mean_rec, fric = named[2][1], named[3][1]
    assert (mean_rec.combine, mean_rec.unscored_steps, mean_rec.reevaluate) == ("mean", 3, 0.2)
    assert (fric.collision, fric.friction, fric.unscored_steps) == ("slide", 0.07, 0)
    assert len({j.seed for _, j in named}) == 4
    out = run({}, p)["boolnet_reeval"]
    assert set(out["summary"]["headline"]) == {"reeval_0", "reeval_0.2"}
    v = out["summary"]["variants"]
    assert set(v) == set(variants) and all(x["n_runs"] == 3 for x in v.values())
    rows = [r for r in out["robots"] if r["setting"] == "mean_rec"]
    assert len(rows) == 3 and len(out["robots"]) == 12
    assert v["mean_rec"]["remeasured"]["median"] == np.median([r["remeasured"] for r in rows])
    m = reeval_metrics(out)
    assert m["remeasured/median_best"] == v["mean_rec"]["remeasured"]["median"]
    assert m["protocol/friction/remeasured_frac_ge_0_7"] == v["friction"]["remeasured"][
        "frac_ge_0_7"]
    from pipeline.viz.boolnet_reeval_report import record_after

    base = [r for r in out["robots"] if r["setting"] == "reeval_0.2"]
    assert record_after(out["robots"], 0.2, 10) is None  # 6 tests: no record at 10
    base_only = [{**r, "champion_every_10": [0.1, 0.2]} for r in base]
    mixed = base_only + [{**r, "champion_every_10": [0.9, 0.9]} for r in rows]
    assert record_after(mixed, 0.2, 20) == 0.2  # the variant's runs do not count
    html = fragment(out)
    assert "record = mean of its evaluations, 3 unscored recovery steps" in html
    assert "slide on contact, friction 0.07" in html
    top = out["summary"]["ceiling"]
    assert top["n_robots"] == 2 and 0 <= top["median_mean"] <= top["best_test"] <= 1
    assert "Yardstick: a hand-written reactive avoider" in html
    with pytest.raises(ParamsError, match="ceiling_robots"):
        _params(ceiling_robots=2, block=4)
    for bad in ({"x": {"combine": "mean"}}, {"x": {"reevaluate": 0.2, "speed": 1.0}},
                {"reeval_1": {"reevaluate": 0.2}}, {"x": {"reevaluate": 0.2,
                                                          "combine": "median"}}):
        with pytest.raises(ParamsError):
            _params(variants=bad)
    with pytest.raises(ParamsError, match="goal_setting"):
        _params(goal_setting="nothing")


def test_table_search_runs_on_the_goal_setting_and_fills_its_row_and_page():
    from pipeline.viz.boolnet_reeval_report import fragment, reeval_metrics
    from stages.boolnet_reeval import goal_job, run

    variants = {"slide": {"reevaluate": 0.2, "collision": "slide"}}
    p = _params(reevaluate=[0.0], variants=variants, goal_setting="slide",
                table_generations=2, table_robots=5 * 17, test_steps=60)
    assert goal_job(p).collision == "slide"
    out = run({}, p)["boolnet_reeval"]
    tables = out["summary"]["table_ceiling"]
    assert tables["block"] == 4 and tables["n_inputs"] == 6 and tables["test_steps"] == 60
    assert set(tables["lines"]) == {"random_a", "random_b", "reactive", "memory_reactive",
                                    "memory_random"}
    assert tables["robot_tests"] == 2 * 85
    m = reeval_metrics(out)
    assert m["table_ceiling/remeasured_median"] == tables["median_mean"]
    assert "Ceiling of the coupling" in fragment(out)
    assert "table_ceiling/remeasured_median" not in reeval_metrics(
        run({}, _params(reevaluate=[0.0]))["boolnet_reeval"])  # make all: not run
    with pytest.raises(ParamsError, match="table search"):
        _params(table_generations=1, table_block=2)


def test_archive_variants_report_the_archived_champion_beside_the_last_one():
    from pipeline.viz.boolnet_reeval_report import fragment
    from stages.boolnet_reeval import run, setting_jobs

    racing = {"reevaluate": 0.2, "combine": "mean", "confirm": 2}
    variants = {"racing": racing,
                "judged": {**racing, "archive": "remeasure", "archive_every": 3,
                           "archive_tests": 1, "remeasure_random": True},
                "elite": {**racing, "archive": "mean", "archive_min_evals": 2,
                          "fallback": 0.0}}
    p = _params(n_tests=9, reevaluate=[], variants=variants, goal_setting="judged")
    jobs = dict(setting_jobs(p))
    assert jobs["racing"].archive == "off" and jobs["racing"].fallback < 0
    assert (jobs["judged"].archive, jobs["judged"].archive_every,
            jobs["judged"].remeasure_random) == ("remeasure", 3, True)
    assert (jobs["elite"].archive_min_evals, jobs["elite"].fallback) == (2, 0.0)
    out = run({}, p)["boolnet_reeval"]
    v = out["summary"]["variants"]
    assert "remeasured_last" not in v["racing"] and "remeasured_random" not in v["racing"]
    assert v["judged"]["judged_tests_per_run"] == 3  # judged after tests 3, 6 and 9
    for name in ("judged", "elite"):
        rows = [r for r in out["robots"] if r["setting"] == name]
        assert all(0 <= r["remeasured_last"] <= 1 for r in rows)
        assert v[name]["recorded"]["median"] == np.median([r["recorded"] for r in rows])
    assert 0 <= v["judged"]["remeasured_random"]["median"] <= 1
    html = fragment(out)
    assert "an archive keeps the champion judged best on fresh tests, judged every 3" in html
    assert "back to the archived network when 0 below it" in html
    for bad in (dict(archive="best"), dict(fallback=0.1), dict(archive="mean",
                                                               archive_min_evals=0)):
        with pytest.raises(ParamsError, match="archive"):
            _params(**bad)


def test_race_and_reset_variants_keep_the_protocol_budget():
    import dataclasses

    from pipeline.evaluation.boolnet_runs import search_tests
    from stages.boolnet_reeval import run, setting_jobs

    judged = {"reevaluate": 0.2, "combine": "mean", "confirm": 2, "archive": "remeasure",
              "archive_every": 3, "archive_tests": 1}
    variants = {"judged": judged,
                "race": {**judged, "race_tests": 4, "race_top": 2, "within_budget": True,
                         "race_trial": 1, "paired_with": "judged"},
                "reset": {**judged, "reset_after": 2, "reset_below": 0.9}}
    p = _params(n_tests=20, reevaluate=[], variants=variants, goal_setting="race")
    jobs = dict(setting_jobs(p))
    assert (jobs["race"].race_tests, jobs["race"].race_top, jobs["race"].within_budget,
            jobs["race"].race_trial) == (4, 2, True, 1)
    assert (jobs["reset"].reset_after, jobs["reset"].reset_below) == (2, 0.9)
    assert jobs["race"].seed == jobs["judged"].seed != jobs["reset"].seed  # paired
    # 12 search tests + 4 judgements (after tests 3, 6, 9, 12) + 4 race tests = 20; 13 would
    # need 13 + 5 + 4; without within_budget the judge's 7 tests come on top of 20
    assert search_tests(jobs["race"]) == 12 and search_tests(jobs["reset"]) == 20
    full = dataclasses.replace(jobs["race"], n_tests=1200, archive_every=50, archive_tests=2,
                               race_tests=100)
    assert search_tests(full) == 1056  # 1,056 + 2 × 22 + 100 = 1,200
    out = run({}, p)["boolnet_reeval"]
    v = out["summary"]["variants"]
    assert v["race"]["robot_tests_max"] <= 20 and v["reset"]["robot_tests_max"] == 20 + 7
    race_rows = [r for r in out["robots"] if r["setting"] == "race"]
    for r in race_rows:
        assert len(r["champion_every_10"]) == 1  # 12 search tests
        assert r["robot_tests"] == 12 + 4 + r["race_tests"] and 1 <= r["n_raced"] <= 2
        assert 0 <= r["race_score"] <= 1 and 0 <= r["remeasured"] <= 1
    assert v["race"]["race_tests_max"] <= 4 and "n_resets_median" in v["reset"]
    assert all(r["n_resets"] >= 0 for r in out["robots"] if r["setting"] == "reset")
    for bad in (dict(race_tests=4), dict(archive="remeasure", race_tests=2, race_top=3),
                dict(reset_after=-1), dict(archive="remeasure", race_tests=4, race_top=2,
                                           race_trial=3)):
        with pytest.raises(ParamsError, match="race_tests"):
            _params(**bad)
    with pytest.raises(ParamsError, match="paired_with"):
        _params(variants={"x": {"reevaluate": 0.2, "paired_with": "x"}})


def test_race_trials_start_again_from_the_stored_state():
    import dataclasses

    from pipeline.evaluation.boolnet_runs import _remeasure, initial_networks, race_judge
    from stages.boolnet_reeval import setting_jobs

    race = {"reevaluate": 0.2, "archive": "remeasure", "race_tests": 4, "race_top": 2}
    p = _params(reevaluate=[], test_steps=40,
                variants={"one": race, "trials": {**race, "race_trial": 1}})
    jobs = dict(setting_jobs(p))
    one = dataclasses.replace(jobs["one"], seed=jobs["trials"].seed)
    net = initial_networks(one, np.zeros(3, np.int64), np.random.default_rng(3))
    state = net.state.copy()
    trials = race_judge(jobs["trials"])(net, 1)  # two single tests, each from the start
    np.testing.assert_array_equal(net.state, state)  # the entry itself is not run
    starts = [_remeasure(jobs["trials"], net, one.arena, [7, 1, k], 1)[0] for k in range(2)]
    np.testing.assert_allclose(trials, np.mean(starts, axis=0))
    run_of_two = race_judge(one)(net, 1)  # one run of two tests: the second goes on
    np.testing.assert_allclose(run_of_two, _remeasure(one, net, one.arena, [7, 1, 0], 2)[0])
