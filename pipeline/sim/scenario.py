"""Scenarios: worlds described in TOML files, checked strictly, loaded into plain data.

``load_scenario("uci_room")`` reads ``pipeline/sim/scenarios/uci_room.toml``; a path to any
``.toml`` file works too. Every table and key is checked: an unknown key, a missing one or a
wrong type is a :class:`ScenarioError` naming the file, the table and the key, with a
close-match hint. Lengths are metres, angles degrees (converted to radians on loading).

File layout (all tables optional except ``[start]``)::

    name = "uci_room"                 # defaults to the file name
    description = "..."
    followed_wall = "left"            # "left", "right" or "none" (metadata for controllers)
    lap_centre = [3.0, 2.0]           # winding angle round this point: a diagnostic only
    route = [[x, y], ...]             # the path to follow: lap gates cross it (else gates are
                                      # placed along the followed wall: pipeline/sim/contour.py)
    people = "non_reactive"           # or "reactive": movers steer round robots by social
                                      # forces (pipeline/sim/movers.py)
    [[wall]]    points = [[x, y], ...], closed = false, colour = "white"
    [[polygon]] points = [[x, y], ...], colour = "grey"            # a closed outline
    [[box]]     centre = [x, y], size = [w, h], angle_deg = 0, colour = "brown"
    [[circle]]  centre = [x, y], radius = r, colour = "grey"
    [[mover]]   radius, speed, colour = "blue", and either
                path = [[x, y], ...], loop = true, offset = 0.0,   # scripted, looping
                hold_s = 0.0                                       # (still until then)
                or start = [x, y], bounds = [xmin, ymin, xmax, ymax], turn_std_deg = 45
    [[light]]   position = [x, y], intensity = 1.0
    [clutter]   seed, count, radius = [min, max], region = [xmin, ymin, xmax, ymax],
                min_gap = 0.4, shape = "circle" | "box" | "mixed", colour = "grey"
    [start]     regions = [[xmin, ymin, xmax, ymax], ...], clearance = 0.1,
                heading = "random" | "along_wall" | degrees, poses = [[x, y, θ_deg], ...]

``[clutter]`` adds ``count`` small obstacles at positions drawn by
``np.random.default_rng(seed)``: the same file always gives the same world.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.params import close_match_hint
from pipeline.sim.geometry import (
    COLOUR_IDS,
    Scene,
    box_corners,
    colour_id,
    inside_polygon,
    point_clearance_numpy,
    polyline_segments,
)
from pipeline.sim.movers import PEOPLE_KINDS, Mover, PathMover, RandomWalker

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
#: The scenario files are code: a changed world re-runs the stages that load it.
DATA_FILES = ("scenarios/*.toml",)
FOLLOWED_WALLS = ("left", "right", "none")


class ScenarioError(ValueError):
    """A scenario file that does not match the format; names the file, table and key."""


@dataclass(frozen=True)
class StartSpec:
    """Where robots start: ``regions`` (R, 4) rectangles for the centre, a minimum gap
    ``clearance`` between footprint and anything else, and ``heading`` "random",
    "along_wall" (parallel to the nearest wall, that wall on the followed side) or an angle in
    radians. ``poses`` (P, 3), when given, are used in turn instead of random draws."""

    regions: np.ndarray
    clearance: float = 0.1
    heading: str | float = "random"
    poses: np.ndarray | None = None


def _no_start() -> StartSpec:
    return StartSpec(np.zeros((0, 4)))


@dataclass(frozen=True)
class Scenario:
    """A world: static ``scene``, ``movers``, ``lights`` (L, 3) rows x, y, intensity, where
    robots start, and metadata. Built from a file by :func:`load_scenario`, or directly (e.g.
    ``Scenario("test", scene)``, then ``BatchSim.reset(start_poses=...)``)."""

    name: str
    scene: Scene
    start: StartSpec = field(default_factory=_no_start)
    movers: tuple[Mover, ...] = ()
    lights: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    solids: tuple[np.ndarray, ...] = ()  # closed outlines (boxes, polygons) nothing starts in
    lap_centre: tuple[float, float] | None = None
    followed_wall: str = "none"
    description: str = ""
    route: np.ndarray | None = None  # (R, 2) waypoints; lap gates cross it when given
    source: Path | None = None
    people: str = "non_reactive"  # or "reactive" (social forces): pipeline/sim/movers.py


def list_scenarios() -> list[str]:
    """Names of the shipped scenarios."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A shipped scenario by name, or any scenario file by path."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = SCENARIO_DIR / f"{name_or_path}.toml"
        if not path.exists():
            name = str(name_or_path)
            raise ScenarioError(f"no scenario {name!r}{close_match_hint(name, list_scenarios())}"
                                f"; shipped: {', '.join(list_scenarios())}")
    with path.open("rb") as f:
        try:
            data = tomllib.load(f)
        except tomllib.TOMLDecodeError as err:
            raise ScenarioError(f"{path}: not valid TOML: {err}") from err
    return parse_scenario(data, path)


def in_solid(point: np.ndarray, solids: tuple[np.ndarray, ...] | list[np.ndarray]) -> bool:
    """Whether ``point`` (2,) lies inside any of the closed outlines ``solids``."""
    return any(bool(inside_polygon(point[None, :], s)[0]) for s in solids)


# ---- checking -----------------------------------------------------------------------------

class _Table:
    """One TOML table being read: every key must be taken, and each is type-checked."""

    def __init__(self, data: Any, where: str, known: tuple[str, ...]) -> None:
        if not isinstance(data, dict):
            raise ScenarioError(f"{where}: expected a table, got {data!r}")
        for key in data:
            if key not in known:
                raise ScenarioError(f"{where}: unknown key {key!r}{close_match_hint(key, known)}"
                                    f"; known keys: {', '.join(known)}")
        self.data, self.where = data, where

    def has(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str, default: Any = ..., kind: str = "number") -> Any:
        if key not in self.data:
            if default is ...:
                raise ScenarioError(f"{self.where}: missing key {key!r}")
            return default
        value, where = self.data[key], f"{self.where}: {key}"
        if kind == "number":
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ScenarioError(f"{where} must be a number, got {value!r}")
            return float(value)
        if kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                raise ScenarioError(f"{where} must be an integer, got {value!r}")
            return value
        if kind == "bool":
            if not isinstance(value, bool):
                raise ScenarioError(f"{where} must be true or false, got {value!r}")
            return value
        if kind == "str":
            if not isinstance(value, str):
                raise ScenarioError(f"{where} must be a string, got {value!r}")
            return value
        if kind == "colour":
            if value not in COLOUR_IDS:
                raise ScenarioError(f"{where}: unknown colour {value!r}"
                                    f"{close_match_hint(str(value), COLOUR_IDS)}; known colours: "
                                    f"{', '.join(COLOUR_IDS)}")
            return value
        width = {"point": 2, "rect": 4, "pose": 3}.get(kind.removesuffix("s"))
        if width is None:
            raise AssertionError(kind)
        many = kind.endswith("s")
        try:
            array = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            array = np.zeros((0, 0))
        ok = array.ndim == (2 if many else 1) and array.shape[-1] == width and array.size > 0
        if not ok or not np.all(np.isfinite(array)):
            shape = "a list of " if many else ""
            raise ScenarioError(f"{where} must be {shape}[{', '.join(['number'] * width)}], "
                                f"got {value!r}")
        return array


def _tables(data: dict, key: str, where: str) -> list:
    value = data.get(key, [])
    if not isinstance(value, list):
        raise ScenarioError(f"{where}: [[{key}]] must be an array of tables, got {value!r}")
    return value


TOP_KEYS = ("name", "description", "followed_wall", "lap_centre", "route", "wall", "polygon", "box",
            "circle", "mover", "light", "clutter", "start", "people")


def parse_scenario(data: dict, path: Path | str) -> Scenario:
    """A :class:`Scenario` from the parsed TOML ``data`` of file ``path`` (for messages)."""
    path = Path(path)
    top = _Table(data, str(path), TOP_KEYS)
    segments, seg_colours, circles, circle_colours = [], [], [], []
    solids: list[np.ndarray] = []

    def add_outline(points: np.ndarray, closed: bool, colour: str) -> None:
        s = polyline_segments(points, closed)
        segments.append(s)
        seg_colours.extend([colour_id(colour)] * len(s))

    for n, raw in enumerate(_tables(data, "wall", str(path)), 1):
        t = _Table(raw, f"{path}: [[wall]] #{n}", ("points", "closed", "colour"))
        add_outline(t.get("points", kind="points"), t.get("closed", False, "bool"),
                    t.get("colour", "white", "colour"))
    for n, raw in enumerate(_tables(data, "polygon", str(path)), 1):
        t = _Table(raw, f"{path}: [[polygon]] #{n}", ("points", "colour"))
        solids.append(t.get("points", kind="points"))
        add_outline(solids[-1], True, t.get("colour", "grey", "colour"))
    for n, raw in enumerate(_tables(data, "box", str(path)), 1):
        t = _Table(raw, f"{path}: [[box]] #{n}", ("centre", "size", "angle_deg", "colour"))
        corners = box_corners(t.get("centre", kind="point"), t.get("size", kind="point"),
                              math.radians(t.get("angle_deg", 0.0)))
        solids.append(corners)
        add_outline(corners, True, t.get("colour", "brown", "colour"))
    for n, raw in enumerate(_tables(data, "circle", str(path)), 1):
        t = _Table(raw, f"{path}: [[circle]] #{n}", ("centre", "radius", "colour"))
        circles.append([*t.get("centre", kind="point"), t.get("radius")])
        circle_colours.append(colour_id(t.get("colour", "grey", "colour")))

    scene = Scene.build(np.vstack(segments) if segments else np.zeros((0, 4)), seg_colours,
                        circles, circle_colours)
    if top.has("clutter"):
        clutter_table = _Table(data["clutter"], f"{path}: [clutter]", CLUTTER_KEYS)
        scene = scene.merged(_clutter(clutter_table, scene, solids))
    movers = tuple(_mover(_Table(raw, f"{path}: [[mover]] #{n}", MOVER_KEYS))
                   for n, raw in enumerate(_tables(data, "mover", str(path)), 1))
    lights = []
    for n, raw in enumerate(_tables(data, "light", str(path)), 1):
        t = _Table(raw, f"{path}: [[light]] #{n}", ("position", "intensity"))
        lights.append([*t.get("position", kind="point"), t.get("intensity", 1.0)])
    followed = top.get("followed_wall", "none", "str")
    if followed not in FOLLOWED_WALLS:
        raise ScenarioError(f"{path}: followed_wall {followed!r} is not one of "
                            f"{', '.join(FOLLOWED_WALLS)}")
    if not top.has("start"):
        raise ScenarioError(f"{path}: missing table [start]")
    start = _start(_Table(data["start"], f"{path}: [start]", START_KEYS), followed)
    lap = top.get("lap_centre", None, "point")
    route = top.get("route", None, "points")
    if route is not None and len(route) < 2:
        raise ScenarioError(f"{path}: route needs at least 2 points, got {route.tolist()}")
    people = top.get("people", "non_reactive", "str")
    if people not in PEOPLE_KINDS:
        raise ScenarioError(f"{path}: people {people!r} is not one of {', '.join(PEOPLE_KINDS)}")
    return Scenario(
        name=top.get("name", path.stem, "str"), scene=scene, start=start, movers=movers,
        lights=np.asarray(lights, dtype=np.float64).reshape(-1, 3),
        lap_centre=None if lap is None else (float(lap[0]), float(lap[1])),
        followed_wall=followed, description=top.get("description", "", "str"), source=path,
        solids=tuple(solids), route=route, people=people)


MOVER_KEYS = ("radius", "speed", "colour", "path", "loop", "offset", "hold_s", "start",
              "bounds", "turn_std_deg")


def _mover(t: _Table) -> Mover:
    radius, speed, colour = t.get("radius"), t.get("speed"), t.get("colour", "blue", "colour")
    try:
        if t.has("path"):
            for key in ("start", "bounds", "turn_std_deg"):
                if t.has(key):
                    raise ScenarioError(f"{t.where}: {key!r} is for a random walker, not a "
                                        f"mover with a path")
            return PathMover(t.get("path", kind="points"), speed, radius, colour,
                             t.get("loop", True, "bool"), t.get("offset", 0.0),
                             t.get("hold_s", 0.0))
        for key in ("loop", "offset", "hold_s"):
            if t.has(key):
                raise ScenarioError(f"{t.where}: {key!r} is for a mover with a path")
        if not (t.has("start") and t.has("bounds")):
            raise ScenarioError(f"{t.where}: a mover needs either 'path' or 'start' and "
                                f"'bounds'")
        return RandomWalker(tuple(t.get("start", kind="point")), speed,
                            tuple(t.get("bounds", kind="rect")), radius,
                            math.radians(t.get("turn_std_deg", 45.0)), colour)
    except ValueError as err:
        if isinstance(err, ScenarioError):
            raise
        raise ScenarioError(f"{t.where}: {err}") from err


START_KEYS = ("regions", "clearance", "heading", "poses")


def _start(t: _Table, followed: str) -> StartSpec:
    heading: str | float = "random"
    if t.has("heading"):
        raw = t.data["heading"]
        if isinstance(raw, str):
            if raw not in ("random", "along_wall"):
                raise ScenarioError(f"{t.where}: heading {raw!r} is not 'random', "
                                    f"'along_wall' or a number of degrees")
            if raw == "along_wall" and followed == "none":
                raise ScenarioError(f"{t.where}: heading 'along_wall' needs followed_wall "
                                    f"'left' or 'right'")
            heading = raw
        else:
            heading = math.radians(t.get("heading"))
    poses = t.get("poses", None, "poses")
    if poses is not None:
        poses = poses.copy()
        poses[:, 2] = np.radians(poses[:, 2])
    if not t.has("regions") and poses is None:
        raise ScenarioError(f"{t.where}: needs 'regions' or 'poses'")
    regions = t.get("regions", np.zeros((0, 4)), "rects")
    if len(regions) and np.any((regions[:, 2] <= regions[:, 0]) | (regions[:, 3] <= regions[:, 1])):
        raise ScenarioError(f"{t.where}: regions must be [xmin, ymin, xmax, ymax] with "
                            f"xmin < xmax and ymin < ymax, got {regions.tolist()}")
    return StartSpec(regions, t.get("clearance", 0.1), heading, poses)


CLUTTER_KEYS = ("seed", "count", "radius", "region", "min_gap", "shape", "colour")


def _clutter(t: _Table, scene: Scene, solids: list[np.ndarray]) -> Scene:
    """``count`` obstacles drawn with their own seeded Generator, each at least ``min_gap``
    from the scene and from each other (so a robot narrower than min_gap can pass), and none
    inside a box or polygon."""
    rng = np.random.default_rng(t.get("seed", kind="int"))
    count, (r_lo, r_hi) = t.get("count", kind="int"), t.get("radius", kind="point")
    x0, y0, x1, y1 = t.get("region", kind="rect")
    gap, shape = t.get("min_gap", 0.4), t.get("shape", "circle", "str")
    colour = colour_id(t.get("colour", "grey", "colour"))
    if shape not in ("circle", "box", "mixed"):
        raise ScenarioError(f"{t.where}: shape {shape!r} is not 'circle', 'box' or 'mixed'")
    placed: list[tuple[float, float, float]] = []
    segments, circles = [], []
    for _attempt in range(200 * max(count, 1)):
        if len(placed) == count:
            break
        r = rng.uniform(r_lo, r_hi)
        x, y = rng.uniform(x0 + r, x1 - r), rng.uniform(y0 + r, y1 - r)
        as_box = shape == "box" or (shape == "mixed" and rng.uniform() < 0.5)
        angle = rng.uniform(0.0, np.pi / 2)
        clear, _ = point_clearance_numpy(np.array([[x, y]]), scene)
        crowded = any(math.hypot(x - px, y - py) - r - pr < gap for px, py, pr in placed)
        if clear[0] - r < gap or crowded or in_solid(np.array([x, y]), solids):
            continue
        placed.append((x, y, r))
        if as_box:  # a square inscribed in the drawn circle
            corners = box_corners((x, y), (r * math.sqrt(2),) * 2, angle)
            segments.append(polyline_segments(corners, True))
        else:
            circles.append([x, y, r])
    if len(placed) < count:
        raise ScenarioError(f"{t.where}: could place only {len(placed)} of {count} obstacles "
                            f"with min_gap {gap}")
    segs = np.vstack(segments) if segments else np.zeros((0, 4))
    return Scene.build(segs, [colour] * len(segs), circles, [colour] * len(circles))
