"""BM_arena: the mirrored view, the forgetting posterior, the policy and its hysteresis, and
the stage at a tiny size."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.io.artifacts import to_json
from pipeline.models.bayesmap.arena import (
    BehaviourChooser,
    ForgettingPosterior,
    behaviour_distribution,
    choose,
    first_passage_decisions,
    mirror_lum,
    mirrored_tables,
    policy_table,
    previous_type_counts,
    previous_type_passage,
    previous_type_table,
    previous_types,
    residence_decisions,
    transition_table,
)
from pipeline.params import build
from pipeline.viz.bayesmap_report import bayesmap_fragment
from stages import bayes_arena, bayes_maps


def test_mirror_swaps_left_and_right_and_keeps_ahead_and_behind():
    assert mirror_lum(np.arange(8)).tolist() == [0, 7, 6, 5, 4, 3, 2, 1]


def test_policy_prefers_the_behaviour_that_leads_to_the_goal_and_hysteresis_holds_it():
    counts = np.zeros((4, 2, 4))
    counts[1, 0, 0] = 10   # from E1, FWLeft leads to E0
    counts[1, 1, 3] = 10   # FWRight leads to J
    policy = policy_table(transition_table(counts))
    assert policy[1, 0, 0] > 0.9 and policy[1, 3, 1] > 0.9
    np.testing.assert_allclose(policy.sum(axis=2), 1.0)
    assert choose(np.array([0.45, 0.55]), current=0, hysteresis=0.2) == 0
    assert choose(np.array([0.2, 0.8]), current=0, hysteresis=0.2) == 1


def test_behaviour_question_with_an_uncertain_type_weighs_both_rows():
    counts = np.zeros((4, 2, 4))
    counts[1, 0, 0] = 10   # from E1, FWLeft leads to E0
    counts[3, 1, 0] = 10   # from J, FWRight leads to E0
    t = transition_table(counts)
    np.testing.assert_allclose(behaviour_distribution(t, np.eye(4)[1], 0),
                               policy_table(t)[1, 0], atol=1e-12)
    p = behaviour_distribution(t, np.array([0.0, 0.5, 0.0, 0.5]), 0)
    assert abs(p[0] - p[1]) < 1e-12          # half E1, half J: no reason to prefer either
    p = behaviour_distribution(t, np.array([0.0, 0.8, 0.0, 0.2]), 0)
    assert 0.5 < p[0] < policy_table(t)[1, 0, 0]


def test_forgetting_posterior_follows_a_change_of_type():
    table = np.full((2, 8), 0.02)
    table[0, 4], table[1, 0] = 0.86, 0.86
    post = ForgettingPosterior(mirrored_tables(table), decay=0.5)
    for _ in range(5):
        p = post.update(4, behaviour=0)
    assert np.argmax(p) == 0
    for _ in range(3):
        p = post.update(0, behaviour=1)   # mirrored: Lum 0 stays 0
    assert np.argmax(p) == 1


def test_per_behaviour_tables_recognise_a_place_seen_the_other_way():
    """A place with the lamp ahead under FWLeft has it behind under FWRight: with one table
    per behaviour, Lum 0 under FWRight is that place; the mirrored view calls it the place
    whose lamp is behind."""
    left = np.full((2, 8), 0.02)
    left[0, 4], left[1, 0] = 0.86, 0.86          # type 0: lamp ahead; type 1: lamp behind
    right = left[::-1].copy()                     # passed the other way: ahead <-> behind
    per_behaviour = ForgettingPosterior(np.stack([left, right]), decay=0.0)
    assert np.argmax(per_behaviour.update(0, behaviour=1)) == 0
    mirrored = ForgettingPosterior(mirrored_tables(left), decay=0.0)
    assert np.argmax(mirrored.update(0, behaviour=1)) == 1
    with pytest.raises(ValueError, match=r"\(n_behaviours, n_env, n_lum\)"):
        ForgettingPosterior(left)


def _loop_transitions() -> np.ndarray:
    """Four types on a loop: FWLeft goes 0 -> 1 -> 2 -> 3 -> 0, FWRight the other way; each
    type is kept 3 decisions in 4."""
    counts = np.zeros((4, 2, 4))
    for e in range(4):
        counts[e, :, e] = 30
        counts[e, 0, (e + 1) % 4] = 10
        counts[e, 1, (e - 1) % 4] = 10
    return transition_table(counts, alpha=0.0)


def test_residence_time_is_the_geometric_mean_stay():
    t = _loop_transitions()
    assert residence_decisions(t, 2, 0) == pytest.approx(4.0)


def test_type_change_rule_answers_once_per_place_and_ignores_the_recognisers_wobble():
    """The posterior wobbles between leaning to type 1 and to type 3 while the recognised type
    stays 2: hysteresis switches on every wobble that beats its margin; the type-change rule
    answers once at type 2 and again only when type 3 has been recognised 3 decisions."""
    t = _loop_transitions()
    goal = 0   # from 2, either way is two steps: the lean of the posterior decides
    lean_1 = np.array([0.0, 0.45, 0.55, 0.0])
    lean_3 = np.array([0.0, 0.0, 0.55, 0.45])
    wobble = [lean_1, lean_3] * 5
    hyst = BehaviourChooser(t, goal, current=0, rule="hysteresis", hysteresis=0.05)
    [hyst(p) for p in wobble]
    assert hyst.switches >= 8
    commit = BehaviourChooser(t, goal, current=0, rule="type_change", hysteresis=0.05)
    chosen = [commit(p) for p in wobble]
    assert commit.switches == 0 and commit.questions == 1 and len(set(chosen)) == 1
    assert chosen[-1] == 1                       # leaning to 1: FWRight goes 1 -> 0
    at_3 = np.eye(4)[3]
    assert commit(at_3) == 1 and commit(at_3) == 1          # type 3 for 1, 2 decisions
    assert commit(at_3) == 0 and commit.questions == 2      # confirmed: FWLeft goes 3 -> 0
    assert commit.switches == 1
    with pytest.raises(ValueError, match="rule must be one of"):
        BehaviourChooser(t, goal, current=0, rule="never")


def test_first_passage_time_on_a_loop_is_four_decisions_a_type_away():
    """On the loop each type is left with probability 1/4 a decision: k types away is 4 k
    decisions, and the mean return time to the goal is 1 / P(type) = 4."""
    m = first_passage_decisions(_loop_transitions(), 0)
    assert m[:, 0] == pytest.approx([4.0, 12.0, 8.0, 4.0])   # FWLeft: 1 -> 2 -> 3 -> 0
    assert m[:, 1] == pytest.approx([4.0, 4.0, 8.0, 12.0])   # FWRight: 3 -> 2 -> 1 -> 0


def _six_loop_with_a_glitch() -> np.ndarray:
    """Six types on a loop (FWLeft 0 -> 1 -> ... -> 5 -> 0, FWRight the other way) learned
    with pseudo-counts, and one spurious jump 4 -> 0 under FWRight (a recognition glitch)."""
    counts = np.zeros((6, 2, 6))
    for e in range(6):
        counts[e, :, e] = 30
        counts[e, 0, (e + 1) % 6] = 10
        counts[e, 1, (e - 1) % 6] = 10
    counts[4, 1, 0] = 1
    return transition_table(counts, alpha=0.5)


def test_first_passage_rule_keeps_the_way_round_the_one_step_question_flips():
    """Goal 0 from type 4: FWLeft gets there in two types (4 -> 5 -> 0), FWRight in four. Two
    types away the one-step question has no answer but the glitch and says FWRight, then FWLeft
    at type 5: a switch on the way. The first-passage question says FWLeft at 4 and at 5."""
    t = _six_loop_with_a_glitch()
    path = [np.eye(6)[e] for e in (4, 4, 4, 5, 5, 5)]
    one_step = BehaviourChooser(t, 0, current=1, rule="type_change", hysteresis=0.0)
    # Type 5 confirmed at its third decision (confirm = 3): asked again there.
    assert [one_step(p) for p in path] == [1, 1, 1, 1, 1, 0] and one_step.switches == 1
    # Why: at type 5 the goal is FWLeft's next type (the one-step question has an answer);
    # the goal had not been recognised before.
    assert one_step.goal_next == 1 and one_step.after_goal == 0
    # The goal recognised once (not confirmed), then type 1: FWRight goes back 1 -> 0, a
    # switch after the goal was passed.
    for p in [np.eye(6)[0]] + [np.eye(6)[1]] * 3:
        one_step(p)
    assert one_step.current == 1 and one_step.switches == 2 and one_step.after_goal == 1
    passage = BehaviourChooser(t, 0, current=1, rule="first_passage", passage_margin=0.2)
    assert [passage(p) for p in path] == [0] * 6 and passage.switches == 0
    assert passage.questions == 2                  # asked at type 4 and again at type 5
    m = first_passage_decisions(t, 0)
    assert m[4, 0] < m[4, 1] and m[5, 0] < m[5, 1]
    # The margin is a fraction of the time: the current behaviour is kept unless the other
    # one is faster by more than it.
    margin = 1.0 - m[4, 0] / m[4, 1]
    assert BehaviourChooser(t, 0, current=1, rule="first_passage",
                            passage_margin=margin + 0.01)(path[0]) == 1
    assert BehaviourChooser(t, 0, current=1, rule="first_passage",
                            passage_margin=margin - 0.01)(path[0]) == 0
    with pytest.raises(ValueError, match="passage_margin"):
        BehaviourChooser(t, 0, current=1, rule="first_passage", passage_margin=1.0)


def _aliased_log(dwell: int = 4, laps: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """A loop of five places whose types are 0, 1, 2, 3, 2 (type 2 at two places): FWLeft
    meets them in that order, FWRight in the reverse (0, 2, 3, 2, 1); each place held
    ``dwell`` decisions; ``laps`` laps under FWLeft, then as many under FWRight."""
    places = [0, 1, 2, 3, 2]
    envs, behs = [], []
    for b, order in ((0, places), (1, [places[0], *places[:0:-1]])):
        for _ in range(laps):
            for e in order:
                envs += [e] * dwell
                behs += [b] * dwell
    return np.array(envs), np.array(behs)


def test_previous_type_is_the_last_type_before_the_current_one():
    assert previous_types(np.array([2, 2, 1, 1, 3, 1])).tolist() == [2, 2, 2, 2, 1, 3]


def test_previous_type_location_tells_apart_the_places_sharing_a_type():
    """Type 2 after the goal 1 (FWLeft) is the place just past the goal: held, FWLeft meets the
    goal again only after three more places; the first-order chain mixes both type-2 places.
    The learned P(Env_t+dt | Env_t Env_prev Beh) knows where each type-2 place leads."""
    envs, behs = _aliased_log()
    counts = previous_type_counts(envs, behs, 4)
    first = np.zeros((4, 2, 4))
    same = behs[:-1] == behs[1:]
    np.add.at(first, (envs[:-1][same], behs[:-1][same], envs[1:][same]), 1)
    assert counts.sum() == first.sum() and (counts.sum(axis=1) == first).all()
    # FWLeft: the type-2 place after 1 goes on to 3, the one after 3 to 0.
    assert counts[2, 1, 0, 3] > 0 and counts[2, 1, 0, 0] == 0
    assert counts[2, 3, 0, 0] > 0 and counts[2, 3, 0, 3] == 0
    t1 = transition_table(first)
    t2 = previous_type_table(counts, t1, prior_strength=2.0)
    np.testing.assert_allclose(t2.sum(axis=3), 1.0)
    # Never met (type 2 after 1 under FWRight): the first-order row.
    np.testing.assert_allclose(t2[2, 1, 1], t1[2, 1])
    m = previous_type_passage(t2, goal=1)
    m1 = first_passage_decisions(t1, 1)
    # Held FWLeft, four places to the goal from the one after it, two from the other one
    # (4 decisions a place, a little more with the prior's pseudo-counts); the first-order
    # chain has one number for both.
    assert m[2, 1, 0] == pytest.approx(16.0, rel=0.2)
    assert m[2, 3, 0] == pytest.approx(8.0, rel=0.2)
    assert m[2, 3, 0] < m1[2, 0] < m[2, 1, 0]
    with pytest.raises(ValueError, match="prior_strength"):
        previous_type_table(counts, t1, prior_strength=0.0)


def test_previous_type_rule_turns_back_once_the_goal_is_passed_unconfirmed():
    """The goal 1 recognised for one decision (not confirmed), then type 2: the location is
    (2, prev 1), FWLeft's way to the goal is round the loop, and the rule turns back at once;
    the first-order first-passage rule, asked only when type 2 is confirmed, keeps going."""
    envs, behs = _aliased_log()
    first = np.zeros((4, 2, 4))
    same = behs[:-1] == behs[1:]
    np.add.at(first, (envs[:-1][same], behs[:-1][same], envs[1:][same]), 1)
    t1 = transition_table(first)
    t2 = previous_type_table(previous_type_counts(envs, behs, 4), t1)
    path = [np.eye(4)[e] for e in (0, 0, 0, 0, 1, 2, 2, 2)]
    rule = BehaviourChooser(t1, 1, current=0, rule="previous_type", passage_margin=0.35,
                            transitions_prev=t2)
    chosen = [rule(p) for p in path]
    assert chosen[:5] == [0] * 5 and chosen[5] == 1     # turned back on leaving the goal
    assert rule.switches == 1 and rule.questions == 2
    plain = BehaviourChooser(t1, 1, current=0, rule="first_passage", passage_margin=0.35)
    assert [plain(p) for p in path] == [0] * 8
    with pytest.raises(ValueError, match="transitions_prev"):
        BehaviourChooser(t1, 1, current=0, rule="previous_type")


def _brief_goal_transitions() -> np.ndarray:
    """The loop of ``_loop_transitions`` with type 1 brief: kept 1 decision in 3 (residence
    1.5 decisions, shorter than a confirmation of 3)."""
    counts = np.zeros((4, 2, 4))
    for e in range(4):
        counts[e, :, e] = 10 if e == 1 else 30
        counts[e, 0, (e + 1) % 4] = 10 if e != 1 else 20
        counts[e, 1, (e - 1) % 4] = 10 if e != 1 else 20
    return transition_table(counts, alpha=0.0)


def test_turn_back_rule_turns_once_when_a_brief_goal_is_passed_and_then_holds():
    """Goal 1, brief by the map: FWLeft from 0 meets 1 for one decision (not confirmed) then
    2. first_passage turns only once 2 is confirmed (three decisions later, farther from the
    goal); turn_back takes FWRight at once on leaving 1 and holds it whatever is seen after.
    A goal that lasts (type 1 kept 3 decisions in 4) seen for one decision is the
    recogniser's flicker: no turn back, the first-passage answers."""
    t = _brief_goal_transitions()
    assert residence_decisions(t, 1, 0) == pytest.approx(1.5)
    path = [np.eye(4)[e] for e in (0, 0, 0, 0, 1, 2, 2, 2, 3, 3, 3, 0, 0, 0)]
    rule = BehaviourChooser(t, 1, current=0, rule="turn_back", passage_margin=0.35)
    chosen = [rule(p) for p in path]
    assert chosen[:5] == [0] * 5 and chosen[5:] == [1] * 9   # turned back on leaving 1, held
    assert rule.switches == 1 and rule.after_goal == 1
    plain = BehaviourChooser(t, 1, current=0, rule="first_passage", passage_margin=0.35)
    assert [plain(p) for p in path][:8] == [0] * 7 + [1]     # at 2 confirmed
    lasting = _loop_transitions()
    assert residence_decisions(lasting, 1, 0) == pytest.approx(4.0)
    flicker = BehaviourChooser(lasting, 1, current=0, rule="turn_back", passage_margin=0.35)
    plain = BehaviourChooser(lasting, 1, current=0, rule="first_passage", passage_margin=0.35)
    assert [flicker(p) for p in path] == [plain(p) for p in path]
    # A start placed on the goal is not the goal passed: the first-passage answers, no turn.
    on_goal = [np.eye(4)[e] for e in (1, 2, 2, 2, 3, 3, 3)]
    start = BehaviourChooser(t, 1, current=0, rule="turn_back", passage_margin=0.35)
    plain = BehaviourChooser(t, 1, current=0, rule="first_passage", passage_margin=0.35)
    assert [start(p) for p in on_goal] == [plain(p) for p in on_goal]
    assert not start._turned


def test_held_rules_never_ask():
    t = _loop_transitions()
    for rule, beh in (("held_left", 0), ("held_right", 1)):
        c = BehaviourChooser(t, 1, current=1 - beh, rule=rule)
        assert [c(np.eye(4)[e]) for e in (0, 3, 2, 1, 0)] == [beh] * 5
        assert c.switches == 0 and c.questions == 0


def test_dwell_rule_holds_a_started_behaviour_its_residence_time():
    t = _loop_transitions()
    at_3 = np.eye(4)[3]                          # from 3 the goal 0 is FWLeft's next type
    dwell = BehaviourChooser(t, 0, current=1, rule="dwell", hysteresis=0.0)
    assert dwell(at_3) == 0 and dwell.switches == 0     # the first answer is not a switch
    at_1 = np.eye(4)[1]                          # from 1 the goal is FWRight's next type
    held = [dwell(at_1) for _ in range(3)]       # residence 4 decisions: 3 more held
    assert held == [0, 0, 0] and dwell(at_1) == 1 and dwell.switches == 1


def test_arena_stage_tiny():
    prox = bayes_maps.run({}, build(bayes_maps.Params, {
        "placements_per_location": 4, "test_placements_per_location": 2, "random_minutes": 0.5,
        "max_lag": 8, "behaviour_runs": 1, "behaviour_steps": 5, "wall_steps": 5,
        "pgmpy_checks": 1}, "t"))
    params = build(bayes_arena.Params, {"recogniser_runs": 1, "recogniser_steps": 10,
                                        "learn_minutes": 0.2, "goal_runs": 2,
                                        "goal_steps": 30,
                                        "compare_rules": ["hysteresis", "type_change",
                                                          "previous_type", "turn_back",
                                                          "held_left", "held_right"]}, "t")
    assert params.switch_rule == "first_passage"
    out = bayes_arena.run({"bayesmap_prox_model": prox["bayesmap_prox_model"]}, params)
    arena = json.loads(to_json(out["bayes_arena"]))
    assert np.asarray(arena["transitions"]).shape == (4, 2, 4)
    assert np.asarray(arena["recogniser_table"]).shape == (2, 4, 8)
    html, metrics = bayesmap_fragment(json.loads(to_json(prox["bayes_maps"])), arena=arena)
    assert "BM_arena" in html and "149" in html and "bm_arena.goal_success_rate" in metrics
    assert "(Env_t, Env_prev)" in html and "previous_type" in html
    rules = arena["switch_rules"]
    assert set(rules) == {"first_passage", "hysteresis", "type_change", "previous_type",
                          "turn_back", "held_left", "held_right"}
    either = [a["reached"] or b["reached"] for a, b in zip(rules["held_left"]["runs"],
                                                           rules["held_right"]["runs"],
                                                           strict=True)]
    assert rules["held_left"]["either_held"] == sum(either)
    assert rules["held_left"]["switches"] == rules["held_right"]["switches"] == 0
    assert np.asarray(arena["transitions_prev"]).shape == (4, 4, 2, 4)
    assert (np.asarray(arena["transition_counts_prev"]).sum(axis=1)
            == np.asarray(arena["transition_counts"])).all()
    assert arena["goal_reaching"] == rules["first_passage"]
    # Every rule starts its runs from the same poses with the same goals.
    assert [r["goal"] for r in rules["hysteresis"]["runs"]] == ["E0", "E1"]
    assert np.asarray(arena["residence_s"]).shape == (4, 2)
    again = json.loads(to_json(bayes_arena.run({"bayesmap_prox_model":
                                                prox["bayesmap_prox_model"]}, params)
                               ["bayes_arena"]))
    assert again["switch_rules"] == rules
