"""Environment recognition from Lum: sectors, the two P(Lum | Env) terms, the drawn and argmax
rules, and the recognition stage at a tiny size."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.evaluation.koala_interaction import light_sources
from pipeline.io.artifacts import to_json
from pipeline.models.bayesmap.interaction import (
    DARK_LUM,
    LumGivenEnv,
    accumulated_posteriors,
    choose_tau,
    confusion,
    expected_confusion,
    lum_of,
    lum_sectors,
    windowed_posteriors,
    with_dark,
)
from pipeline.params import build
from pipeline.record.traces import BAYES_KEYS, read_trace
from pipeline.sim.koala import SENSOR_ANGLES_DEG
from pipeline.viz.bayesmap_report import bayesmap_fragment
from stages import bayes_recognition


def test_lum_sectors_put_ahead_at_4_left_above_right_below_behind_at_0():
    sectors = lum_sectors(np.array([0.0, 10.0, 45.0, 90.0, 135.0, 180.0, -45.0, -90.0, -170.0]))
    assert sectors.tolist() == [4, 4, 5, 6, 7, 0, 3, 2, 0]
    koala = lum_sectors(np.asarray(SENSOR_ANGLES_DEG))
    readings = np.zeros(16)
    readings[11] = 500.0  # a right-hand sensor at -70°
    assert lum_of(readings, koala) == 2


def test_histogram_term_recognises_a_two_peaked_type_the_gaussian_cannot():
    rng = np.random.default_rng(0)
    a = rng.choice([3, 4], 400, p=[0.5, 0.5])              # one light ahead-right
    b = rng.choice([1, 6], 400)                            # two lights, far apart
    c = rng.choice([2, 5], 400, p=[0.5, 0.5])
    X = np.concatenate([a, b, c])[:, None]
    y = np.repeat([0, 1, 2], 400)
    gauss = LumGivenEnv(3, "gaussian").fit(X, y)
    hist = LumGivenEnv(3, "histogram").fit(X, y)
    test = np.array([[1], [6]])
    assert np.all(hist.predict(test) == 1)
    # The Gaussian of the two-peaked type is centred between its peaks, where it has no data.
    assert np.argmax(gauss.table_[1]) in (3, 4)
    np.testing.assert_allclose(hist.predict_proba(X).sum(axis=1), 1.0)


def test_drawn_rule_follows_the_posterior_and_confusion_counts():
    term = LumGivenEnv(2, "histogram", alpha=1e-9).fit(np.array([[0], [0], [7], [7]]),
                                                       np.array([0, 0, 1, 1]))
    drawn = term.draw(np.full((1000, 1), 0), np.random.default_rng(1))
    assert np.all(drawn == 0)
    m = confusion(np.array([0, 0, 1]), np.array([0, 1, 1]), 2)
    assert m.tolist() == [[1, 1], [0, 1]]
    with pytest.raises(ValueError, match=r"environments \[1\] have no observations"):
        LumGivenEnv(2).fit(np.array([[0], [1]]), np.array([0, 0]))


def test_accumulated_posterior_is_the_run_posterior_and_tempering_flattens_it():
    term = LumGivenEnv(2, "histogram").fit(np.array([[3], [3], [4], [5], [5], [4]]),
                                           np.array([0, 0, 0, 1, 1, 1]))
    lums = np.array([3, 4, 3, 3, 5])
    post = accumulated_posteriors(term.table_, lums)
    assert post.shape == (5, 2)
    np.testing.assert_allclose(post[-1], term.run_posterior(lums), atol=1e-12)
    np.testing.assert_allclose(post[0], term.predict_proba(lums[:1, None])[0], atol=1e-12)
    tempered = accumulated_posteriors(term.table_, lums, tau=4.0)
    assert 0.5 < tempered[-1, 0] < post[-1, 0]
    with pytest.raises(ValueError, match="tau must be > 0"):
        accumulated_posteriors(term.table_, lums, tau=0.0)


def test_windowed_posterior_spans_the_per_step_and_the_accumulated_ones():
    """Window 1 (tau 1) is the published per-step posterior, a window as long as the run the
    accumulated one, and a window of 2 the product of the last two observations only: an old
    observation is forgotten, so the window follows a change of type."""
    term = LumGivenEnv(2, "histogram").fit(np.array([[3], [3], [4], [5], [5], [4]]),
                                           np.array([0, 0, 0, 1, 1, 1]))
    lums = np.array([3, 3, 3, 5, 5])
    np.testing.assert_allclose(windowed_posteriors(term.table_, lums, 1),
                               term.predict_proba(lums[:, None]), atol=1e-12)
    np.testing.assert_allclose(windowed_posteriors(term.table_, lums, len(lums), 3.0),
                               accumulated_posteriors(term.table_, lums, 3.0), atol=1e-12)
    two = windowed_posteriors(term.table_, lums, 2)
    last_two = term.table_[:, 5] ** 2
    np.testing.assert_allclose(two[-1], last_two / last_two.sum(), atol=1e-12)
    # After the change to type 1's Lum the window says type 1, the whole run still type 0.
    assert two[-1, 1] > 0.5 > accumulated_posteriors(term.table_, lums)[-1, 1]
    with pytest.raises(ValueError, match="window must be >= 1"):
        windowed_posteriors(term.table_, lums, 0)
    assert choose_tau(term.table_, [lums], [0], window=2) >= 1.0


def test_expected_confusion_is_what_the_drawn_rule_converges_to():
    """Row t of the expected confusion is the mean posterior over type t's observations: the
    drawn rule's confusion divided by the counts approaches it, and a third type whose Lum
    lies between two others takes mass from both (I1 between I0 and I2)."""
    rng = np.random.default_rng(0)
    lum = {0: rng.choice([4, 5], 3000), 1: rng.choice([3, 4, 5], 3000),
           2: rng.choice([3, 4], 3000)}
    X = np.concatenate(list(lum.values()))[:, None]
    y = np.repeat([0, 1, 2], 3000)
    term = LumGivenEnv(3, "histogram").fit(X, y)
    runs = [term.predict_proba(lum[t][:, None]) for t in range(3)]
    expected = expected_confusion(runs, [0, 1, 2], 3)
    np.testing.assert_allclose(expected.sum(axis=1), 1.0)
    drawn = confusion(y, term.draw(X, np.random.default_rng(1)), 3) / 3000
    np.testing.assert_allclose(drawn, expected, atol=0.03)
    pair = LumGivenEnv(2, "histogram").fit(X[y != 1], np.repeat([0, 1], 3000))
    alone = expected_confusion([pair.predict_proba(lum[t][:, None]) for t in (0, 2)], [0, 1], 2)
    assert expected[0, 1] > 0.1 and expected[2, 1] > 0.1
    assert alone[0, 0] > expected[0, 0] + 0.1 and alone[1, 1] > expected[2, 2] + 0.1


def test_tau_chosen_on_runs_is_larger_when_a_runs_observations_repeat_each_other():
    """Two types, Lum 0 at 60 % / 40 %: observations drawn independently favour the plain
    product (tau 1); runs whose every observation repeats one draw (one placement, one view)
    make the product overconfident, and the tuning runs choose a large tau."""
    table = np.array([[0.6, 0.4], [0.4, 0.6]])
    rng = np.random.default_rng(0)
    truth = [0, 1] * 40
    iid = [rng.choice(2, 30, p=table[t]) for t in truth]
    repeated = [np.full(30, rng.choice(2, p=table[t])) for t in truth]
    assert choose_tau(table, iid, truth) <= 2.0
    assert choose_tau(table, repeated, truth) >= 13.0


def test_dark_value_makes_full_shadow_recognisable_where_the_argmax_of_noise_cannot():
    """A lit type (Lum 2) against a dark one whose published Lum is the argmax of noise
    (uniform): with Lum 0..7 the dark type loses its Lum-2 observations; with the dark value
    (Lum 8 below the darkness level) both are recognised every time."""
    rng = np.random.default_rng(0)
    lit_lum, dark_lum = np.full(400, 2), rng.integers(0, 8, 400)
    levels = np.concatenate([rng.uniform(200, 600, 400), rng.uniform(0, 15, 400)])
    lum = np.concatenate([lit_lum, dark_lum])
    y = np.repeat([0, 1], 400)
    plain = LumGivenEnv(2, "histogram").fit(lum[:, None], y)
    assert plain.predict(np.array([[2]]))[0] == 0             # the dark type's Lum 2 is lost
    dark = with_dark(lum, levels, 40.0)
    assert dark[400:].tolist() == [DARK_LUM] * 400 and np.all(dark[:400] == 2)
    term = LumGivenEnv(2, "histogram", n_lum=DARK_LUM + 1).fit(dark[:, None], y)
    assert confusion(y, term.predict(dark[:, None]), 2).tolist() == [[400, 0], [0, 400]]
    with pytest.raises(ValueError, match="0..7; got"):
        LumGivenEnv(2, "histogram").fit(dark[:, None], y)
    with pytest.raises(ValueError, match="dark value is not a direction"):
        LumGivenEnv(2, "gaussian", n_lum=9).fit(dark[:, None], y)


def test_the_light_sensors_see_the_three_i_surfaces_differently():
    """I0 (white), I1 (blue boxes), I2 (carpet) share the geometry: the brightest sensor's
    mirror-image share falls with the surface's specular part, carpet's is zero; F's robot,
    in the board's shadow, sees neither the lamp nor an image: only the hall's walls' diffuse
    light (dark grey, not black: tests/sim/test_koala_light.py)."""
    i0, i1, i2 = (light_sources(e, 5) for e in ("I0", "I1", "I2"))
    assert i0["mirror"] > i1["mirror"] > i2["mirror"] == 0.0
    assert i0["mirror_wins"] > i2["mirror_wins"] == 0.0
    # Carpet: one source, the lamp, and more diffuse light than the glossy surfaces (a
    # diffuse glow, no second source).
    assert i2["direct"] > 0.8 and i2["diffuse"] > max(i0["diffuse"], i1["diffuse"])
    f = light_sources("F", 3)
    assert f["dark_fraction"] == 0.0 and f["diffuse"] == 1.0 and f["direct"] == f["mirror"] == 0.0


#: The stretch of the board followed (x, m): a make-all run's (the start x 3.5 ± 0.5 plus 8 s
#: at 0.08 m/s) and a full-size run's (20 s).
MAKE_STRETCH, FULL_STRETCH = (3.0, 4.6), (3.0, 5.6)


def _cue_along_the_board(env: str, stretch: tuple[float, float] = MAKE_STRETCH, n: int = 9,
                         offsets: tuple[float, ...] = (0.0,)) -> tuple[np.ndarray, float]:
    """Noise-free, along a stretch followed (x from ``stretch``, at the start's distance from the
    board plus ``offsets``, headings −8°, 0, +8°): how often each Lum is the brightest
    direction, and the fraction of poses where the mirror image is the brightest sensor's main
    source."""
    from pipeline.sim.koala import KoalaWorld
    from pipeline.sim.koala_light import diffuse_light, direct_light, mirror_light, wall_patches
    from pipeline.sim.koala_scenario import load_koala_scenario

    sc = load_koala_scenario(f"env_{env}")
    world, patches = KoalaWorld(sc, np.random.default_rng(0)), wall_patches(sc)
    sectors = lum_sectors(np.asarray(SENSOR_ANGLES_DEG))
    lum, mirror, count = np.zeros(8), 0, 0
    for x in np.linspace(*stretch, n):
        for dy in offsets:
            for th in np.radians([-8.0, 0.0, 8.0]):
                pos, ang = world.sensor_frames(np.array([x, sc.start[1] + dy, th]))
                dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
                e = np.stack([direct_light(pos, dirs, sc), mirror_light(pos, dirs, sc),
                              diffuse_light(pos, dirs, sc, patches)])
                best = int(np.argmax(e.sum(axis=0)))
                lum[sectors[best]] += 1
                mirror += int(np.argmax(e[:, best]) == 1)
                count += 1
    return lum / count, mirror / count


WALL_SIDE, LAMP_SIDE = slice(5, 8), slice(1, 4)


@pytest.mark.parametrize("stretch", [MAKE_STRETCH, FULL_STRETCH], ids=["make_all", "full_size"])
def test_the_i_scenarios_give_the_published_cue_along_the_stretch_followed(stretch):
    """The issue's text for the I types, the robot between the lamp and the board: I0 (white),
    its reflection perceived as the strongest source, so Lum points at the board (5..7, the
    left) or ahead, never at the lamp; I1 (blue boxes), a second light: the image is the
    strongest source on part of the stretch and the lamp on another; I2 (carpet), diffuse: the
    lamp only."""
    i0, m0 = _cue_along_the_board("I0", stretch)
    i1, m1 = _cue_along_the_board("I1", stretch)
    i2, m2 = _cue_along_the_board("I2", stretch)
    assert m0 == 1.0 and i0[WALL_SIDE].sum() >= 0.5 and i0[LAMP_SIDE].sum() == 0.0
    assert 0.2 <= m1 <= 0.8                                               # two sources
    assert m2 == 0.0 and i2[WALL_SIDE].sum() == 0.0 and i2[LAMP_SIDE].sum() >= 0.75
    assert m0 > m1 > m2


def test_the_white_boards_image_is_the_strongest_source_over_the_whole_full_size_stretch():
    """Every pose a full-size run passes (x 3.0..5.6 every 0.1 m, 5 cm either side of the
    start's distance from the board, headings −8°..+8°), including its last 0.5 m nearest the
    lamp (the previous scenario's lamp outshone the image there): the white board's image is
    the brightest sensor's main source; and the lamp is the carpet's brightest source
    everywhere (no image, its diffuse light a glow)."""
    _, m0 = _cue_along_the_board("I0", FULL_STRETCH, 27, (-0.05, 0.0, 0.05))
    far0, far_m0 = _cue_along_the_board("I0", (5.2, 5.6), 5, (-0.05, 0.0, 0.05))
    i2, m2 = _cue_along_the_board("I2", FULL_STRETCH, 27, (-0.05, 0.0, 0.05))
    assert m0 == 1.0 and far_m0 == 1.0 and far0[LAMP_SIDE].sum() == 0.0
    assert m2 == 0.0 and i2[WALL_SIDE].sum() == 0.0


def test_an_isotropic_lamp_outshines_its_mirror_image():
    """Why the I types need a spot lamp: the mirror image of an isotropic lamp is farther than
    the lamp and dimmed by the surface, so no sensor sees it brighter than the lamp."""
    from pipeline.sim.koala import KoalaWorld
    from pipeline.sim.koala_light import direct_light, mirror_light
    from pipeline.sim.koala_scenario import load_koala_scenario

    sc = load_koala_scenario("env_I0")
    iso = type(sc)(**{**sc.__dict__, "light_beam": np.zeros_like(sc.light_beam)})
    world = KoalaWorld(iso, np.random.default_rng(0))
    for x in np.linspace(3.0, 6.5, 8):
        pos, ang = world.sensor_frames(np.array([x, sc.start[1], 0.0]))
        dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        assert mirror_light(pos, dirs, iso).max() < direct_light(pos, dirs, iso).max()
        # The spot lamp of the scenario, aimed at the board: the image wins along the stretch a
        # full-size run follows (past it, nearly abeam of the lamp, the robot enters the beam).
        spot_wins = mirror_light(pos, dirs, sc).max() > direct_light(pos, dirs, sc).max()
        assert spot_wins == (x <= FULL_STRETCH[1])


def test_following_on_the_right_heads_the_other_way_along_the_board():
    from pipeline.evaluation.koala_interaction import follow_and_observe
    from pipeline.models.bayesmap.controller import PUBLISHED
    from pipeline.sim.koala_runs import Drive

    class Straight:  # any map with the controller's interface drives: here always Rot 0
        decision = PUBLISHED

        def location_posterior(self, behaviour, readings, prior=None):
            return np.full(36, 1.0 / 36)

        def current_prox(self, posterior):
            return 1

        def action_distribution(self, behaviour, posterior, seek=False):
            return np.array([0.0, 1.0, 0.0])

    sectors = lum_sectors(np.asarray(SENSOR_ANGLES_DEG))
    poses = {}
    for b in ("wall_left", "wall_right"):
        trace: dict = {}
        positions: list = []
        lums = follow_and_observe(Straight(), "E0", np.random.default_rng(0), 3, 1, 0.0,
                                  Drive(), sectors, 1, trace, behaviour=b, positions=positions)
        poses[b] = np.asarray(trace["pose"])
        # the robot's (x, y) at each observation, taken before the step (as the trace's pose)
        assert len(positions) == len(lums) == 3
        np.testing.assert_allclose(np.asarray(positions), poses[b][:, :2])
    assert np.cos(poses["wall_left"][0, 2]) > 0.9 and np.cos(poses["wall_right"][0, 2]) < -0.9
    assert poses["wall_right"][-1, 0] < poses["wall_right"][0, 0]


@pytest.fixture(scope="module")
def tiny_prox() -> dict:
    from stages import bayes_maps

    params = build(bayes_maps.Params, {
        "placements_per_location": 4, "test_placements_per_location": 2, "random_minutes": 0.5,
        "max_lag": 8, "behaviour_runs": 1, "behaviour_steps": 5, "wall_steps": 5,
        "pgmpy_checks": 1}, "t")
    return bayes_maps.run({}, params)


def test_recognition_stage_tiny(tmp_path, tiny_prox):
    prox = tiny_prox
    model = prox["bayesmap_prox_model"]
    params = build(bayes_recognition.Params, {
        "train_runs": 1, "tune_runs": 1, "test_runs": 1, "steps": 10, "lum_every": 2,
        "groups": {"H": ["H0", "H1"]}}, "t")
    out = bayes_recognition.run({"bayesmap_prox_model": json.loads(json.dumps(model))}, params)
    group = out["bayes_recognition"]["groups"]["H"]
    assert group["types"] == ["H0", "H1"]
    assert np.sum(group["gaussian"]["drawn"]["confusion"]) == 2 * 5
    assert np.sum(group["dark"]["drawn"]["confusion"]) == 2 * 5
    assert np.asarray(group["dark"]["table"]).shape == (2, 9)
    acc = group["gaussian"]["accumulated"]
    assert acc["tau"] > 0 and np.sum(acc["drawn"]["confusion"]) == 2 * 5
    win = group["gaussian"]["window"]
    assert win["window"] == params.window and np.sum(win["drawn"]["confusion"]) == 2 * 5
    assert [c["window"] for c in win["curve"]] == list(params.window_curve)
    np.testing.assert_allclose(np.sum(group["gaussian"]["drawn"]["expected"], axis=1), 1.0)
    np.testing.assert_allclose(np.sum(group["gaussian"]["by_lum"]["posterior"], axis=0), 1.0)
    assert np.sum(group["gaussian"]["by_lum"]["counts"]) == 2 * 5
    by_x = group["gaussian"]["by_x"]
    assert np.sum(by_x["counts"]) == 2 * 5 and len(by_x["edges"]) == len(by_x["counts"][0]) + 1
    again = bayes_recognition.run({"bayesmap_prox_model": model}, params)
    assert again["bayes_recognition"]["groups"] == out["bayes_recognition"]["groups"]
    html, metrics = bayesmap_fragment(json.loads(to_json(prox["bayes_maps"])),
                                      json.loads(to_json(out["bayes_recognition"])))
    assert "Group H: H0, H1" in html and "recognition.H.H1.drawn" in metrics
    assert "recognition.H.H1.dark_drawn" in metrics and "Lum with a dark value" in html
    # how steadily the board was followed, per type, with the loop that drove
    steady = out["bayes_recognition"]["steadiness"]
    assert set(steady) == {"H0", "H1", "all"} and "How steady the follower is" in html
    assert ("exported map's controller (the progress goal, the location filtered, the most"
            " probable action, placed beside the board)") in html
    assert steady["all"]["steps"] == 2 * params.steps
    assert steady["all"]["steps"] == steady["H0"]["steps"] + steady["H1"]["steps"]
    # the trace stage record turns into the recording (tests/viz/test_trace_rrd.py)
    path = tmp_path / "trace.npz"
    path.write_bytes(out["bayes_trace"])
    trace = read_trace(path, BAYES_KEYS)
    assert trace["ir"].shape == (10, 16) and trace["belief"].shape == (10, 36)
    np.testing.assert_allclose(trace["belief"].sum(axis=1), 1.0)
    np.testing.assert_allclose(trace["action_distribution"].sum(axis=1), 1.0)
    seen = np.isfinite(trace["Lum"])
    assert list(trace["members"]) == ["H0", "H1"] and seen.sum() == 5
    assert np.isnan(trace["env_posterior"][~seen]).all()


def test_the_i_pair_explains_what_recognising_i1_costs(tiny_prox):
    """The recogniser knowing only {I0, I2} on the same observations as I0–I2: the terms are
    fitted per type, so removing I1 can only raise the true type's posterior at every step,
    and the report's explanation (mass I1 takes, per Lum, along the board, the window rule)
    comes from the stage's output."""
    model = json.loads(json.dumps(tiny_prox["bayesmap_prox_model"]))
    params = build(bayes_recognition.Params, {
        "train_runs": 2, "tune_runs": 1, "test_runs": 2, "steps": 20, "lum_every": 2,
        "window": 3, "groups": {"H": ["H0", "H1"], "I": ["I0", "I1", "I2"],
                                "I02": ["I0", "I2"]}}, "t")
    rec = json.loads(to_json(bayes_recognition.run({"bayesmap_prox_model": model},
                                                   params)["bayes_recognition"]))
    tri, pair = rec["groups"]["I"], rec["groups"]["I02"]
    for kind in ("gaussian", "histogram", "dark"):
        np.testing.assert_allclose(np.asarray(tri[kind]["table"])[[0, 2]], pair[kind]["table"])
        three, two = tri[kind]["drawn"]["expected_rates"], pair[kind]["drawn"]["expected_rates"]
        assert two[0] >= three[0] - 1e-12 and two[1] >= three[2] - 1e-12
    from pipeline.viz.bayesmap_gaps import gaps_html

    html, metrics = gaps_html(rec)
    assert "Why I0 and I2 fall short per step" in html and "The window rule" in html
    assert "The dark steps: F and H1" in html and "H1 (H)" in html
    assert pair["gaussian"]["window"]["tau"] == params.window_tau == 1.0
    assert [c["tau"] for c in pair["gaussian"]["window"]["curve"]] == [1.0] * len(
        params.window_curve)
    m = np.asarray(tri["gaussian"]["drawn"]["expected"])
    assert metrics["recognition.I.I0.i1_mass"] == pytest.approx(m[0, 1])
    assert metrics["recognition.I02.I2.window_drawn"] == (
        pair["gaussian"]["window"]["drawn"]["rates"][1])
