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
