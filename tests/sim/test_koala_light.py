"""The light reflected by walls in the Koala simulator (pipeline/sim/koala_light.py): the
diffuse term of a matte wall obeys energy conservation."""

from __future__ import annotations

import numpy as np

from pipeline.sim.koala_light import diffuse_light, direct_light, mirror_light
from pipeline.sim.koala_scenario import parse_koala_scenario


def _carpet_wall(height: float):
    return parse_koala_scenario({
        "wall": [{"points": [[-6.0, 0.0], [6.0, 0.0]], "surface": "carpet", "height": height}],
        "light": [{"position": [0.0, 5.0], "height": 0.4}]}, "carpet_wall")


def test_a_lit_matte_wall_gives_a_facing_sensor_at_most_its_exitance():
    """A sensor 0.2 m in front of a long carpet wall, facing it, the lamp behind the sensor:
    a Lambertian wall of albedo ρ lit by at most E sends a sensor facing it at most ρ E
    (the exitance), however close; the diffuse term grows with the board's height (its area),
    and a matte wall gives no mirror image."""
    pos, facing = np.array([[0.0, 0.2]]), np.array([[0.0, -1.0]])
    values = {}
    for h in (0.15, 0.3):
        sc = _carpet_wall(h)
        e_wall = 1.0 / (5.0 ** 2)          # the lamp 5 m straight out, at the wall's nearest
        values[h] = float(diffuse_light(pos, facing, sc)[0])
        assert 0.0 < values[h] <= sc.diffuse[0] * e_wall
        assert direct_light(pos, facing, sc)[0] == 0.0    # the lamp is behind the sensor
        assert mirror_light(pos, facing, sc)[0] == 0.0
    assert values[0.3] > 1.5 * values[0.15]


def test_the_i_types_spot_lamp_has_the_e_lamps_power():
    """The I types' spot lamp concentrates the power of the E types' isotropic lamp in its beam:
    its emission integrated over all directions equals the isotropic lamp's (2π × intensity 1),
    so its on-axis intensity is 1 / mean((1 + cos θ) / 2)^k and not a free brightness."""
    from pipeline.sim.koala_light import emission
    from pipeline.sim.koala_scenario import load_koala_scenario

    e0 = load_koala_scenario("env_E0")
    theta = np.linspace(-np.pi, np.pi, 20001)[:-1]
    for env in ("env_I0", "env_I1", "env_I2"):
        sc = load_koala_scenario(env)
        axis = sc.light_aim[0]
        normal = np.array([-axis[1], axis[0]])
        towards = sc.lights[0] + np.cos(theta)[:, None] * axis + np.sin(theta)[:, None] * normal
        power = sc.light_intensity[0] * np.mean(emission(sc, np.zeros(len(theta), int), towards))
        assert sc.light_beam[0] > 0
        assert abs(power - e0.light_intensity[0]) < 1e-3 * e0.light_intensity[0]
        # and it is a spot: half its power within ±30° of the axis
        inside = np.abs(theta) <= np.radians(30.0)
        assert np.sum(emission(sc, np.zeros(inside.sum(), int), towards[inside])) > 0.5 * np.sum(
            emission(sc, np.zeros(len(theta), int), towards))


def _hall_term(sc, poses, **patch_kw):
    """(poses, 16) the hall walls' diffuse light (the diffuse term minus the boards' alone)."""
    import dataclasses

    from pipeline.sim.koala import KoalaWorld
    from pipeline.sim.koala_light import wall_patches

    boards = dataclasses.replace(sc, diffuse=np.where(sc.height > 0.75, 0.0, sc.diffuse))
    world = KoalaWorld(sc, np.random.default_rng(0))
    fine, base = wall_patches(sc, **patch_kw), wall_patches(boards)
    out = []
    for pose in poses:
        pos, ang = world.sensor_frames(pose)
        dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        out.append(diffuse_light(pos, dirs, sc, fine) - diffuse_light(pos, dirs, boards, base))
    return np.array(out)


def test_the_halls_coarse_patches_agree_with_fine_ones():
    """The hall's 1.5 m walls are cut into 0.5 m × 0.375 m patches (lit by the mean over
    0.125 m cells, seen with their visible height past the boards): on the stretch followed
    in the shadowed and lit types, every sensor's hall light is within 10 % of the brightest
    sensor's of 0.1 m × 0.1 m patches lit over 2.5 cm cells (measured: at most 7 % in H1, 1-4 %
    elsewhere). The hall light is there (the walls are not black)."""
    from pipeline.sim.koala_scenario import load_koala_scenario

    for env in ("E2", "F", "H0", "H1", "J"):
        sc = load_koala_scenario(f"env_{env}")
        x, y, th = sc.start
        poses = [np.array([x + dx, y, th + dt]) for dx in np.linspace(-0.5, 2.1, 5)
                 for dt in np.radians([-8.0, 8.0])]
        coarse = _hall_term(sc, poses)
        fine = _hall_term(sc, poses, tall_patch=0.1, row_height=0.1, sub_cell=0.025)
        assert fine.max() > 0.0
        err = np.abs(coarse - fine).max(axis=1) / fine.max(axis=1)
        assert err.max() < 0.10, (env, err.max())


def test_a_board_hides_only_the_lower_part_of_a_tall_wall_behind_it():
    """The visible fraction of a tall wall's row past a board equals a brute-force count of
    the heights whose straight path from the sensor clears the board (``occluded``), and is
    0 for a row wholly below the board's shadow line and 1 for a row above it."""
    from pipeline.sim.koala_light import SENSOR_HEIGHT, Patches, occluded, visible_fraction

    sc = parse_koala_scenario({
        "wall": [{"points": [[0.0, 1.0], [4.0, 1.0]], "surface": "hall", "height": 1.5},
                 {"points": [[0.0, 0.3], [4.0, 0.3]], "surface": "wood", "height": 0.3}],
        "light": [{"position": [2.0, 0.5]}]}, "board_before_a_wall")
    pos = np.array([[2.0, 0.0], [1.0, 0.1]])
    # Sensor 0 at 0.3 m before the board (fraction 0.3 of the way to the wall): the wall is hidden
    # below 0.05 + 0.25 / 0.3 = 0.883 m.
    rows = np.array([[0.2, 0.2], [0.8, 0.2], [1.2, 0.2]])   # (z, half) of three rows
    c = np.tile([[2.0, 1.0]], (3, 1))
    pt = Patches(c, np.tile([[0.0, -1.0]], (3, 1)), np.ones(3), np.zeros(3, np.int64),
                 rows[:, 0], np.ones(3), rows[:, 1], np.ones((3, 1)), np.ones((3, 1)))
    seen = visible_fraction(pos, pt, sc)
    assert seen[0, 0] == 0.0 and seen[0, 2] == 1.0
    assert abs(seen[0, 1] - (1.0 - 0.883333) / 0.4) < 1e-4
    for s in range(len(pos)):
        for p in range(3):
            zs = np.linspace(rows[p, 0] - rows[p, 1], rows[p, 0] + rows[p, 1], 4001)
            clear = ~occluded(np.tile(pos[s], (len(zs), 1)), np.tile(c[p], (len(zs), 1)),
                              np.full(len(zs), SENSOR_HEIGHT), zs, sc,
                              np.zeros(len(zs), np.int64))
            assert abs(seen[s, p] - clear.mean()) < 1e-3
    # Skipping the outer walls changes nothing: the same with every wall tested.
    assert np.array_equal(seen, visible_fraction(pos, pt._replace(outer=np.zeros(2)), sc))


def test_a_lit_tall_matte_wall_gives_a_facing_sensor_at_most_its_exitance():
    """A sensor 0.5 m before a long hall wall, facing it, the lamp behind the sensor: the
    wall's light is positive and at most ρ times the wall's brightest irradiance."""
    from pipeline.sim.koala_light import wall_patches

    sc = parse_koala_scenario({
        "wall": [{"points": [[-8.0, 0.0], [8.0, 0.0]], "surface": "hall", "height": 1.5}],
        "light": [{"position": [0.0, 3.0], "height": 0.4}]}, "hall_wall")
    pos, facing = np.array([[0.0, 0.5]]), np.array([[0.0, -1.0]])
    value = float(diffuse_light(pos, facing, sc)[0])
    e_max = float(wall_patches(sc, sub_cell=0.025).irradiance.max())
    assert 0.0 < value <= sc.diffuse[0] * e_max


def test_in_the_shadow_of_f_the_hall_light_comes_from_one_side():
    """F, the robot in the board's shadow (no lamp, no image): the brightest sensor is lit
    only by the hall's walls, on every pose of the stretch followed, and from the robot's
    right (Lum 1..3, the lit hall wall across the hall from the board: Lum 4 is ahead)."""
    from pipeline.models.bayesmap.interaction import lum_sectors
    from pipeline.sim.koala import SENSOR_ANGLES_DEG, KoalaWorld
    from pipeline.sim.koala_light import wall_patches
    from pipeline.sim.koala_scenario import load_koala_scenario

    sc = load_koala_scenario("env_F")
    world, patches = KoalaWorld(sc, np.random.default_rng(0)), wall_patches(sc)
    sectors = lum_sectors(np.asarray(SENSOR_ANGLES_DEG))
    x, y, th = sc.start
    for dx in np.linspace(-1.0, 1.6, 9):
        for dt in np.radians([-8.0, 0.0, 8.0]):
            pos, ang = world.sensor_frames(np.array([x + dx, y, th + dt]))
            dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
            assert direct_light(pos, dirs, sc).max() == 0.0
            e = diffuse_light(pos, dirs, sc, patches)
            assert e.max() > 0.0 and 1 <= sectors[int(np.argmax(e))] <= 3


def test_skipping_the_halls_walls_in_occlusion_changes_nothing():
    """The hall's four walls enclose everything else (``outer_walls``): no path from a sensor
    inside to a patch crosses them, so the visibility without testing them equals the one
    testing every wall, in the shadowed and lit types; the boards are not outer walls."""
    from pipeline.sim.koala import KoalaWorld
    from pipeline.sim.koala_light import outer_walls, visible_fraction, wall_patches
    from pipeline.sim.koala_scenario import load_koala_scenario

    for env in ("F", "H1", "I0"):
        sc = load_koala_scenario(f"env_{env}")
        outer = outer_walls(sc)
        assert np.all(outer[:4] != 0) and np.all(outer[4:] == 0)
        world, pt = KoalaWorld(sc, np.random.default_rng(0)), wall_patches(sc)
        for dx in (-1.0, 0.0, 1.5):
            pos, _ = world.sensor_frames(np.array([sc.start[0] + dx, sc.start[1], 0.1]))
            every = visible_fraction(pos, pt._replace(outer=np.zeros(len(outer))), sc)
            assert np.array_equal(visible_fraction(pos, pt, sc), every)
            assert 0.0 < every.mean() < 1.0   # the boards hide part of the hall
