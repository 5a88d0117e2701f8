"""Danger states on synthetic scans with obstacles at known angles and distances, and the real log.

Obstacles are placed with an angle computation written independently of the module (degrees,
modulo 360), on 180°, 240°, 270° and both kinds of 360° scanner, with and without a yaw offset.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest
from sklearn.tree import DecisionTreeClassifier

from pipeline.features.danger import (
    PARTS,
    STATE_NAMES,
    DangerParams,
    UncoveredPartError,
    classify_nearest,
    danger_features,
    danger_labels,
)
from pipeline.features.danger import label_frequencies as freqs
from pipeline.features.laser_sectors import UncoveredWarning

RMIN, RMAX = 0.02, 10.0
SCANNERS = {
    "180_sick": (361, -math.pi / 2, math.pi / 360),
    "240_hokuyo": (683, -2 * math.pi / 3, math.radians(240) / 682),
    "270": (1081, -3 * math.pi / 4, math.radians(270) / 1080),
    "360_0_2pi": (360, 0.0, 2 * math.pi / 360),
    "360_pm_pi": (360, -math.pi, 2 * math.pi / 360),
    # as a ROS message carries them: float32 angles, so -π/2 is a hair below -90°
    "180_float32": (512, float(np.float32(-math.pi / 2)), float(np.float32(math.pi / 512))),
}
LDS = SCANNERS["360_0_2pi"]
NOT_IN_VIEW, SAFE, AVOID, DANGEROUS, TERMINAL = range(5)


def robot_deg(n_beams: int, angle_min: float, inc: float, yaw: float = 0.0) -> np.ndarray:
    """Robot-frame beam angles in degrees in [-180, 180), computed without the module."""
    return (np.degrees(angle_min + inc * np.arange(n_beams) + yaw) + 180.0) % 360.0 - 180.0


def make_scan(scanner, obstacles=(), background=np.inf, yaw=0.0, halfwidth=2.0) -> np.ndarray:
    n, a0, inc = scanner
    ang = robot_deg(n, a0, inc, yaw)
    r = np.full((1, n), background, dtype=np.float32)
    for at, dist in obstacles:
        r[0, np.abs((ang - at + 180.0) % 360.0 - 180.0) <= halfwidth] = dist
    return r


def labels(r, scanner, params: DangerParams | None = None, yaw=0.0) -> pd.DataFrame:
    n, a0, inc = scanner
    return danger_labels(r, a0, inc, RMIN, RMAX, params or DangerParams(), yaw_offset=yaw)


def states(df: pd.DataFrame, i: int = 0) -> dict[str, int]:
    return {part: int(df[f"{part}_state"].iloc[i]) for part in PARTS}


# --- the published cases, on every scanner ---------------------------------------------------

CASES = [  # (angle°, distance m, part, state)
    (30.0, 0.4, "left_inner", DANGEROUS),
    (-60.0, 0.15, "right_outer", AVOID),  # 0.1 < 0.15 <= 0.2
    (60.0, 0.05, "left_outer", TERMINAL),
    (-20.0, 0.9, "right_inner", AVOID),
    (10.0, 0.1, "left_inner", TERMINAL),
    (75.0, 0.3, "left_outer", SAFE),  # would be dangerous in the inner part
    (-80.0, 3.0, "right_outer", SAFE),
    (-30.0, 2.0, "right_inner", SAFE),
]


@pytest.mark.parametrize("name", SCANNERS)
@pytest.mark.parametrize(("angle", "dist", "part", "state"), CASES)
def test_single_obstacle(name, angle, dist, part, state):
    df = labels(make_scan(SCANNERS[name], [(angle, dist)]), SCANNERS[name])
    expected = dict.fromkeys(PARTS, NOT_IN_VIEW) | {part: state}
    assert states(df) == expected
    assert df[f"{part}_d"].iloc[0] == np.float32(dist)
    side = part.split("_")[0]
    other = "right" if side == "left" else "left"
    assert df[f"{side}_state"].iloc[0] == state and df[f"{other}_state"].iloc[0] == NOT_IN_VIEW
    assert df["state"].iloc[0] == state


@pytest.mark.parametrize("name", SCANNERS)
def test_nothing_within_view_limit_is_not_in_view(name):
    scanner = SCANNERS[name]
    for background in (3.5, 5.0, 9.9, np.inf):
        df = labels(make_scan(scanner, background=background), scanner)
        assert df["state"].iloc[0] == NOT_IN_VIEW, background
    df = labels(make_scan(scanner, background=3.49), scanner)
    assert states(df) == dict.fromkeys(PARTS, SAFE)


@pytest.mark.parametrize("name", SCANNERS)
def test_too_close_in_the_right_inner_part_is_terminal(name):
    scanner = SCANNERS[name]
    df = labels(make_scan(scanner, [(-20.0, -np.inf)], background=2.0), scanner)
    assert df["right_inner_d"].iloc[0] == 0.0
    assert states(df) == dict.fromkeys(PARTS, SAFE) | {"right_inner": TERMINAL}
    assert df["state"].iloc[0] == TERMINAL


def test_too_close_is_terminal_even_where_range_min_would_not_be():
    # range_min 0.12 (an LDS) is beyond the outer terminal distance 0.05: -inf must not become it
    df = danger_labels(make_scan(LDS, [(70.0, -np.inf)]), 0.0, LDS[2], 0.12, 3.5)
    assert df["left_outer_state"].iloc[0] == TERMINAL


@pytest.mark.parametrize("name", SCANNERS)
def test_nan_and_out_of_range_readings_are_ignored(name):
    scanner = SCANNERS[name]
    df = labels(make_scan(scanner, background=np.nan), scanner)
    assert states(df) == dict.fromkeys(PARTS, NOT_IN_VIEW)
    assert np.isposinf(df[[f"{p}_d" for p in PARTS]].to_numpy()).all()
    # 0.0 ("no reading"), below range_min and beyond range_max: none of them is an obstacle
    r = make_scan(scanner, [(30.0, 0.0), (-30.0, 0.01), (60.0, 12.0), (-60.0, np.nan)],
                  background=2.0)
    assert states(labels(r, scanner)) == dict.fromkeys(PARTS, SAFE)


@pytest.mark.parametrize("name", ["360_0_2pi", "360_pm_pi", "270"])
def test_the_back_of_the_robot_is_ignored(name):
    scanner = SCANNERS[name]
    df = labels(make_scan(scanner, [(180.0, 0.05), (-120.0, 0.05), (125.0, 0.05)]), scanner)
    assert df["state"].iloc[0] == NOT_IN_VIEW


# --- worst, not last ----------------------------------------------------------------------------

@pytest.mark.parametrize("name", SCANNERS)
def test_state_is_the_worst_reading_not_the_last(name):
    scanner = SCANNERS[name]
    n, a0, inc = scanner
    ang = robot_deg(n, a0, inc)
    r = make_scan(scanner, [(10.0, 0.3)], background=3.0, halfwidth=0.6)
    in_left_inner = np.flatnonzero((ang >= 0) & (ang <= 45))
    last = in_left_inner[-1]
    assert r[0, last] == np.float32(3.0) and r[0, in_left_inner].min() == np.float32(0.3)
    # the published loop would label this part by its last beam: safe
    assert classify_nearest(r[0, last], "inner") == SAFE
    df = labels(r, scanner)
    assert df["left_inner_state"].iloc[0] == DANGEROUS
    assert df["left_inner_d"].iloc[0] == np.float32(0.3)


def test_side_and_scan_take_the_worst_part():
    # outer terminal with inner safe, and a left side worse than the right, in either beam order
    r = make_scan(LDS, [(60.0, 0.04), (20.0, 2.0), (-20.0, 0.7)], background=np.inf)
    df = labels(r, LDS)
    assert states(df) == {"left_inner": SAFE, "left_outer": TERMINAL,
                          "right_inner": AVOID, "right_outer": NOT_IN_VIEW}
    assert (df["left_state"].iloc[0], df["right_state"].iloc[0]) == (TERMINAL, AVOID)
    assert df["state"].iloc[0] == TERMINAL
    reversed_scan = labels(r[:, ::-1].copy(), (360, 2 * math.pi - LDS[2], -LDS[2]))
    pd.testing.assert_frame_equal(reversed_scan, df)


# --- boundaries -------------------------------------------------------------------------------

@pytest.mark.parametrize(("kind", "d", "state"), [
    ("inner", 0.0, TERMINAL), ("inner", 0.15, TERMINAL), ("inner", 0.1501, DANGEROUS),
    ("inner", 0.5, DANGEROUS), ("inner", 0.5001, AVOID), ("inner", 1.0, AVOID),
    ("inner", 1.0001, SAFE), ("inner", 3.4999, SAFE), ("inner", 3.5, NOT_IN_VIEW),
    ("inner", np.inf, NOT_IN_VIEW),
    ("outer", 0.05, TERMINAL), ("outer", 0.0501, DANGEROUS), ("outer", 0.1, DANGEROUS),
    ("outer", 0.1001, AVOID), ("outer", 0.2, AVOID), ("outer", 0.2001, SAFE),
    ("outer", 0.5, SAFE), ("outer", 3.5, NOT_IN_VIEW),
])
def test_thresholds_are_inclusive(kind, d, state):
    assert classify_nearest(d, kind) == state
    assert classify_nearest(np.float32(d), kind) == state  # in float32 too
    if d == 0.0:
        return  # a reading of 0.0 is a driver's "no reading", not an obstacle
    # and through a whole scan of float32 readings
    at = 20.0 if kind == "inner" else 70.0
    df = labels(make_scan(LDS, [(at, d)]), LDS)
    assert df[f"left_{kind}_state"].iloc[0] == state


def test_thresholds_are_rounded_to_the_readings_precision():
    # float32(0.15) = 0.150000006 > 0.15 in float64; a float64 threshold (e.g. read by numpy from
    # a config file) must still treat the float32 reading "0.15" as at the threshold.
    params = DangerParams(inner_terminal_m=np.float64(0.15), outer_dangerous_m=np.float64(0.1))
    assert classify_nearest(np.float32([0.15]), "inner", params)[0] == TERMINAL
    df = labels(make_scan(LDS, [(20.0, 0.15), (-70.0, 0.1)]), LDS, params)
    assert (df["left_inner_state"].iloc[0], df["right_outer_state"].iloc[0]) == (TERMINAL,
                                                                                 DANGEROUS)
    assert classify_nearest(np.float64(0.15000001), "inner", params) == DANGEROUS


def test_beams_on_a_part_boundary_count_in_both_parts():
    r = make_scan(LDS, [(45.0, 0.12)], halfwidth=0.1)  # one beam exactly at 45°
    assert np.count_nonzero(r < 1) == 1
    assert states(labels(r, LDS)) == dict.fromkeys(PARTS, NOT_IN_VIEW) | {
        "left_inner": TERMINAL, "left_outer": AVOID}
    ahead = labels(make_scan(LDS, [(0.0, 0.4)], halfwidth=0.1), LDS)  # dead ahead: both sides
    assert (ahead["left_state"].iloc[0], ahead["right_state"].iloc[0]) == (DANGEROUS, DANGEROUS)


# --- mounting and coverage --------------------------------------------------------------------

def test_yaw_offset_is_added_to_the_beam_angles():
    # a 360° scanner mounted facing the robot's left: scanner -60° is robot +30°
    yaw = math.radians(90)
    r = np.full((1, 360), np.inf, dtype=np.float32)
    r[0, 300] = 0.4  # scanner angle 300° = -60°
    assert states(labels(r, LDS, yaw=yaw)) == dict.fromkeys(PARTS, NOT_IN_VIEW) | {
        "left_inner": DANGEROUS}
    assert states(labels(r, LDS)) == dict.fromkeys(PARTS, NOT_IN_VIEW) | {
        "right_outer": SAFE}  # without the yaw: right outer, and 0.4 m is safe there


@pytest.mark.filterwarnings("ignore::pipeline.features.laser_sectors.UncoveredWarning")
@pytest.mark.parametrize("name", ["180_sick", "240_hokuyo", "360_pm_pi"])
@pytest.mark.parametrize("yaw_deg", [-30.0, 15.0, 180.0])
def test_obstacles_are_found_whatever_the_yaw(name, yaw_deg):
    scanner, yaw = SCANNERS[name], math.radians(yaw_deg)
    n, a0, inc = scanner
    ang = robot_deg(n, a0, inc, yaw)
    targets = [(a, d, p, s) for a, d, p, s in CASES
               if np.any(np.abs((ang - a + 180) % 360 - 180) <= 0.5)]
    if (name, yaw_deg) == ("180_sick", 180.0):
        # Facing backwards, a 180° scanner sees none of the cases (all within ±90° of ahead):
        # labelling must say the parts are uncovered, never answer "not in view".
        assert targets == []
        with pytest.raises(UncoveredPartError, match="yaw offset"):
            labels(np.ones((1, n)), scanner, yaw=yaw)
        return
    # Every other mount sees several cases (a rear-facing 240° scanner: those beyond ±60°).
    assert len(targets) >= 3, targets
    for angle, dist, part, state in targets:
        df = labels(make_scan(scanner, [(angle, dist)], yaw=yaw, halfwidth=0.5), scanner,
                    params=DangerParams(allow_uncovered=True), yaw=yaw)
        assert df[f"{part}_state"].iloc[0] == state, (angle, part)


def test_a_90_degree_scanner_cannot_label_the_outer_parts():
    narrow = (91, -math.pi / 4, math.pi / 180)  # -45°..+45°: the outer parts only touch it
    r = make_scan(narrow, [(30.0, 0.4)])
    with pytest.raises(UncoveredPartError, match=r"left_outer.*right_outer.*-45\.0°..45\.0°"):
        labels(r, narrow)
    with pytest.warns(UncoveredWarning, match="left_outer"):
        df = labels(r, narrow, DangerParams(allow_uncovered=True))
    assert states(df) == dict.fromkeys(PARTS, NOT_IN_VIEW) | {"left_inner": DANGEROUS}


def test_a_rear_facing_mount_names_the_uncovered_part_and_span():
    n, a0, inc = SCANNERS["180_sick"]
    with pytest.raises(UncoveredPartError, match=r"right_inner.*right_outer.*yaw offset"):
        danger_labels(np.ones((1, n)), a0, inc, RMIN, RMAX, yaw_offset=math.radians(90))


# --- parameters and outputs -------------------------------------------------------------------

def test_params_are_frozen_validated_and_change_the_states():
    with pytest.raises(AttributeError):
        DangerParams().view_limit_m = 5.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        DangerParams(inner_dangerous_m=0.1)  # below inner terminal
    with pytest.raises(ValueError):
        DangerParams(inner_deg=100.0, outer_deg=100.0)
    big = DangerParams(inner_avoid_m=2.0, view_limit_m=6.0, inner_deg=30.0, outer_deg=60.0)
    r = make_scan(LDS, [(20.0, 1.5), (40.0, 4.0)])
    assert states(labels(r, LDS, big)) == {"left_inner": AVOID, "left_outer": SAFE,
                                           "right_inner": NOT_IN_VIEW, "right_outer": NOT_IN_VIEW}


def test_columns_dtypes_and_rows_are_vectorised():
    cases = [make_scan(LDS, [(a, d)]) for a, d, _, _ in CASES]
    df = labels(np.vstack(cases), LDS)
    assert list(df.columns) == (
        [f"{p}_d" for p in PARTS] + [f"{p}_state" for p in PARTS]
        + ["left_state", "right_state", "state"]
    )
    assert all(df[c].dtype == np.int8 for c in df.columns if c.endswith("state"))
    assert len(df) == len(CASES)
    assert df["state"].tolist() == [s for *_, s in CASES]
    for i, r in enumerate(cases):
        pd.testing.assert_frame_equal(labels(r, LDS), df.iloc[[i]].reset_index(drop=True))


# --- frequencies -------------------------------------------------------------------------------

def test_label_frequencies_include_absent_states():
    f = freqs(np.array([1, 1, 2, 1], dtype=np.int8))
    assert list(f) == list(STATE_NAMES.values())
    assert f["in_view_safe"] == {"state": 1, "count": 3, "share": 0.75}
    assert f["terminal"] == {"state": 4, "count": 0, "share": 0.0}
    assert sum(v["count"] for v in f.values()) == 4
    assert freqs(pd.Series([], dtype="int8"))["not_in_view"]["count"] == 0
    for bad in ([5], [-1], [1.5], [np.nan]):
        with pytest.raises(ValueError):
            freqs(bad)


# --- features ----------------------------------------------------------------------------------

def test_features_clip_percentile_and_count():
    r = make_scan(LDS, [(20.0, 0.4)], background=2.0, halfwidth=2.0)  # 5 beams at 0.4
    r[0, 300:305] = np.nan  # right outer
    f = danger_features(r, 0.0, LDS[2], RMIN, RMAX)
    assert not any("state" in c for c in f.columns)
    assert f["left_inner_nearest"].iloc[0] == np.float32(0.4)
    assert f["left_inner_n_close"].iloc[0] == 5
    expected_p10 = np.nanpercentile(np.minimum(r[0, 0:46].astype(np.float64), 3.5), 10)
    assert f["left_inner_p10"].iloc[0] == pytest.approx(expected_p10, rel=1e-6)
    far = danger_features(make_scan(LDS), 0.0, LDS[2], RMIN, RMAX)
    assert (far.filter(like="nearest") == 3.5).all(axis=None)
    assert (far.filter(like="p10") == 3.5).all(axis=None)
    assert (far.filter(like="n_close") == 0).all(axis=None)


def test_features_determine_the_labels():
    rng = np.random.default_rng(0)
    n_scans = 600
    wall = rng.uniform(1.0, 8.0, size=(n_scans, 1))  # one background distance per scan
    r = (wall + rng.uniform(0.0, 0.5, size=(n_scans, 360))).astype(np.float32)
    r[rng.random(r.shape) < 0.05] = np.nan
    r[rng.random(r.shape) < 0.3] = np.inf
    rows = np.repeat(np.arange(n_scans), 4)
    beams = rng.integers(-90, 91, size=rows.size) % 360  # four obstacles in the front 180°
    r[rows, beams] = np.exp(rng.uniform(np.log(0.03), np.log(4.0), size=rows.size))
    r[rng.random(r.shape) < 0.0005] = -np.inf
    df = danger_labels(r, 0.0, LDS[2], RMIN, RMAX)
    f = danger_features(r, 0.0, LDS[2], RMIN, RMAX)
    for part in PARTS:
        kind = part.split("_")[1]
        np.testing.assert_array_equal(classify_nearest(f[f"{part}_nearest"].to_numpy(), kind),
                                      df[f"{part}_state"].to_numpy())
    for part in PARTS:  # every part takes all five states somewhere in the sample
        assert df[f"{part}_state"].nunique() == 5, part
    tree = DecisionTreeClassifier(random_state=0).fit(f, df["state"])
    assert tree.score(f, df["state"]) == 1.0


# --- the real log --------------------------------------------------------------------------------

def test_real_log_danger_states(real_scans):
    scans, (a0, inc, rmin, rmax) = real_scans
    assert scans.shape == (1265, 512)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a 180° scanner covers all four parts
        df = danger_labels(scans, a0, inc, rmin, rmax)
        feats = danger_features(scans, a0, inc, rmin, rmax)
    valid = scans[np.isfinite(scans) & (scans >= rmin) & (scans <= rmax)]
    closest = valid.min()
    assert closest == pytest.approx(0.511, abs=1e-6)  # the README: people walking past
    assert df[[f"{p}_d" for p in PARTS]].to_numpy().min() == closest
    f = freqs(df["state"])
    # 0.511 m is beyond every "dangerous" distance (0.5 inner, 0.1 outer): never 3 or 4,
    # and within the inner avoidance distance (1.0), which people walking past do enter.
    assert f["dangerous"]["count"] == 0 and f["terminal"]["count"] == 0
    assert f["in_view_safe"]["count"] > 0 and f["avoidance_needed"]["count"] > 0
    assert f["in_view_safe"]["count"] > f["avoidance_needed"]["count"]
    assert sum(v["count"] for v in f.values()) == 1265
    assert sum(v["share"] for v in f.values()) == pytest.approx(1.0)
    # outer parts need d <= 0.2 m for avoidance: never in this log
    assert df[["left_outer_state", "right_outer_state"]].to_numpy().max() == SAFE
    tree = DecisionTreeClassifier(max_depth=4, random_state=0).fit(feats, df["state"])
    assert tree.score(feats, df["state"]) == 1.0


def test_an_offset_scanner_is_labelled_by_distance_from_the_robots_centre():
    """0.5 m ahead of a laser mounted 0.3 m ahead of the centre is 0.8 m from the centre:
    avoidance needed, not dangerous (d <= 0.5) as the bare reading would say."""
    sick = (181, -math.pi / 2, math.pi / 180)
    r = np.full((1, 181), np.inf, np.float32)
    r[0, 90] = 0.5  # dead ahead: both inner parts
    assert labels(r, sick).loc[0, "left_inner_state"] == DANGEROUS
    shifted = danger_labels(r, sick[1], sick[2], 0.02, 5.6, laser_xy=(0.3, 0.0))
    assert shifted.loc[0, "left_inner_d"] == pytest.approx(0.8)
    assert shifted.loc[0, "state"] == AVOID
    features = danger_features(r, sick[1], sick[2], 0.02, 5.6, laser_xy=(0.3, 0.0))
    assert features.loc[0, "right_inner_nearest"] == pytest.approx(0.8)
    assert features.loc[0, "left_outer_nearest"] == DangerParams().view_limit_m
    # A reading of the laser's +90° beam, 0.4 m away, is at 53° from the centre: outer part.
    r[0, 90], r[0, 180] = np.inf, 0.04
    shifted = danger_labels(r, sick[1], sick[2], 0.02, 5.6, laser_xy=(0.03, 0.0))
    assert shifted.loc[0, "left_outer_d"] == pytest.approx(0.05)
    assert shifted.loc[0, "left_outer_state"] == TERMINAL
