from pipeline.evaluation.boolnet_summary import summarise
from pipeline.viz.boolnet_report import fragment


def _robot(process, bias, reeval, fit, remeasured):
    return {"process": process, "bias": bias, "reevaluate": reeval, "fitness": fit,
            "champion_fitness": [max(fit[:i + 1]) for i in range(len(fit))],
            "n_nodes": [25] * len(fit), "remeasured": remeasured, "generalisation": 0.5,
            "n_reevaluated": 0, "n_accepted": 1}


def test_fragment_shows_recorded_and_remeasured_beside_the_anchors():
    robots = [_robot("input_rewiring", 0.79, 0.0, [0.2, 0.95, 0.4], 0.6),
              _robot("input_rewiring", 0.79, 0.0, [0.1, 0.75, 0.8], 0.72),
              _robot("incremental", 0.5, 0.0, [0.1, 0.2, 0.3], 0.3)]
    summary = summarise(robots)
    sweep = {"preset": "reduced", "n_runs": 2, "n_tests": 3, "n_nodes": 25, "test_steps": 1200,
             "noise": 0.03, "arena": "arena_thesis", "summary": summary, "robots": robots}
    html, metrics = fragment(sweep)
    h = metrics["reeval_0"]
    assert h["recorded_median"] == 0.8 and h["remeasured_median"] == 0.6
    assert abs(h["recorded_frac_ge_0_7"] - 2 / 3) < 1e-12
    assert h["n_generalisation"] == 1 and h["best_recorded"] == 0.95
    assert metrics["published"]["braccini_n100_p079_median_best"] == 0.87
    assert "re-measured" in html and "boolnet/recorded_reeval0.png" in html


def test_following_section_and_metrics_come_from_the_variant_summaries():
    from pipeline.viz.boolnet_follow_report import follow_metrics
    from pipeline.viz.boolnet_follow_report import fragment as follow_fragment
    from pipeline.viz.pages.boolnet import build
    from stages.boolnet_follow import summarise_variants

    robots = []
    for variant in ("one_prey", "less_static"):
        for r in (_robot("input_rewiring", 0.79, 0.0, [0.2, 0.75], 0.6),
                  _robot("random", 0.79, 0.0, [0.1, 0.4], 0.2)):
            robots.append({**r, "variant": variant, "remeasured_following": 0.3,
                           "generalisation_following": 0.1})
    follow = {"preset": "reduced", "n_runs": 1, "n_tests": 2, "n_nodes": 25,
              "test_steps": 1200, "noise": 0.03, "all_processes_variant": "less_static",
              "summary": summarise_variants(robots, 0.7), "robots": robots}
    metrics = follow_metrics(follow)
    assert metrics["following/less_static/median_best"] == (0.75 + 0.4) / 2
    assert metrics["following/one_prey/remeasured_on_target"] == 0.3
    assert metrics["following/generalisation_median"] == 0.5  # the one champion ≥ 0.7
    html = follow_fragment(follow)
    assert "boolnet_follow/less_static_best.png" in html and "one prey" in html
    sweep_robots = [_robot("input_rewiring", 0.79, 0.0, [0.2, 0.95, 0.4], 0.6)]
    sweep = {"preset": "reduced", "n_runs": 1, "n_tests": 3, "n_nodes": 25, "test_steps": 1200,
             "noise": 0.03, "arena": "arena_thesis", "summary": summarise(sweep_robots),
             "robots": sweep_robots}
    page = build({"boolnet_sweep": sweep, "boolnet_follow": follow})
    assert "Robot following" in page.details
    assert page.metrics["following/less_static/median_best"] == (0.75 + 0.4) / 2


def test_reeval_protocol_fills_the_remeasured_rows_and_shows_the_record_growth():
    from pipeline.viz.boolnet_reeval_report import fragment as reeval_fragment
    from pipeline.viz.boolnet_reeval_report import record_after, reeval_metrics

    robots = [_robot("input_rewiring", 0.79, p, [0.1 * (i + 1)] * 30, rem)
              for p, i, rem in ((0.0, 8, 0.5), (0.0, 6, 0.4), (0.2, 8, 0.85), (0.2, 7, 0.9))]
    summary = summarise(robots)
    compact = [{"reevaluate": r["reevaluate"], "champion_every_10":
                r["champion_fitness"][9::10]} for r in robots]
    reeval = {"preset": "reduced", "n_runs": 2, "n_tests": 30, "n_nodes": 100,
              "test_steps": 1200, "remeasure_tests": 1, "biases": [0.79],
              "processes": ["input_rewiring"], "summary": summary, "robots": compact}
    m = reeval_metrics(reeval)
    assert m["remeasured/median_best"] == 0.875 and m["remeasured/share_above_0_7"] == 1.0
    assert m["protocol/reeval_0/recorded_median"] == 0.8
    assert record_after(compact, 0.2, 30) == (0.9 + 0.8) / 2
    assert record_after(compact, 0.2, 120) is None  # the runs are shorter
    html = reeval_fragment(reeval)
    assert "record @1200" in html and "reduced" in html
    assert "6 blocks of 4 sensors, wheels 15 cm/s" in html  # an artifact before the coupling
    braccini = reeval_fragment({**reeval, "block": 1, "speed": 0.05, "noise": 0.01,
                                "arena": "arena_braccini", "rerun_winner": True})
    assert "every sensor an input, wheels 5 cm/s, noise 0.01, arena_braccini" in braccini
    assert "a new champion re-run once" in braccini


def test_variant_changes_name_the_racing_and_the_restart():
    from pipeline.viz.boolnet_reeval_report import variant_changes

    words = variant_changes({"reevaluate": 0.2, "confirm": 4, "restart_after": 50})
    assert "over 4 tests" in words and "after 50 tests" in words
    assert variant_changes({"reevaluate": 0.2, "confirm": 1, "restart_after": 0}) == (
        "re-evaluation 0.2")
