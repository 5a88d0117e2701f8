"""Laser coarse coding on synthetic scans from 180°, 240°, 270° and 360° scanners, and the real log.

The synthetic scans place obstacles at known robot-frame angles with an angle computation that is
written independently of the module (degrees, modulo 360), so a wrong wrap or sign shows up.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from pipeline.features.laser_sectors import (
    TOO_CLOSE_DISTANCE,
    SectorCoder,
    UncoveredWarning,
    beam_angles,
    covered_sectors,
    rep117_distances,
    sector_edges,
    sector_features,
    sector_index,
    sector_names,
)

RMIN, RMAX = 0.02, 5.6
#: name -> (n_beams, angle_min, angle_increment)
SCANNERS = {
    "180_sick": (361, -math.pi / 2, math.pi / 360),
    "240_hokuyo": (683, -2 * math.pi / 3, math.radians(240) / 682),
    "270": (1081, -3 * math.pi / 4, math.radians(270) / 1080),
    "360_0_2pi": (360, 0.0, 2 * math.pi / 360),
    "360_pm_pi": (360, -math.pi, 2 * math.pi / 360),
}
HOKUYO = SCANNERS["240_hokuyo"]


def robot_deg(n_beams: int, angle_min: float, inc: float, yaw: float = 0.0) -> np.ndarray:
    """Robot-frame beam angles in degrees in [-180, 180), computed without the module."""
    return (np.degrees(angle_min + inc * np.arange(n_beams) + yaw) + 180.0) % 360.0 - 180.0


def make_scan(scanner, obstacles=(), background=np.inf, yaw=0.0, halfwidth=1.0) -> np.ndarray:
    """One float32 scan: ``background`` everywhere, ``dist`` within ``halfwidth``° of each
    (robot-frame angle in degrees, dist) obstacle."""
    n, a0, inc = scanner
    ang = robot_deg(n, a0, inc, yaw)
    r = np.full((1, n), background, dtype=np.float32)
    for at, dist in obstacles:
        diff = (ang - at + 180.0) % 360.0 - 180.0
        r[0, np.abs(diff) <= halfwidth] = dist
    return r


def features(r, scanner, **kw) -> np.ndarray:
    n, a0, inc = scanner
    assert r.shape[1] == n
    return sector_features(r, a0, inc, RMIN, RMAX, **kw)


# --- angles ---------------------------------------------------------------------------------

def test_beam_angles_wrap_to_minus_pi_pi():
    a = beam_angles(360, 0.0, 2 * math.pi / 360)
    assert a.min() > -math.pi and a.max() <= math.pi
    assert np.degrees(a[90]) == pytest.approx(90.0)
    assert np.degrees(a[180]) == pytest.approx(180.0)  # straight behind is +π, not -π
    assert np.degrees(a[270]) == pytest.approx(-90.0)
    assert np.degrees(beam_angles(360, -math.pi, 2 * math.pi / 360)[0]) == pytest.approx(180.0)


def test_beam_angles_yaw_offset_and_negative_increment():
    a = beam_angles(3, 0.0, math.radians(10), yaw_offset=math.radians(175))
    np.testing.assert_allclose(np.degrees(a), [175.0, -175.0, -165.0])
    np.testing.assert_allclose(np.degrees(beam_angles(3, 0.5, -0.25)), np.degrees([0.5, 0.25, 0]))
    with pytest.raises(ValueError, match="angle_increment"):
        beam_angles(3, 0.0, 0.0)


def test_default_sectors_are_eleven_of_about_22_degrees_right_to_left():
    coder = SectorCoder()
    assert (coder.n_sectors, coder.fov_deg, coder.reduce, coder.clip) == (11, 240.0, "mean", 1.5)
    edges = np.degrees(sector_edges(11, 240.0))
    np.testing.assert_allclose(np.diff(edges), 240 / 11)
    assert np.diff(edges)[0] == pytest.approx(21.818, abs=1e-3)
    assert edges[0] == pytest.approx(-120) and edges[-1] == pytest.approx(120)
    assert sector_names(11)[0] == "sector_00" and sector_names(11)[-1] == "sector_10"
    assert sector_names(101)[0] == "sector_000" and sector_names(101)[-1] == "sector_100"


def test_hokuyo_beams_fill_sectors_evenly():
    # 682 increments / 11 sectors = 62 beams each; beams on an edge go to the left-hand sector,
    # and the last beam (+120°, closed end) to the last sector.
    n, a0, inc = HOKUYO
    idx = sector_index(beam_angles(n, a0, inc), 11, 240.0)
    assert (idx >= 0).all()
    assert np.bincount(idx).tolist() == [62] * 10 + [63]
    assert np.all(np.diff(idx) >= 0)  # beams go right to left, so do sectors


# --- values ---------------------------------------------------------------------------------

def test_mean_and_min_of_a_sector():
    r = make_scan(HOKUYO, [(0.0, 0.2)], background=1.0, halfwidth=0.1)  # one beam at 0°
    assert (r == np.float32(0.2)).sum() == 1
    mean = features(r, HOKUYO)
    low = features(r, HOKUYO, reduce="min")
    expected = np.ones(11)
    expected[5] = (61 * 1.0 + np.float32(0.2)) / 62
    np.testing.assert_allclose(mean[0], expected)
    expected[5] = np.float32(0.2)
    np.testing.assert_allclose(low[0], expected)


def test_clip_counts_far_and_no_return_as_clip():
    far = features(make_scan(HOKUYO, background=3.0), HOKUYO)
    none = features(make_scan(HOKUYO, background=np.inf), HOKUYO)
    np.testing.assert_array_equal(far, np.full((1, 11), 1.5))
    np.testing.assert_array_equal(none, np.full((1, 11), 1.5))
    r = make_scan(HOKUYO, background=1.0)
    r[0, 124 + 31:186] = np.inf  # second half of sector 2 (beams 124..185): no return
    assert features(r, HOKUYO)[0, 2] == pytest.approx(1.25)
    assert features(r, HOKUYO, no_return="ignore")[0, 2] == pytest.approx(1.0)
    assert features(r, HOKUYO, clip=0.8)[0, 2] == pytest.approx(0.8)


def test_too_close_counts_as_zero():
    r = make_scan(HOKUYO, background=1.0)
    r[0, 200] = -np.inf  # sector 3
    assert TOO_CLOSE_DISTANCE == 0.0
    assert features(r, HOKUYO)[0, 3] == pytest.approx(61 / 62)
    assert features(r, HOKUYO, reduce="min")[0, 3] == 0.0


def test_invalid_readings_are_ignored_or_as_chosen():
    r = make_scan(HOKUYO, background=1.0)
    r[0, 250] = np.nan
    r[0, 251] = 0.0  # driver's "no reading"
    r[0, 252] = 7.0  # beyond range_max
    r[0, 253] = 0.01  # below range_min
    assert features(r, HOKUYO)[0, 4] == pytest.approx(1.0)
    assert features(r, HOKUYO, reduce="min")[0, 4] == pytest.approx(1.0)
    # as no return: three readings count as 1.5, NaN is still ignored
    assert features(r, HOKUYO, invalid="no_return")[0, 4] == pytest.approx((58 + 4.5) / 61)
    with pytest.raises(ValueError, match="outside"):
        features(r, HOKUYO, invalid="raise")


def test_zero_is_invalid_even_when_range_min_is_zero():
    d = rep117_distances(np.array([[0.0, 0.5, -np.inf, np.inf]]), 0.0, 5.0)
    np.testing.assert_array_equal(d[0, 1:], [0.5, 0.0, np.inf])
    assert np.isnan(d[0, 0])


def test_float32_range_limits_keep_the_limit_readings():
    r = np.array([[np.float32(0.02), np.float32(5.6)]], dtype=np.float32)
    d = rep117_distances(r, 0.02, 5.6)  # python floats, as in a config file
    np.testing.assert_array_equal(d, r.astype(np.float64))


def test_sector_with_no_valid_reading_reads_clip_not_nan():
    r = make_scan(HOKUYO, background=1.0)
    r[0, 62 * 6:62 * 7] = np.nan  # all of sector 6
    out = features(r, HOKUYO)
    assert out[0, 6] == 1.5
    assert np.isfinite(out).all()


def test_sector_order_is_right_to_left():
    r = make_scan(HOKUYO, [(-90.0, 0.3), (90.0, 0.6)])
    low = features(r, HOKUYO, reduce="min")[0]
    assert low[1] == pytest.approx(0.3)  # -90° lies in [-98.2°, -76.4°): right-hand side
    assert low[9] == pytest.approx(0.6)
    assert np.count_nonzero(low < 1.5) == 2


def test_scans_are_independent_rows():
    r = np.vstack([make_scan(HOKUYO, [(a, 0.5)]) for a in (-100, -50, 0, 50, 100)])
    out = features(r, HOKUYO, reduce="min")
    for i in range(len(r)):
        np.testing.assert_array_equal(out[i], features(r[i:i + 1], HOKUYO, reduce="min")[0])
    assert np.argmin(out, axis=1).tolist() == [0, 3, 5, 7, 10]


@pytest.mark.parametrize("name", ["240_hokuyo", "270", "360_0_2pi", "360_pm_pi"])
def test_front_sectors_agree_across_scanners_that_cover_them(name):
    scanner = SCANNERS[name]
    r = make_scan(scanner, [(-45.0, 0.4), (15.0, 0.9)], halfwidth=3.0)  # sector centres
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        low = features(r, scanner, n_sectors=6, fov_deg=180.0, reduce="min")[0]
    np.testing.assert_allclose(low, [1.5, np.float32(0.4), 1.5, np.float32(0.9), 1.5, 1.5])


def test_360_scanner_conventions_give_the_same_sectors_including_the_back():
    world = [(-170.0, 0.3), (170.0, 0.5), (22.5, 1.0), (-67.5, 0.7)]
    outs = {}
    for name in ("360_0_2pi", "360_pm_pi"):
        scanner = SCANNERS[name]
        outs[name] = features(make_scan(scanner, world), scanner, n_sectors=8, fov_deg=360.0,
                              reduce="min")[0]
    np.testing.assert_array_equal(outs["360_0_2pi"], outs["360_pm_pi"])
    np.testing.assert_allclose(
        outs["360_pm_pi"], np.float32([0.3, 1.5, 0.7, 1.5, 1.0, 1.5, 1.5, 0.5])
    )


def test_front_180_of_a_0_to_2pi_scanner_ignores_the_back():
    scanner = SCANNERS["360_0_2pi"]
    r = make_scan(scanner, [(-30.0, 0.4), (180.0, 0.1), (-100.0, 0.1)])
    out = features(r, scanner, n_sectors=4, fov_deg=180.0, reduce="min")[0]
    np.testing.assert_allclose(out, [1.5, np.float32(0.4), 1.5, 1.5])


def test_yaw_offset_rotates_the_scanner_into_the_robot_frame():
    scanner = SCANNERS["360_0_2pi"]
    yaw = math.radians(90)  # the scanner's forward axis points to the robot's left
    r = make_scan(scanner, [(-45.0, 0.4)], yaw=yaw)  # placed at robot -45° = scanner -135°
    assert r[0, 225] == np.float32(0.4)
    with_yaw = features(r, scanner, n_sectors=6, fov_deg=180.0, reduce="min", yaw_offset=yaw)
    without = features(r, scanner, n_sectors=6, fov_deg=180.0, reduce="min")
    assert with_yaw[0, 1] == np.float32(0.4) and np.count_nonzero(with_yaw < 1.5) == 1
    assert np.all(without == 1.5)  # unrotated, the obstacle is behind-right, outside the fov


def test_yaw_offset_changes_what_is_covered():
    n, a0, inc = SCANNERS["180_sick"]
    yaw = math.pi / 2  # a 180° scanner facing left covers robot 0..180°
    assert covered_sectors(beam_angles(n, a0, inc, yaw), 4, 360.0).tolist() == [
        False, False, True, True]
    r = make_scan(SCANNERS["180_sick"], [(45.0, 0.3)], yaw=yaw)
    with pytest.warns(UncoveredWarning, match=r"sector_00.*sector_01.*yaw offset \+90"):
        out = sector_features(r, a0, inc, RMIN, RMAX, n_sectors=4, fov_deg=360.0, reduce="min",
                              yaw_offset=yaw)
    assert np.isnan(out[0, :2]).all()
    np.testing.assert_allclose(out[0, 2:], [np.float32(0.3), 1.5])


# --- coverage --------------------------------------------------------------------------------

def test_240_fov_from_a_180_scanner_warns_and_gives_nan_columns():
    scanner = SCANNERS["180_sick"]
    r = make_scan(scanner, [(0.0, 0.5)])
    with pytest.warns(UncoveredWarning, match=r"sector_00 \(-120\.0°..-98\.2°\).*sector_10.*"
                                              r"-90\.0°..90\.0°"):
        out = features(r, scanner)
    assert np.isnan(out[:, [0, 10]]).all()
    assert np.isfinite(out[:, 1:10]).all()
    with pytest.raises(ValueError, match="not covered"):
        features(r, scanner, uncovered="raise")


def test_a_scanner_covering_the_fov_raises_no_warning():
    for name in ("240_hokuyo", "270", "360_0_2pi", "360_pm_pi"):
        scanner = SCANNERS[name]
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert np.isfinite(features(make_scan(scanner), scanner)).all()


# --- parameters -------------------------------------------------------------------------------

@pytest.mark.parametrize("kw", [
    {"reduce": "median"}, {"fov_deg": 0.0}, {"fov_deg": 400.0}, {"clip": 0.0},
    {"clip": np.inf}, {"n_sectors": 0}, {"no_return": "zero"}, {"invalid": "keep"},
    {"uncovered": "ignore"},
])
def test_bad_parameters_raise(kw):
    with pytest.raises(ValueError):
        features(make_scan(HOKUYO), HOKUYO, **kw)


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="shape"):
        sector_features(np.ones((2, 3, 4)), 0.0, 0.1, RMIN, RMAX)
    with pytest.raises(ValueError, match="range_min"):
        sector_features(np.ones((2, 3)), 0.0, 0.1, 1.0, 0.5)


# --- the real log -------------------------------------------------------------------------------

def test_real_log_sectors(real_scans):
    scans, (a0, inc, rmin, rmax) = real_scans
    assert scans.shape == (1265, 512)
    with pytest.warns(UncoveredWarning, match="sector_00.*sector_10"):
        mean = sector_features(scans, a0, inc, rmin, rmax)
    with pytest.warns(UncoveredWarning):
        low = sector_features(scans, a0, inc, rmin, rmax, reduce="min")
    assert np.isnan(mean[:, [0, 10]]).all() and np.isnan(low[:, [0, 10]]).all()
    inner_mean, inner_min = mean[:, 1:10], low[:, 1:10]
    assert np.isfinite(inner_mean).all() and (inner_mean <= 1.5).all()
    assert (inner_min <= inner_mean + 1e-12).all()
    # the closest return in the log is 0.511 m, just ahead: the centre sector sees it
    assert inner_min.min() == pytest.approx(0.511, abs=1e-6)
    assert np.unravel_index(inner_min.argmin(), inner_min.shape)[1] + 1 == 5
    assert (inner_min < 1.5).any(axis=0).sum() >= 5  # people pass through most sectors


# --- a scanner off the robot's centre --------------------------------------------------------

SICK = (181, -math.pi / 2, math.pi / 180)  # 1° apart, right to left


def test_an_offset_scanner_measures_from_the_robots_centre():
    """Laser 0.3 m ahead of the centre. The 0.4 m reading of its +90° beam is the point
    (0.3, 0.4): 0.5 m from the centre at 53.13°; the 0.2 m reading of its +60° beam is
    (0.4, 0.1732): 0.43589 m at 23.41°, so it moves from the outer-left to the inner-left sector."""
    r = np.full((1, 181), np.inf, np.float32)
    r[0, 180], r[0, 150] = 0.4, 0.2
    kw = dict(n_sectors=4, fov_deg=180.0, reduce="min")
    assert features(r, SICK, **kw).tolist() == [[1.5, 1.5, 1.5, pytest.approx(0.2)]]
    shifted = features(r, SICK, laser_xy=(0.3, 0.0), **kw)
    assert shifted.tolist() == [[1.5, 1.5, pytest.approx(0.43589, abs=1e-5),
                                 pytest.approx(0.5, abs=1e-6)]]


def test_offset_sector_means_match_a_reading_by_reading_reference():
    rng = np.random.default_rng(3)
    r = rng.uniform(0.05, 3.0, size=(6, 181)).astype(np.float32)
    r[rng.random(r.shape) < 0.1] = np.inf
    r[rng.random(r.shape) < 0.05] = np.nan
    xy, yaw = (-0.15, 0.1), 0.2
    coder = SectorCoder(n_sectors=7, fov_deg=180.0, uncovered="warn")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UncoveredWarning)
        got = coder.transform(r, SICK[1], SICK[2], RMIN, RMAX, yaw_offset=yaw, laser_xy=xy)
        covered = ~np.isnan(coder.transform(r, SICK[1], SICK[2], RMIN, RMAX, yaw_offset=yaw))[0]
    edges = np.linspace(-90.0, 90.0, 8)
    expected = np.full((6, 7), 1.5)
    for i in range(6):
        values: list[list[float]] = [[] for _ in range(7)]
        for j in range(181):
            a = SICK[1] + j * SICK[2] + yaw
            d = float(r[i, j])
            if math.isnan(d):
                continue
            if math.isinf(d):
                bearing, dist = math.degrees(a), math.inf
            else:
                px, py = xy[0] + d * math.cos(a), xy[1] + d * math.sin(a)
                bearing, dist = math.degrees(math.atan2(py, px)), math.hypot(px, py)
            k = int(np.searchsorted(edges, bearing, side="right")) - 1
            if bearing == 90.0:
                k = 6
            if 0 <= k < 7:
                values[k].append(min(dist, 1.5))
        for k in range(7):
            if values[k]:
                expected[i, k] = np.mean(values[k])
    expected[:, ~covered] = np.nan
    np.testing.assert_allclose(got, expected, rtol=1e-9)


def test_a_centred_scanner_gives_the_same_sectors_either_way():
    r = np.random.default_rng(4).uniform(0.05, 3.0, size=(5, 181)).astype(np.float32)
    coder = SectorCoder(n_sectors=5, fov_deg=180.0)
    a = coder.transform(r, SICK[1], SICK[2], RMIN, RMAX)
    b = coder.transform(r, SICK[1], SICK[2], RMIN, RMAX, laser_xy=(0.0, 0.0))
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="laser_xy must be finite"):
        coder.transform(r, SICK[1], SICK[2], RMIN, RMAX, laser_xy=(math.nan, 0.0))
