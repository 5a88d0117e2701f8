"""The followed wall of a scenario as geometry: its contour, a mid-band line and lap gates.

A wall follower is judged along the wall it follows, not by winding round a point (a path
that cuts across the room winds round a well-placed point just as well). The contour is taken
in the robot centre's configuration space: the free space of the room (the closed face of the
walls, boxes and polygons that holds the start region, minus circles) eroded by the robot's
radius. So furniture against a wall, and any obstacle nearer a wall than the robot's width,
join the contour (the robot must go round them), while a free-standing pillar is a hole that is
not part of it. A centre's distance to this contour (``gap``) is the gap between the robot's
body and the followed wall: the quantity the sonar arc on the followed side reads.

Progress is measured along the ``mid`` line: the contour offset inwards by ``mid_gap`` (the
band's middle), which smooths over alcoves narrower than the band a follower cannot enter.
A point's arc position is that of its nearest point on ``mid``. Gates sit one per ``spacing``
metres of ``mid``; the gate at arc position s_k is the set of points within ``reach`` of the
wall (the band's outer edge + a margin) whose arc position is s_k: on a straight wall a segment
from the wall along the normal, near a concave corner a fan (so a follower that turns the
corner early still passes every gate). ``gates`` holds the straight segments for drawing.
A scenario's ``route`` (a polyline) replaces the contour: gap and arc are then measured to it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.sim.scenario import Scenario

#: Segments of a circle's polygon (the pillar's outline in the free space).
_CIRCLE_QUAD_SEGS = 16


@dataclass(frozen=True)
class FollowedContour:
    """``ring`` (P, 2) the contour the gap is measured to (a route: its waypoints); ``mid``
    (Q, 2) the line progress is measured along, in the direction of travel, first point not
    repeated when ``closed``; ``length`` of ``mid`` (m); ``gate_s`` (G,) the gates' arc
    positions on ``mid``; ``gates`` (G, 4) rows px, py, qx, qy: each gate drawn as a segment
    from the wall side to ``reach`` from the wall; ``reach`` (m, body gap) how far from the
    wall a gate extends; ``side`` "left" or "right"; ``closed`` whether laps go round."""

    ring: np.ndarray
    mid: np.ndarray
    length: float
    gate_s: np.ndarray
    gates: np.ndarray
    reach: float
    side: str
    closed: bool = True
    from_route: bool = False

    def _line(self, coords: np.ndarray):
        import shapely

        return shapely.LineString(np.vstack([coords, coords[:1]]) if self.closed else coords)

    def gap(self, xy: np.ndarray) -> np.ndarray:
        """Distance (m) of points ``xy`` (..., 2) to the contour (the body's gap to the wall
        for robot centres; to the route when a route was given)."""
        import shapely

        xy = np.asarray(xy, dtype=np.float64)
        line = self._line(self.ring) if not self.from_route else shapely.LineString(self.ring)
        return shapely.distance(shapely.points(xy.reshape(-1, 2)), line).reshape(xy.shape[:-1])

    def arc(self, xy: np.ndarray) -> np.ndarray:
        """Arc position (m) along ``mid`` of the nearest ``mid`` point to each point."""
        import shapely

        xy = np.asarray(xy, dtype=np.float64)
        return shapely.line_locate_point(self._line(self.mid), shapely.points(
            xy.reshape(-1, 2))).reshape(xy.shape[:-1])


def _free_space(scenario: Scenario, anchor: np.ndarray):
    """The face of the static scene that holds ``anchor``, minus its circles."""
    import shapely
    from shapely.ops import polygonize, unary_union

    segments = scenario.scene.segments
    lines = unary_union([shapely.LineString([s[:2], s[2:]]) for s in segments])
    faces = [f for f in polygonize(lines) if f.contains(shapely.Point(anchor))]
    if not faces:
        raise ValueError(f"scenario {scenario.name!r}: no closed outline of walls round "
                         f"{anchor.tolist()}; give the scenario a 'route' to judge laps by")
    # Nested faces (a box inside the room) both contain the anchor only if it is inside the
    # box; the smallest face holding it is the room minus what stands in it.
    free = min(faces, key=lambda f: f.area)
    for cx, cy, r in scenario.scene.circles:
        free = free.difference(shapely.Point(cx, cy).buffer(r, quad_segs=_CIRCLE_QUAD_SEGS))
    return free


def _anchor(scenario: Scenario) -> np.ndarray:
    """A point in the room: the start region's centre, or the first start pose."""
    if len(scenario.start.regions):
        x0, y0, x1, y1 = scenario.start.regions[0]
        return np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    if scenario.start.poses is not None:
        return np.asarray(scenario.start.poses[0, :2], dtype=np.float64)
    raise ValueError(f"scenario {scenario.name!r} has no start region to find its room by")


def _part_holding(geometry, point: np.ndarray):
    import shapely

    parts = list(getattr(geometry, "geoms", [geometry]))
    p = shapely.Point(point)
    return min(parts, key=lambda g: g.distance(p))


def _ordered_ring(coords: np.ndarray, side: str) -> np.ndarray:
    """Ring points (no repeat) ordered clockwise for a wall on the left, anticlockwise for
    one on the right (inside a room, the wall on the left means going clockwise)."""
    ring = coords[:-1] if np.allclose(coords[0], coords[-1]) else coords
    x, y = ring[:, 0], ring[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)  # > 0: anticlockwise
    clockwise = area < 0
    if clockwise != (side == "left"):
        ring = ring[::-1]
    return np.ascontiguousarray(ring)


def _points_at(line_coords: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points at arc lengths ``s`` along a polyline, and the unit tangents there."""
    d = np.diff(line_coords, axis=0)
    seg_len = np.hypot(d[:, 0], d[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg_len) - 1)
    u = (s - cum[k]) / np.maximum(seg_len[k], 1e-12)
    return line_coords[k] + u[:, None] * d[k], d[k] / np.maximum(seg_len[k], 1e-12)[:, None]


def followed_contour(scenario: Scenario, robot_radius: float, band: tuple[float, float],
                     margin: float = 0.3, spacing: float = 1.0) -> FollowedContour:
    """The followed contour, its mid-band line and gates (see the module docstring) for a
    robot of ``robot_radius`` keeping a body gap within ``band`` (m); gates reach
    ``band[1] + margin`` from the wall, one per ``spacing`` m."""
    import shapely

    lo, hi = band
    reach = hi + margin
    if not 0 <= lo < hi or margin < 0 or spacing <= 0 or robot_radius < 0:
        raise ValueError(f"need 0 <= band[0] < band[1], margin >= 0, spacing > 0 and "
                         f"robot_radius >= 0; got {band}, {margin}, {spacing}, {robot_radius}")
    if scenario.route is not None:
        return _route_contour(scenario, reach, spacing)
    side = scenario.followed_wall
    if side not in ("left", "right"):
        raise ValueError(f"scenario {scenario.name!r} follows no wall (followed_wall = "
                         f"{side!r}) and has no route: no laps to judge")
    anchor = _anchor(scenario)
    free = _free_space(scenario, anchor)
    cfree = _part_holding(free.buffer(-robot_radius), anchor)
    if cfree.is_empty:
        raise ValueError(f"scenario {scenario.name!r}: the room is narrower than the robot")
    ring = _ordered_ring(np.asarray(cfree.exterior.coords), side)
    mid_gap = 0.5 * (lo + hi)
    inner = shapely.Polygon(cfree.exterior).buffer(-mid_gap)
    if inner.is_empty:
        raise ValueError(f"scenario {scenario.name!r}: no room for a robot {mid_gap} m from "
                         f"its walls")
    mid = _ordered_ring(np.asarray(_part_holding(inner, anchor).exterior.coords), side)
    closed_mid = np.vstack([mid, mid[:1]])
    length = float(shapely.LineString(closed_mid).length)
    n_gates = max(3, int(round(length / spacing)))
    gate_s = (np.arange(n_gates) + 0.5) * length / n_gates
    m, tangent = _points_at(closed_mid, gate_s)
    # Inwards is right of the direction of travel for a wall on the left.
    inward = np.column_stack([tangent[:, 1], -tangent[:, 0]]) * (1.0 if side == "left" else -1.0)
    gates = np.hstack([m - mid_gap * inward, m + (reach - mid_gap) * inward])
    return FollowedContour(ring, mid, length, gate_s, gates, reach, side)


def _route_contour(scenario: Scenario, reach: float, spacing: float) -> FollowedContour:
    route = np.asarray(scenario.route, dtype=np.float64)
    closed = bool(len(route) > 2 and np.allclose(route[0], route[-1]))
    if closed:
        route = route[:-1]
    line = np.vstack([route, route[:1]]) if closed else route
    d = np.diff(line, axis=0)
    length = float(np.hypot(d[:, 0], d[:, 1]).sum())
    n_gates = max(2, int(round(length / spacing)))
    gate_s = (np.arange(n_gates) + 0.5) * length / n_gates
    p, tangent = _points_at(line, gate_s)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    side = scenario.followed_wall if scenario.followed_wall in ("left", "right") else "left"
    gates = np.hstack([p + reach * normal, p - reach * normal])
    return FollowedContour(route, route, length, gate_s, gates, reach, side, closed=closed,
                           from_route=True)
