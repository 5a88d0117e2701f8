"""Static scene geometry and its plain-numpy ray casting (the reference the kernels are checked on).

A scene is line segments and circles, each with a colour id. Walls, boxes and polygons are
closed or open polylines turned into segments; nothing has an "inside" except circles.

Conventions, shared by every file of the simulator:

* World frame in metres, angles in radians, positive = anticlockwise; a pose is (x, y, θ).
* A ray is an origin and a unit direction. Its range is the distance to the first surface it
  meets within ``max_range`` (inclusive), ``inf`` when it meets none; its colour is the id of
  that surface, ``NO_HIT`` (-1) when none.
* A ray parallel to a segment (|cross| < ``PARALLEL_EPS``) does not hit it: a ray grazing
  along a wall sees through it, as a real beam along a wall's plane returns nothing.
* A ray starting inside (or on) a circle hits it at distance 0.
* Ties (two surfaces at exactly the same distance, e.g. a ray through a corner vertex) go to
  the first primitive in the order: segments, circles, then moving circles (see the kernels).
* Clearance of a point: the distance to the nearest surface; for a circle it is
  ``|p - c| - r``, negative inside it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: Colour names, in id order. A scenario names colours; sensors and logs carry the ids.
COLOURS: tuple[str, ...] = (
    "grey", "white", "black", "red", "green", "blue", "yellow", "brown", "orange", "purple",
)
COLOUR_IDS: dict[str, int] = {name: i for i, name in enumerate(COLOURS)}
NO_HIT = -1
PARALLEL_EPS = 1e-12


def colour_id(name: str) -> int:
    """Id of a colour name; raises ValueError naming the unknown colour and the known ones."""
    if name not in COLOUR_IDS:
        raise ValueError(f"unknown colour {name!r}; known colours: {', '.join(COLOURS)}")
    return COLOUR_IDS[name]


@dataclass(frozen=True)
class Scene:
    """Static obstacles: ``segments`` (M, 4) rows ax, ay, bx, by; ``circles`` (K, 3) rows
    cx, cy, r; colour ids ``segment_colours`` (M,) and ``circle_colours`` (K,) as int64."""

    segments: np.ndarray
    segment_colours: np.ndarray
    circles: np.ndarray
    circle_colours: np.ndarray

    def __post_init__(self) -> None:
        for name, width in (("segments", 4), ("circles", 3)):
            value = np.ascontiguousarray(np.asarray(getattr(self, name), dtype=np.float64))
            object.__setattr__(self, name, value.reshape(-1, width))
        for name, rows in (("segment_colours", "segments"), ("circle_colours", "circles")):
            value = np.ascontiguousarray(np.asarray(getattr(self, name), dtype=np.int64))
            object.__setattr__(self, name, value.reshape(-1))
            if len(value) != len(getattr(self, rows)):
                raise ValueError(f"{name} has {len(value)} ids for {len(getattr(self, rows))} "
                                 f"{rows}")

    @classmethod
    def build(cls, segments: Sequence = (), segment_colours: Sequence = (),
              circles: Sequence = (), circle_colours: Sequence = ()) -> Scene:
        return cls(np.asarray(segments, dtype=np.float64).reshape(-1, 4), segment_colours,
                   np.asarray(circles, dtype=np.float64).reshape(-1, 3), circle_colours)

    def merged(self, other: Scene) -> Scene:
        return Scene(np.vstack([self.segments, other.segments]),
                     np.concatenate([self.segment_colours, other.segment_colours]),
                     np.vstack([self.circles, other.circles]),
                     np.concatenate([self.circle_colours, other.circle_colours]))

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of every primitive."""
        xs = [self.segments[:, 0], self.segments[:, 2],
              self.circles[:, 0] - self.circles[:, 2], self.circles[:, 0] + self.circles[:, 2]]
        ys = [self.segments[:, 1], self.segments[:, 3],
              self.circles[:, 1] - self.circles[:, 2], self.circles[:, 1] + self.circles[:, 2]]
        x, y = np.concatenate(xs), np.concatenate(ys)
        return float(x.min()), float(y.min()), float(x.max()), float(y.max())


def polyline_segments(points: Sequence, closed: bool) -> np.ndarray:
    """(M, 4) segments joining consecutive points; ``closed`` adds the last-to-first one."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(p) < 2:
        raise ValueError(f"a polyline needs at least 2 points, got {p.tolist()}")
    ends = np.vstack([p, p[:1]]) if closed else p
    return np.hstack([ends[:-1], ends[1:]])


def box_corners(centre: Sequence[float], size: Sequence[float], angle: float = 0.0) -> np.ndarray:
    """(4, 2) corners, anticlockwise, of a ``size`` = (width along x, height along y) rectangle
    rotated by ``angle`` (rad) about its centre."""
    hw, hh = 0.5 * float(size[0]), 0.5 * float(size[1])
    local = np.array([[-hw, -hh], [hw, -hh], [hw, hh], [-hw, hh]])
    c, s = np.cos(angle), np.sin(angle)
    return local @ np.array([[c, s], [-s, c]]) + np.asarray(centre, dtype=np.float64)


def inside_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """(P,) bool: which points lie strictly inside the closed outline ``polygon`` (V, 2)
    (even-odd rule: a horizontal ray from the point crosses the outline an odd number of times)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    a = np.asarray(polygon, dtype=np.float64)
    b = np.roll(a, -1, axis=0)
    x, y = p[:, None, 0], p[:, None, 1]
    straddles = (a[None, :, 1] > y) != (b[None, :, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[None, :, 0] + (y - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / (
            b[None, :, 1] - a[None, :, 1])
    return np.sum(straddles & (x < x_cross), axis=1) % 2 == 1


def unit_directions(angles: np.ndarray) -> np.ndarray:
    angles = np.asarray(angles, dtype=np.float64)
    return np.stack([np.cos(angles), np.sin(angles)], axis=-1)


def cast_rays_numpy(origins: np.ndarray, directions: np.ndarray, scene: Scene,
                    max_range: float) -> tuple[np.ndarray, np.ndarray]:
    """Reference ray casting: every ray against every primitive, by broadcasting.

    ``origins`` and ``directions`` are (..., 2) (directions of unit length); returns the range
    (...,) float64 (``inf`` = no hit within ``max_range``) and the colour id (...,) int64.
    """
    o = np.asarray(origins, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    shape = np.broadcast_shapes(o.shape, d.shape)[:-1]
    o, d = np.broadcast_to(o, shape + (2,)).reshape(-1, 2), np.broadcast_to(d, shape + (2,))
    d = d.reshape(-1, 2)
    t_seg = _ray_segment_distances(o, d, scene.segments)
    t_circ = _ray_circle_distances(o, d, scene.circles)
    t = np.concatenate([t_seg, t_circ], axis=1)
    colours = np.concatenate([scene.segment_colours, scene.circle_colours])
    return _first_hit(t, colours, max_range, shape)


def _first_hit(t: np.ndarray, colours: np.ndarray, max_range: float,
               shape: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Nearest valid distance per row of ``t`` (R, P) and its primitive's colour."""
    t = np.where(t <= max_range, t, np.inf)
    if t.shape[1] == 0:
        return np.full(shape, np.inf), np.full(shape, NO_HIT, dtype=np.int64)
    best = np.argmin(t, axis=1)
    dist = t[np.arange(len(t)), best]
    colour = np.where(np.isfinite(dist), colours[best], NO_HIT)
    return dist.reshape(shape), colour.astype(np.int64).reshape(shape)


def _ray_segment_distances(o: np.ndarray, d: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """(R, M) distance along each ray to each segment, inf where it misses.

    Ray o + t·d, segment a + u·e: solve with 2-D cross products; hit iff t ≥ 0, 0 ≤ u ≤ 1.
    """
    a, e = segments[None, :, 0:2], segments[None, :, 2:4] - segments[None, :, 0:2]
    dx, dy = d[:, None, 0], d[:, None, 1]
    den = dx * e[..., 1] - dy * e[..., 0]
    wx, wy = a[..., 0] - o[:, None, 0], a[..., 1] - o[:, None, 1]
    parallel = np.abs(den) < PARALLEL_EPS
    safe = np.where(parallel, 1.0, den)
    t = (wx * e[..., 1] - wy * e[..., 0]) / safe
    u = (wx * dy - wy * dx) / safe
    hit = ~parallel & (t >= 0.0) & (u >= 0.0) & (u <= 1.0)
    return np.where(hit, t, np.inf)


def _ray_circle_distances(o: np.ndarray, d: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """(R, K) distance along each ray to each circle's boundary, 0 from inside, inf if missed."""
    fx = o[:, None, 0] - circles[None, :, 0]
    fy = o[:, None, 1] - circles[None, :, 1]
    b = fx * d[:, None, 0] + fy * d[:, None, 1]
    c = fx * fx + fy * fy - circles[None, :, 2] ** 2
    disc = b * b - c
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(disc)
    hit = (disc >= 0.0) & (t >= 0.0)
    return np.where(c <= 0.0, 0.0, np.where(hit, t, np.inf))


def _norm(v: np.ndarray) -> np.ndarray:
    """Length of vectors along the last axis, as sqrt(x² + y²) (what the kernels compute;
    hypot would differ in the last bit and is a slow library call in a compiled loop)."""
    return np.sqrt(v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1])


def point_clearance_numpy(points: np.ndarray, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Distance (P,) from each point to the nearest surface, and the unit normal (P, 2)
    pointing from that surface to the point (``inf`` and zeros for an empty scene)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    dist = [np.full((len(p), 0), np.inf)]
    normal = [np.zeros((len(p), 0, 2))]
    if len(scene.segments):
        a = scene.segments[None, :, 0:2]
        e = scene.segments[None, :, 2:4] - a
        ee = np.maximum(np.sum(e * e, axis=-1), 1e-300)
        u = np.clip(np.sum((p[:, None, :] - a) * e, axis=-1) / ee, 0.0, 1.0)
        diff = p[:, None, :] - (a + u[..., None] * e)
        dist.append(_norm(diff))
        normal.append(diff)
    if len(scene.circles):
        diff = p[:, None, :] - scene.circles[None, :, 0:2]
        dist.append(_norm(diff) - scene.circles[None, :, 2])
        normal.append(diff)
    all_dist, all_normal = np.concatenate(dist, axis=1), np.concatenate(normal, axis=1)
    if all_dist.shape[1] == 0:
        return np.full(len(p), np.inf), np.zeros((len(p), 2))
    best = np.argmin(all_dist, axis=1)
    rows = np.arange(len(p))
    n = all_normal[rows, best]
    length = _norm(n)
    n = np.where(length[:, None] > 0.0, n / np.where(length > 0.0, length, 1.0)[:, None], 0.0)
    return all_dist[rows, best], n
