"""Closed-loop run metrics on synthetic trajectories with hand-computed answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.evaluation.closed_loop import (
    avoidance_fitness,
    contact_events,
    run_metrics,
    summarise_runs,
    wilson_interval,
)


def circle_run(turns: float, centre=(1.0, 2.0), radius: float = 1.0, n: int = 701):
    """Poses on a circle, ``turns`` turns, clockwise if positive; 10 Hz."""
    t = np.arange(n) * 0.1
    phi = -2 * math.pi * turns * np.linspace(0.0, 1.0, n)
    heading = phi - math.copysign(math.pi / 2, turns)
    poses = np.column_stack([centre[0] + radius * np.cos(phi), centre[1] + radius * np.sin(phi),
                             heading])
    commands = np.tile([0.2, 0.0], (n, 1))
    return t, poses, commands, np.zeros(n, bool)


def test_winding_is_a_diagnostic_clockwise_positive():
    t, poses, commands, contact = circle_run(3.5)
    m = run_metrics(t, poses, commands, contact, lap_centre=(1.0, 2.0), min_laps=0)
    assert m["winding_laps"] == pytest.approx(3.5)
    assert m["laps"] is None  # laps come from gates along a followed wall only
    assert m["distance_m"] == pytest.approx(2 * math.pi * 3.5, rel=1e-3)
    assert m["mean_speed"] == pytest.approx(2 * math.pi * 3.5 / 70.0, rel=1e-3)
    t, poses, commands, contact = circle_run(-3.5)
    m = run_metrics(t, poses, commands, contact, lap_centre=(1.0, 2.0), min_laps=0)
    assert m["winding_laps"] == pytest.approx(-3.5)
    m = run_metrics(t, poses, commands, contact, lap_centre=(1.0, 2.0), min_laps=0,
                    lap_direction="anticlockwise")  # right-wall following
    assert m["winding_laps"] == pytest.approx(3.5)


def test_lap_parameters():
    t, poses, commands, contact = circle_run(2.5)
    with pytest.raises(ValueError, match="contour"):
        run_metrics(t, poses, commands, contact, lap_centre=(1, 2))  # winding is no verdict
    m = run_metrics(t, poses, commands, contact, min_laps=0)
    assert m["laps"] is None and m["success"]
    with pytest.raises(ValueError, match="lap_direction"):
        run_metrics(t, poses, commands, contact, lap_centre=(1, 2), lap_direction="cw",
                    min_laps=0)


def test_collision_events_versus_contact_time():
    contact = np.array([0, 1, 1, 0, 0, 1, 0, 1, 1, 1], bool)
    t = np.arange(10) * 0.1
    poses, commands = np.zeros((10, 3)), np.zeros((10, 2))
    m = run_metrics(t, poses, commands, contact, min_laps=0)
    assert m["collisions"] == 3
    # Zero-order hold: intervals starting at samples 1, 2, 5, 7, 8 (the last sample has none).
    assert m["contact_time_s"] == pytest.approx(0.5)
    assert not m["success"]
    assert run_metrics(t, poses, commands, contact, min_laps=0, max_collisions=3)["success"]
    assert contact_events(np.array([1, 1, 0], bool)) == 1  # starting in contact counts
    assert contact_events(np.array([], bool)) == 0
    t = np.array([0.0, 0.1, 0.3, 0.6])
    m = run_metrics(t, np.zeros((4, 3)), np.zeros((4, 2)), [True, False, True, True],
                    min_laps=0)
    assert m["collisions"] == 2 and m["contact_time_s"] == pytest.approx(0.1 + 0.3)
    assert m["duration_s"] == pytest.approx(0.6)


def test_fitness_hand_computed():
    commands = np.array([[0.5, 0.0], [0.0, 1.0], [-0.5, 0.0], [0.5, 5.0]])
    proximity = np.array([[0.25, 0.1], [0.0, 0.5], [0.0, 0.0], [0.0, 0.0]])
    # b = (wheel + v_max) / (2 v_max), wheel = v -+ omega * 0.2 / 2, v_max 0.5:
    # 1: b = (1, 1), p 0.25 -> 0.75;  2: b = (0.4, 0.6), p 0.5 -> 0.5 (1 - sqrt 0.2) 0.5;
    # 3: b = (0, 0) -> 0;  4: wheels (0, 1.0) -> b = (0.5, 1 clipped) -> (1 - sqrt 0.5) 0.75.
    expected = [0.75, 0.25 * (1 - math.sqrt(0.2)), 0.0, (1 - math.sqrt(0.5)) * 0.75]
    assert avoidance_fitness(commands, proximity, 0.2, 0.5) == pytest.approx(np.mean(expected))
    t = np.arange(4) * 0.1
    m = run_metrics(t, np.zeros((4, 3)), commands, np.zeros(4, bool), proximity=proximity,
                    wheel_base=0.2, v_max=0.5, min_laps=0)
    assert m["fitness"] == pytest.approx(np.mean(expected))
    # Standing still in free space scores 0.5 under the [-v_max, v_max] -> [0, 1] mapping.
    assert avoidance_fitness(np.zeros((3, 2)), np.zeros((3, 4)), 0.2, 0.5) == 0.5


def test_wall_distance_statistics():
    t = np.arange(5) * 0.1
    wall = np.array([0.2, 0.4, np.nan, 0.6, 0.8])
    m = run_metrics(t, np.zeros((5, 3)), np.zeros((5, 2)), np.zeros(5, bool),
                    wall_distance=wall, band=(0.3, 0.7), min_laps=0)
    assert m["wall_distance_mean"] == pytest.approx(0.5)
    assert m["wall_distance_std"] == pytest.approx(math.sqrt(0.05))
    assert m["wall_in_band_fraction"] == pytest.approx(2 / 5)  # the unseen step is outside
    assert m["fitness"] is None


def test_input_checks():
    t = np.arange(3) * 0.1
    with pytest.raises(ValueError, match="poses must have shape"):
        run_metrics(t, np.zeros((3, 2)), np.zeros((3, 2)), np.zeros(3, bool), min_laps=0)
    with pytest.raises(ValueError, match="increase strictly"):
        run_metrics([0.0, 0.2, 0.1], np.zeros((3, 3)), np.zeros((3, 2)), np.zeros(3, bool),
                    min_laps=0)


def test_wilson_interval_known_values():
    assert wilson_interval(8, 10) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson_interval(50, 100) == pytest.approx((0.4038, 0.5962), abs=1e-4)
    assert wilson_interval(8, 10, confidence=0.99)[0] < 0.4902
    with pytest.raises(ValueError):
        wilson_interval(11, 10)


def test_summarise_runs():
    runs = []
    for k in range(5):
        t, poses, commands, contact = circle_run(3.5)
        contact[100:100 + k] = True  # k steps of contact: 0 or 1 collision
        runs.append(run_metrics(t, poses, commands, contact, lap_centre=(1.0, 2.0),
                                min_laps=0))
    runs[4]["collisions"] = 4  # doctored, for known quartiles: 0, 1, 1, 1, 4
    summary = summarise_runs(runs)
    assert summary["n_runs"] == 5 and summary["n_success"] == 1
    assert summary["success_rate"] == pytest.approx(0.2)
    assert summary["success_ci"] == pytest.approx(list(wilson_interval(1, 5)))
    col = summary["metrics"]["collisions"]
    assert (col["median"], col["q1"], col["q3"], col["n"]) == (1.0, 1.0, 1.0, 5)
    ct = summary["metrics"]["contact_time_s"]
    assert ct["median"] == pytest.approx(0.2) and ct["q1"] == pytest.approx(0.1)
    assert ct["q3"] == pytest.approx(0.3)
    assert "fitness" not in summary["metrics"]  # None in every run
    assert "success" not in summary["metrics"]
    with pytest.raises(ValueError, match="no runs"):
        summarise_runs([])
