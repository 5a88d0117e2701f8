"""Encounter lanes: people's tracks meet the robot as designed, lanes do not see each other."""

from __future__ import annotations

import numpy as np

from pipeline.planning.encounter_runs import drive_lanes
from pipeline.planning.encounters import PERSON_RADIUS, WAYFINDER, Encounter, lanes, person_track


def test_person_passes_at_the_designed_distance():
    for angle, side in ((0.0, 1), (30.0, -1), (40.0, 1)):
        e = Encounter(robot_speed=0.3, person_speed=1.0, angle_deg=angle, side=side,
                      miss_m=0.4, meet_s=5.0)
        start = np.array([1.0, 0.0, 0.0])
        a, b = person_track(e, start, 10.0, WAYFINDER.radius)
        t = np.linspace(0, 10, 2001)
        person = a + (b - a) * (t / 10.0)[:, None]
        robot = np.column_stack([1.0 + 0.3 * t, np.zeros_like(t)])
        gap = np.hypot(*(person - robot).T)
        k = int(np.argmin(gap))
        assert abs(t[k] - 5.0) < 0.05
        assert abs(gap[k] - (0.4 + WAYFINDER.radius + PERSON_RADIUS)) < 1e-3
        assert np.sign(person[k, 1] - robot[k, 1]) == side


def test_collision_course_makes_contact_and_safe_one_does_not():
    encounters = [Encounter(miss_m=-1.0, person_speed=1.0), Encounter(miss_m=1.0),
                  Encounter(kind="none")]
    rec = drive_lanes(encounters, 6.0, 0.1, np.random.default_rng(0))
    assert rec.contact[:, 0].any() and not rec.contact[:, 1].any()
    assert not rec.contact[:, 2].any()
    # the lane without a person sees only its own walls (1.5 m away) and nothing else
    finite = rec.ranges[:, 2][np.isfinite(rec.ranges[:, 2])]
    assert finite.min() > 1.4
    scenario, starts, ys = lanes(encounters, 6.0)
    assert np.all(np.diff(ys) >= 8.0) and len(scenario.movers) == 2
