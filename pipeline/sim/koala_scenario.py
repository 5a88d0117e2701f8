"""Koala scenarios for the Bayesian-map experiments: walls with a surface and a height, point
lights and a pushable ball, read from ``pipeline/sim/scenarios_bayesmap/<name>.toml``.

Kept apart from ``scenario.py`` (whose format has no surface or height): the light model needs
each wall's reflectance, whether it reflects as a mirror or diffusely, and its height (a wall
lower than the lamp casts a shadow of finite length). Lengths in metres, angles in degrees.

File layout::

    name = "..."; description = "..."
    [[wall]]  points = [[x, y], ...], closed = false, surface = "white", height = 0.5
    [[light]] position = [x, y], intensity = 1.0, height = 0.3,
              aim = [x, y], beam_exponent = 0.0   # a spot lamp: emission ((1 + cos θ) / 2)^k
                                                    # at θ off the axis towards ``aim``
    [ball]    position = [x, y], radius = 0.06            # optional
    [start]   pose = [x, y, theta_deg]

Surfaces (``SURFACES``) give the infrared reflectance (proximity reading scale) and the visible
light reflected, split into a specular (mirror-image source) and a diffuse (Lambertian) part.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.params import close_match_hint
from pipeline.sim.geometry import polyline_segments

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios_bayesmap"
#: The scenario files are code: a changed world re-runs the stages that load it.
DATA_FILES = ("scenarios_bayesmap/*.toml",)


@dataclass(frozen=True)
class Surface:
    """``ir``: proximity reflectance (1 = white board); ``specular`` / ``diffuse``: fractions
    of visible light reflected as a mirror and as a matte surface."""

    ir: float
    specular: float
    diffuse: float


SURFACES: dict[str, Surface] = {
    # A white glossy board: its mirror image of the lamp can outshine the lamp seen directly.
    "white": Surface(ir=1.0, specular=0.9, diffuse=0.05),
    # Blue boxes: a strong reflection, weaker than white, acting as a second light.
    "blue": Surface(ir=0.7, specular=0.6, diffuse=0.05),
    # Carpet: no mirror image, a little diffuse light.
    "carpet": Surface(ir=0.5, specular=0.0, diffuse=0.3),
    # Dark matte boards: almost nothing reflected (left out of the diffuse term: MIN_DIFFUSE).
    "black": Surface(ir=0.6, specular=0.0, diffuse=0.02),
    # The hall's walls: a dark grey matte paint or concrete, not black (black paint reflects
    # ~0.05, black velvet ~0.02, a mid-grey wall ~0.2): 0.1. Its diffuse light is what a robot
    # in a board's shadow sees: noise-free 3-4 counts on its brightest sensor in F (0.4 above
    # the next sector's) and 0.3-0.6 in H1, against a sensor noise σ of 6 counts; 3.5-9 % of
    # the brightest reading where the lamp is seen (E, H0), 0.1-0.2 % in I0-I2. Its infrared
    # reflectance is the black boards' (the robot never comes near the hall's walls).
    "hall": Surface(ir=0.6, specular=0.0, diffuse=0.1),
    "wood": Surface(ir=0.8, specular=0.0, diffuse=0.15),
}


class KoalaScenarioError(ValueError):
    """A Koala scenario file that does not match the format; names the file, table and key."""


@dataclass(frozen=True)
class KoalaScenario:
    """Walls as segments (M, 4) with per-segment ``ir``, ``specular``, ``diffuse`` and
    ``height`` (M,); lights (L, 2) with ``light_intensity`` and ``light_height`` (L,); the ball
    (x, y, r) or None; the start pose (x, y, θ rad)."""

    name: str
    segments: np.ndarray
    ir: np.ndarray
    specular: np.ndarray
    diffuse: np.ndarray
    height: np.ndarray
    lights: np.ndarray
    light_intensity: np.ndarray
    light_height: np.ndarray
    light_aim: np.ndarray
    light_beam: np.ndarray
    ball: tuple[float, float, float] | None
    start: tuple[float, float, float]
    description: str = ""


_TOP = {"name", "description", "wall", "light", "ball", "start"}
_KEYS = {"wall": {"points", "closed", "surface", "height"},
         "light": {"position", "intensity", "height", "aim", "beam_exponent"},
         "ball": {"position", "radius"}, "start": {"pose"}}


def _check_keys(where: str, table: dict, allowed: set[str]) -> None:
    for key in table:
        if key not in allowed:
            raise KoalaScenarioError(f"{where}: unknown key {key!r}"
                                     f"{close_match_hint(key, sorted(allowed))}")


def _numbers(where: str, value, length: int | None = None) -> list[float]:
    try:
        out = [float(v) for v in value]
    except (TypeError, ValueError):
        raise KoalaScenarioError(f"{where}: expected a list of numbers, got {value!r}") from None
    if length is not None and len(out) != length:
        raise KoalaScenarioError(f"{where}: expected {length} numbers, got {value!r}")
    return out


def parse_koala_scenario(data: dict, where: str) -> KoalaScenario:
    """Build a scenario from parsed TOML ``data``; ``where`` names the file in errors."""
    _check_keys(where, data, _TOP)
    segs, props = [], []
    for i, wall in enumerate(data.get("wall", [])):
        at = f"{where} [[wall]] #{i + 1}"
        _check_keys(at, wall, _KEYS["wall"])
        if "points" not in wall:
            raise KoalaScenarioError(f"{at}: missing key 'points'")
        surface = wall.get("surface", "black")
        if surface not in SURFACES:
            raise KoalaScenarioError(f"{at}.surface: unknown surface {surface!r}"
                                     f"{close_match_hint(surface, sorted(SURFACES))}")
        points = [_numbers(f"{at}.points", p, 2) for p in wall["points"]]
        try:
            s = polyline_segments(points, bool(wall.get("closed", False)))
        except ValueError as err:
            raise KoalaScenarioError(f"{at}.points: {err}") from None
        height = float(wall.get("height", 0.5))
        if height <= 0:
            raise KoalaScenarioError(f"{at}.height: must be > 0, got {height}")
        sf = SURFACES[surface]
        segs.append(s)
        props += [(sf.ir, sf.specular, sf.diffuse, height)] * len(s)
    lights, intens, heights, aims, beams = [], [], [], [], []
    for i, light in enumerate(data.get("light", [])):
        at = f"{where} [[light]] #{i + 1}"
        _check_keys(at, light, _KEYS["light"])
        if "position" not in light:
            raise KoalaScenarioError(f"{at}: missing key 'position'")
        lights.append(_numbers(f"{at}.position", light["position"], 2))
        intens.append(float(light.get("intensity", 1.0)))
        heights.append(float(light.get("height", 0.3)))
        aim = _numbers(f"{at}.aim", light.get("aim", [0.0, 0.0]), 2)
        axis = np.subtract(aim, lights[-1])
        beams.append(float(light.get("beam_exponent", 0.0)))
        if beams[-1] < 0 or (beams[-1] > 0 and not np.any(axis)):
            raise KoalaScenarioError(f"{at}: beam_exponent must be >= 0, and a spot lamp needs an "
                                     f"aim point other than its position")
        aims.append(axis / max(float(np.hypot(*axis)), 1e-12))
    ball = None
    if "ball" in data:
        _check_keys(f"{where} [ball]", data["ball"], _KEYS["ball"])
        bx, by = _numbers(f"{where} [ball].position", data["ball"].get("position"), 2)
        ball = (bx, by, float(data["ball"].get("radius", 0.06)))
    start_table = data.get("start", {})
    _check_keys(f"{where} [start]", start_table, _KEYS["start"])
    x, y, th = _numbers(f"{where} [start].pose", start_table.get("pose", [0, 0, 0]), 3)
    p = np.array(props, dtype=np.float64).reshape(-1, 4)
    return KoalaScenario(
        name=str(data.get("name", Path(where).stem)),
        segments=np.vstack(segs) if segs else np.zeros((0, 4)),
        ir=p[:, 0].copy(), specular=p[:, 1].copy(), diffuse=p[:, 2].copy(),
        height=p[:, 3].copy(),
        lights=np.array(lights, dtype=np.float64).reshape(-1, 2),
        light_intensity=np.array(intens, dtype=np.float64),
        light_height=np.array(heights, dtype=np.float64),
        light_aim=np.array(aims, dtype=np.float64).reshape(-1, 2),
        light_beam=np.array(beams, dtype=np.float64),
        ball=ball, start=(x, y, math.radians(th)),
        description=str(data.get("description", "")))


def load_koala_scenario(name: str | Path) -> KoalaScenario:
    """Read ``scenarios_bayesmap/<name>.toml`` (or a path to a .toml file)."""
    path = Path(name)
    if path.suffix != ".toml":
        path = SCENARIO_DIR / f"{name}.toml"
    if not path.exists():
        known = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))
        raise KoalaScenarioError(f"no Koala scenario {str(name)!r} ({path}); known: "
                                 f"{', '.join(known)}{close_match_hint(str(name), known)}")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise KoalaScenarioError(f"{path}: {err}") from None
    return parse_koala_scenario(data, str(path))
