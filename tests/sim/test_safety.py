"""The safety layer: the labeller's geometry per side, and the override per danger state."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.features.danger import (
    AVOIDANCE_NEEDED,
    DANGEROUS,
    SAFE,
    TERMINAL,
    danger_labels,
)
from pipeline.sim import BatchSim, Scenario, Scene, SonarRing, hokuyo_240
from pipeline.sim.geometry import polyline_segments
from pipeline.sim.safety import (
    PART_COSINE,
    SafetyLayer,
    SafetyPolicy,
    ScanDanger,
    forecast_nearest,
    safety_override,
)


def test_scan_danger_matches_the_labeller_on_random_scans():
    laser = hokuyo_240()
    rng = np.random.default_rng(3)
    ranges = rng.uniform(0.0, 4.5, (40, laser.n_beams))
    ranges[rng.random(ranges.shape) < 0.05] = np.inf
    ranges[rng.random(ranges.shape) < 0.02] = -np.inf
    ranges[rng.random(ranges.shape) < 0.02] = np.nan
    left, right, _, _ = ScanDanger(laser.angle_min, laser.angle_increment, laser.n_beams,
                                   laser.range_min, laser.range_max).sides(ranges)
    labels = danger_labels(ranges, laser.angle_min, laser.angle_increment, laser.range_min,
                           laser.range_max)
    np.testing.assert_array_equal(left, labels["left_state"].to_numpy())
    np.testing.assert_array_equal(right, labels["right_state"].to_numpy())


def test_override_per_state():
    commands = np.array([[0.3, 0.2]] * 4)
    left = np.array([SAFE, AVOIDANCE_NEEDED, DANGEROUS, SAFE])
    right = np.array([SAFE, SAFE, SAFE, TERMINAL])
    near = np.ones(4)
    policy = SafetyPolicy(slow_factor=0.5, turn_rate=0.8, reverse_speed=0.05)
    out = safety_override(commands, left, right, near, near, policy)
    np.testing.assert_allclose(out[0], [0.3, 0.2])  # safe: untouched
    np.testing.assert_allclose(out[1], [0.15, 0.1])  # slowed along the same arc
    np.testing.assert_allclose(out[2], [0.0, -0.8])  # danger on the left: stop, turn right
    np.testing.assert_allclose(out[3], [-0.05, 0.8])  # terminal on the right: back, turn left


def test_tie_turns_towards_the_farther_side():
    out = safety_override(np.array([[0.3, 0.0]]), np.array([DANGEROUS]), np.array([DANGEROUS]),
                          np.array([0.4]), np.array([0.3]))
    assert out[0, 1] > 0  # the right is nearer: turn left


def test_policy_rejects_bad_values():
    with pytest.raises(ValueError, match="slow_factor"):
        SafetyPolicy(slow_factor=1.5)


def _corridor_with_wall_ahead() -> Scenario:
    walls = np.vstack([polyline_segments(np.array([[0, 0], [4, 0], [4, 2], [0, 2]], float),
                                         True)])
    return Scenario("box", Scene.build(walls, [1] * len(walls)))


def test_layer_stops_a_robot_driving_at_a_wall_and_hands_back():
    laser = hokuyo_240(mount_x=0.2)
    sim = BatchSim(_corridor_with_wall_ahead(), 2, SonarRing(), rng=np.random.default_rng(0),
                   laser=laser, start_poses=np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0]]))
    assert sim.n_outputs == 24 + laser.n_beams

    def straight(readings):
        assert readings.shape[1] == 24  # the wrapped controller sees only its own sensor
        return np.tile([0.3, 0.0], (len(readings), 1))

    layer = SafetyLayer(straight, laser, 24, sim.dt)
    log = sim.run(layer, 200)
    assert log.contact_events.sum() == 0  # without the layer it drives into the far wall
    assert layer.engagements.min() >= 1 and layer.overridden.min() > 0
    # Turned away from the wall, it drives on: control was handed back.
    assert (layer.overridden < layer.steps).all()
    bare = BatchSim(_corridor_with_wall_ahead(), 1, SonarRing(), rng=np.random.default_rng(0),
                    start_poses=np.array([[1.0, 1.0, 0.0]])).run(straight, 200)
    assert bare.contact_events[0] >= 1


def test_a_laser_beside_the_ring_leaves_the_ring_and_the_run_unchanged():
    def drive(readings):
        s = readings[:, :24]
        return np.column_stack([np.full(len(s), 0.25), np.clip(s[:, 18] - 0.8, -0.5, 0.5)])

    scenario = _corridor_with_wall_ahead()
    starts = np.array([[1.0, 1.0, 0.3], [2.0, 0.8, 2.0]])
    ring = SonarRing(noise_std=0.02)
    alone = BatchSim(scenario, 2, ring, rng=np.random.default_rng(5), start_poses=starts)
    laser = hokuyo_240(noise_std=0.01)
    both = BatchSim(scenario, 2, ring, rng=np.random.default_rng(5), start_poses=starts,
                    laser=laser)
    a = alone.run(drive, 60, record_readings=True)
    b = both.run(drive, 60, record_readings=True)
    np.testing.assert_array_equal(a.readings, b.readings[..., :24])
    np.testing.assert_array_equal(a.poses, b.poses)
    assert np.isfinite(b.readings[..., 24:]).any()


def _ahead_scan(laser, d: float, half_width_deg: float = 20.0) -> np.ndarray:
    """One scan (1, beams): +inf (nothing) except ``d`` within ±``half_width_deg`` ahead."""
    angles = laser.angle_min + laser.angle_increment * np.arange(laser.n_beams)
    angles = (angles + np.pi) % (2 * np.pi) - np.pi
    return np.where(np.abs(angles) <= np.radians(half_width_deg), d, np.inf)[None, :]


def _first_override(policy: SafetyPolicy, distances, v: float) -> int:
    """The first step at which the layer stops a robot commanded ``v`` forward, the scans
    ahead reading ``distances`` in turn."""
    from pipeline.evaluation.replay import safety_laser

    laser = safety_laser()
    layer = SafetyLayer(lambda r: np.tile([v, 0.0], (len(r), 1)), laser, 0, 0.1, policy)
    for k, d in enumerate(distances):
        out = layer(_ahead_scan(laser, d))
        if out[0, 0] < v:
            return k
    return -1


def test_the_forecast_stops_a_robot_before_a_person_walking_at_it_is_dangerous():
    # A person walks at a creeping robot at 1.2 m/s from 2 m: "dangerous" (0.5 m) now comes
    # at step 13; 0.5 s ahead it is forecast by about 1.08 m, at step 8.
    distances = 2.0 - 1.2 * 0.1 * np.arange(30)
    now_only = _first_override(SafetyPolicy(), distances, v=0.05)
    forecast = _first_override(SafetyPolicy(forecast_s=0.5), distances, v=0.05)
    assert distances[now_only] <= 0.5 < distances[now_only - 1]
    assert forecast < now_only and distances[forecast] > 1.0


def test_the_forecast_leaves_the_robots_own_approach_to_a_wall_to_the_state_now():
    # Driving at 0.3 m/s at a wall: the closing speed is the robot's own; it is not forecast
    # (the wall follower turns at its own distance), so both layers stop at the same step.
    distances = 2.0 - 0.3 * 0.1 * np.arange(60)
    now_only = _first_override(SafetyPolicy(), distances, v=0.3)
    forecast = _first_override(SafetyPolicy(forecast_s=0.5), distances, v=0.3)
    assert now_only == forecast and distances[now_only] <= 0.5


def test_forecast_nearest_extrapolates_only_what_closes_in():
    now = {"left_inner": np.array([1.0, 1.0, np.inf]), "left_outer": np.array([0.5, 0.5, 0.5])}
    before = {"left_inner": np.array([1.3, 1.03, 1.0]), "left_outer": np.array([0.4, 0.5, 0.5])}
    ahead = forecast_nearest(now, before, 0.3, np.zeros(3), 0.5, 2.0)
    np.testing.assert_allclose(ahead["left_inner"][:2], [0.5, 0.95])  # 1 m/s and 0.1 m/s in
    assert ahead["left_inner"][2] == np.inf  # nothing seen now: not forecast
    np.testing.assert_allclose(ahead["left_outer"], [0.5, 0.5, 0.5])  # moving off: unchanged
    # The robot's own speed is taken out: driving at 1/cos(22.5°) m/s explains the 1 m/s.
    own = forecast_nearest(now, before, 0.3, np.full(3, 1 / PART_COSINE["inner"]), 0.5, 2.0)
    assert own["left_inner"][0] == pytest.approx(1.0)


def test_the_layer_leaves_a_wall_follower_that_meets_no_danger_unchanged(repo_graph):
    # Issue 11: slowing at "avoidance needed" (where a wall follower always is) halved the UCI
    # rule's speed and cost it 2 of 20 runs in second_room; the stage's policy does not slow,
    # so with no person about, the rule behind the layer drives exactly the rule's path.
    import dataclasses

    from pipeline.evaluation.replay import safety_laser
    from pipeline.sim import load_scenario
    from pipeline.sim.controllers import UciWallFollower

    scenario = dataclasses.replace(load_scenario("second_room"), movers=())
    policy = SafetyPolicy(**repo_graph.params["replay_people"].policy)
    laser = safety_laser()
    paths = []
    for layered in (False, True):
        sim = BatchSim(scenario, 3, SonarRing(), rng=np.random.default_rng(2), laser=laser)
        rule = UciWallFollower()
        controller = SafetyLayer(rule, laser, 24, sim.dt, policy) if layered \
            else (lambda r, rule=rule: rule(r[:, :24]))
        paths.append(sim.run(controller, 450).poses)
        if layered:
            assert controller.slowed.sum() > 0  # it was in "avoidance needed" ...
            assert controller.overridden.sum() == 0  # ... and never dangerous
    np.testing.assert_array_equal(paths[0], paths[1])


# ---- yielding to what moves ahead (issue 11: SafetyPolicy.yield_range) -------------------

YIELD = dict(yield_range=1.6, moving_m=0.05, yield_turn=0.5)


def _wall_scan(laser, x_wall: float, pose: np.ndarray) -> np.ndarray:
    """(1, beams): a wall x = ``x_wall`` (world) seen from the laser at ``pose`` (x, y, th),
    heading +x; beams that miss it read +inf."""
    angles = laser.angle_min + laser.angle_increment * np.arange(laser.n_beams) + pose[2]
    c = np.cos(angles)
    r = np.where(c > 1e-6, (x_wall - pose[0]) / np.where(c > 1e-6, c, 1.0), np.inf)
    return np.where(r <= laser.range_max, r, np.inf)[None, :]


def test_motion_ahead_is_measured_after_the_robots_own_motion():
    from pipeline.evaluation.replay import safety_laser

    laser = safety_laser()
    layer = SafetyLayer(lambda r: np.zeros((len(r), 2)), laser, 0, 0.1, SafetyPolicy(**YIELD))
    then, now = np.array([[0.0, 0.0, 0.0]]), np.array([[0.1, 0.0, 0.0]])
    seen_then = _wall_scan(laser, 1.2, then[0])
    # The robot drove 0.1 m at a static wall: it came nearer, it did not move.
    assert not layer.moving_ahead(_wall_scan(laser, 1.2, now[0]), seen_then, now, then)[0]
    # The same scan twice from where the robot drove to: the wall came 0.1 m nearer.
    assert layer.moving_ahead(_wall_scan(laser, 1.2, then[0]), seen_then, now, then)[0]
    # Beyond yield_range it does not count.
    far_then = _wall_scan(laser, 2.5, then[0])
    assert not layer.moving_ahead(_wall_scan(laser, 2.5, then[0]), far_then, now, then)[0]


def _crossing(person: bool) -> Scenario:
    from pipeline.sim.movers import PathMover

    walls = polyline_segments(np.array([[0, 0], [8, 0], [8, 4], [0, 4]], float), True)
    movers = (PathMover(waypoints=np.array([[2.6, 0.4], [2.6, 3.6]]), speed=0.6, radius=0.25,
                        loop=False),) if person else ()
    return Scenario("crossing", Scene.build(walls, [1] * len(walls)), movers=movers)


def _swerver(readings: np.ndarray) -> np.ndarray:
    """A wall follower's reflex: something within 0.9 m ahead (sonars S11..S15) -> sharp right."""
    front = readings[:, 10:15].min(axis=1)
    return np.where((front <= 0.9)[:, None], [0.1, -1.0], [0.3, 0.0])


def _drive_across(policy: SafetyPolicy, person: bool = True):
    from pipeline.evaluation.replay import safety_laser

    laser = safety_laser()
    sim = BatchSim(_crossing(person), 1, SonarRing(), rng=np.random.default_rng(0), laser=laser,
                   start_poses=np.array([[0.6, 2.0, 0.0]]))
    layer = SafetyLayer(_swerver, laser, 24, sim.dt, policy)
    log = sim.run(layer, 150)
    return layer, log


def test_the_layer_waits_for_a_person_crossing_ahead_instead_of_swerving():
    # A person who does not look crosses the robot's lane 2 m ahead. Behind the plain layer
    # the reflex turns the robot off its lane; yielding, it stands still, the person passes,
    # and it drives on straight along its lane.
    def off_lane(log) -> float:
        """How far the robot left its lane (y = 2) before it got past x = 3.5 (all run if
        it never did)."""
        x, y = log.poses[:, 0, 0], log.poses[:, 0, 1]
        past = np.flatnonzero(x >= 3.5)
        return float(np.abs(y[:past[0] + 1 if len(past) else len(y)] - 2.0).max())

    plain, plain_log = _drive_across(SafetyPolicy())
    yielding, log = _drive_across(SafetyPolicy(**YIELD))
    assert plain.waiting.sum() == 0
    assert off_lane(plain_log) > 0.3
    assert yielding.waiting[0] >= 5 and yielding.yields[0] >= 1
    assert off_lane(log) < 0.02
    # (This walker does not look: once it is past the reflex's view the robot drives on and
    # may still touch its back; the people of replay_people who react keep off.)
    # Without the person the same robot never waits: the walls ahead do not move.
    alone, _ = _drive_across(SafetyPolicy(**YIELD), person=False)
    assert alone.waiting.sum() == 0


def test_a_flickering_danger_keeps_the_yield_timer_with_yield_hold():
    # A person pressed against a standing robot: "dangerous" and "avoidance needed" in turn.
    # The danger rule stands still for yield_s, then turns away; a clearing of one step
    # restarted its timer, so the robot stood still for good. With yield_hold_s it turns.
    from pipeline.evaluation.replay import safety_laser

    laser = safety_laser()
    scans = [_ahead_scan(laser, d) for d in (0.4, 0.7)]

    def turned(policy: SafetyPolicy) -> bool:
        layer = SafetyLayer(lambda r: np.tile([0.3, 0.0], (len(r), 1)), laser, 0, 0.1, policy)
        omegas = [layer(scans[k % 2])[0, 1] for k in range(60)]
        return bool(np.any(np.abs(omegas) > 0))

    assert not turned(SafetyPolicy(yield_s=2.0, hold_s=0.0))
    assert turned(SafetyPolicy(yield_s=2.0, hold_s=0.0, yield_hold_s=0.5))


CREEP = dict(YIELD, yield_speed=0.2, creep_person_m=0.6)


def _patch_run(policy: SafetyPolicy, distances) -> np.ndarray:
    """Commands (T, 2) of a layer over a controller that always swerves (sharp right), the
    scans showing one patch ahead at ``distances`` in turn (something walking at the robot)."""
    from pipeline.evaluation.replay import safety_laser

    laser = safety_laser()
    layer = SafetyLayer(lambda r: np.tile([0.1, -1.0], (len(r), 1)), laser, 0, 0.1, policy)
    return np.array([layer(_ahead_scan(laser, d))[0] for d in distances])


def test_yielding_with_yield_speed_creeps_straight_on_until_the_mover_is_near():
    # A person walks at the robot (0.05 m per step) from 1.5 m to 0.55 m ahead: the controller
    # would swerve all along. Standing, the yield gives v = 0; creeping, v = yield_speed with
    # the swerve still suppressed, until the mover is within creep_person_m: then it stands.
    distances = np.linspace(1.5, 0.55, 20)
    standing = _patch_run(SafetyPolicy(**YIELD), distances)
    creeping = _patch_run(SafetyPolicy(**CREEP), distances)
    waiting = np.flatnonzero(np.all(standing == 0.0, axis=1))
    assert len(waiting) >= 10  # the yield engaged (motion needs motion_lag_s of history)
    far = waiting[distances[waiting] > 0.65]
    near = waiting[distances[waiting] <= 0.6]
    assert len(far) >= 5 and len(near) >= 1
    np.testing.assert_allclose(creeping[far], np.tile([0.2, 0.0], (len(far), 1)))
    np.testing.assert_allclose(creeping[near], 0.0)
    # Before any motion was seen, both hand the controller's swerve through unchanged.
    np.testing.assert_allclose(creeping[0], [0.1, -1.0])


def test_creeping_keeps_the_lane_and_gets_on_while_a_person_crosses():
    # The crossing of the yield test: creeping, the robot keeps its lane as well as standing
    # does, and it is farther along the lane once the person has passed.
    standing, stood_log = _drive_across(SafetyPolicy(**YIELD))
    creeping, crept_log = _drive_across(SafetyPolicy(**CREEP))
    y = crept_log.poses[:, 0, 1]
    assert creeping.waiting[0] >= 5
    assert np.abs(y - 2.0).max() < 0.02
    assert crept_log.poses[-1, 0, 0] > stood_log.poses[-1, 0, 0] + 0.1
    # alone, creeping or not, it never yields (walls do not move)
    alone, _ = _drive_across(SafetyPolicy(**CREEP), person=False)
    assert alone.waiting.sum() == 0
