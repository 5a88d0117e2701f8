"""Ambient light seen by each of the Koala's 16 sensors: point lamps with inverse-square falloff,
a cosine-power angular response, occlusion by walls of finite height (one ray per sensor and
source, so shadows have sharp edges), and light reflected by walls — a mirror-image source for
the specular part of a wall's surface and a Lambertian (diffuse) term for its matte part.

Why reflections: without them a white board, blue boxes and carpet between robot and lamp look
the same to the robot (environments I0, I1, I2 of the Bayesian-map experiments).

Heights: the lamp at ``light_height``, the sensors at ``SENSOR_HEIGHT``; a ray from a sensor to
a source is blocked by a wall it crosses only where the ray is still below the wall's top, so a
wall lower than the lamp casts a shadow of finite length (length ∝ wall height).

The dark hall's tall walls (a dark grey matte, ``SURFACES["hall"]``) are in the diffuse term:
they are what lights a robot in a board's shadow (environments F, H1). Each is cut into rows
and coarse patches (``wall_patches``) whose lamp irradiance is averaged over small cells and
whose visible height past the boards is exact (``visible_fraction``): a board hides only the
lower part of the wall behind it. The floor is left out: lit by a lamp 0.4 m up, it is seen by
sensors 5 cm above it at grazing angles (its exitance times h / d, a few per cent of a wall's),
and where it is lit near the lamp the boards hide it from a robot in their shadow — a 0.1 m
floor grid (albedo 0.2) adds 0.01 count to F's and H1's brightest sensor, 12 counts (2.5 %) to
E2's, in the lamp's direction. Cost (``KoalaWorld.light``, 16 sensors, one lamp): 0.56-0.60
ms a call in E0, F, H1 with the hall's 154-258 lit patches (0.95 ms in I0, mirror images
included), against 0.70-0.79 (1.04-1.11) before with the boards' 18 patches alone: walls that
enclose everything (``outer_walls``) are not tested for occlusion, and the lamp → patch half is
computed once per world (~3 ms).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# The simulator's reference ray-segment intersection (all rays against all segments): shared so
# that proximity and light agree on where a wall is.
from pipeline.sim.geometry import _ray_segment_distances
from pipeline.sim.koala_scenario import KoalaScenario

SENSOR_HEIGHT = 0.05  # m above the floor
COS_POWER = 2.0       # angular response cos(θ)^k: about ±50° at half power
EPS_D2 = 0.01         # m²: keeps 1/d² finite at the lamp
PATCH_LENGTH = 0.25   # m: boards are cut into patches this long for the diffuse term
#: Walls taller than TALL_WALL (the hall's 1.5 m walls; the boards are 0.15-0.6 m) are cut into
#: rows at most ROW_HEIGHT tall and patches TALL_PATCH long (far from the robot: coarser
#: patches, checked against fine ones in tests/sim/test_koala_light.py).
TALL_WALL = 0.75      # m
ROW_HEIGHT = 0.375    # m
TALL_PATCH = 0.5      # m
SUB_CELL = 0.125      # m: cells over which a tall wall's patch's lamp irradiance is averaged
#: Walls reflecting less than this diffusely are left out of the diffuse term: black boards
#: (0.02) add ~1 % of a board's light.
MIN_DIFFUSE = 0.05


def occluded(origins: np.ndarray, targets: np.ndarray, h_origin: np.ndarray,
             h_target: np.ndarray, scenario: KoalaScenario,
             exclude: np.ndarray | None = None) -> np.ndarray:
    """(N,) bool: is the straight path origin→target (with end heights) blocked by a wall?

    ``exclude`` (N,) names a segment index ignored per path (the reflecting wall itself), -1 none.
    """
    o, t = np.asarray(origins, float).reshape(-1, 2), np.asarray(targets, float).reshape(-1, 2)
    if len(scenario.segments) == 0 or len(o) == 0:
        return np.zeros(len(o), dtype=bool)
    v = t - o
    dist = np.sqrt(np.sum(v * v, axis=1))
    u = v / np.maximum(dist, 1e-12)[:, None]
    hits = _ray_segment_distances(o, u, scenario.segments)  # (N, M)
    along = hits < dist[:, None] * (1.0 - 1e-9)
    if exclude is not None:
        along &= np.arange(len(scenario.segments))[None, :] != np.asarray(exclude)[:, None]
    frac = np.where(along, hits, 0.0) / np.maximum(dist, 1e-12)[:, None]
    ray_height = np.asarray(h_origin)[:, None] + (np.asarray(h_target) - np.asarray(h_origin))[
        :, None] * frac
    return np.any(along & (ray_height < scenario.height[None, :]), axis=1)


def emission(sc: KoalaScenario, lamp: np.ndarray, towards: np.ndarray) -> np.ndarray:
    """Relative intensity a lamp sends towards points: 1 for an isotropic lamp, and
    ((1 + cos θ) / 2)^k at θ off a spot lamp's axis (smooth, zero straight behind it)."""
    lamp = np.asarray(lamp)
    v = towards - sc.lights[lamp]
    cos = np.sum(v * sc.light_aim[lamp], axis=-1) / np.sqrt(np.maximum(np.sum(v * v, -1), 1e-24))
    return (0.5 * (1.0 + cos)) ** sc.light_beam[lamp]


def _response(sensor_dirs: np.ndarray, pos: np.ndarray, source: np.ndarray) -> tuple:
    """Cosine-power response (S, K) of sensors to sources (S, K, 2) and squared distance."""
    v = source - pos[:, None, :]
    d2 = np.sum(v * v, axis=-1)
    cos = np.sum(v * sensor_dirs[:, None, :], axis=-1) / np.sqrt(np.maximum(d2, 1e-24))
    return np.maximum(cos, 0.0) ** COS_POWER, d2


def _side(segments: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Sign of the cross product (segment direction × (point − a)): which side of each line."""
    a, e = segments[..., 0:2], segments[..., 2:4] - segments[..., 0:2]
    w = points - a
    return np.sign(e[..., 0] * w[..., 1] - e[..., 1] * w[..., 0])


def direct_light(pos: np.ndarray, dirs: np.ndarray, sc: KoalaScenario) -> np.ndarray:
    """(S,) irradiance from the lamps seen directly (occluded by walls, with heights)."""
    n_s, n_l = len(pos), len(sc.lights)
    if n_l == 0:
        return np.zeros(n_s)
    src = np.broadcast_to(sc.lights[None], (n_s, n_l, 2))
    resp, d2 = _response(dirs, pos, src)
    blocked = occluded(np.repeat(pos, n_l, axis=0), src.reshape(-1, 2),
                       np.full(n_s * n_l, SENSOR_HEIGHT), np.tile(sc.light_height, n_s),
                       sc).reshape(n_s, n_l)
    lamps = np.broadcast_to(np.arange(n_l)[None], (n_s, n_l))
    emit = emission(sc, lamps, np.broadcast_to(pos[:, None, :], (n_s, n_l, 2)))
    return np.sum(np.where(blocked, 0.0, emit * resp * sc.light_intensity / (d2 + EPS_D2)),
                  axis=1)


def mirror_light(pos: np.ndarray, dirs: np.ndarray, sc: KoalaScenario) -> np.ndarray:
    """(S,) irradiance from mirror images of the lamps in the specular walls."""
    walls = np.flatnonzero(sc.specular > 0)
    n_s, n_l = len(pos), len(sc.lights)
    if len(walls) == 0 or n_l == 0:
        return np.zeros(n_s)
    seg = sc.segments[walls]                                   # (W, 4)
    a, e = seg[:, 0:2], seg[:, 2:4] - seg[:, 0:2]
    n = np.stack([-e[:, 1], e[:, 0]], axis=1) / np.linalg.norm(e, axis=1)[:, None]
    # Image of lamp l in wall w's line: reflect across the line.
    rel = sc.lights[None, :, :] - a[:, None, :]                # (W, L, 2)
    image = sc.lights[None] - 2.0 * np.sum(rel * n[:, None, :], axis=-1)[..., None] * n[:, None]
    # Per (sensor, wall, lamp): the ray from the sensor to the image must cross that wall.
    S, W, L = n_s, len(walls), n_l
    o = np.broadcast_to(pos[:, None, None, :], (S, W, L, 2)).reshape(-1, 2)
    img = np.broadcast_to(image[None], (S, W, L, 2)).reshape(-1, 2)
    v = img - o
    dist = np.sqrt(np.sum(v * v, axis=1))
    u = v / np.maximum(dist, 1e-12)[:, None]
    w_idx = np.broadcast_to(np.arange(W)[None, :, None], (S, W, L)).reshape(-1)
    lamp = np.broadcast_to(np.arange(L)[None, None, :], (S, W, L)).reshape(-1)
    t_w = _own_wall_hit(o, u, seg, w_idx)
    # A mirror image exists only for a sensor on the lamp's side of the wall.
    side_o = _side(seg[w_idx], o)
    same_side = (side_o == _side(seg[w_idx], sc.lights[lamp])) & (side_o != 0)
    ok = np.isfinite(t_w) & same_side
    hit_point = o + u * np.where(ok, t_w, 0.0)[:, None]
    wall_ids = walls[w_idx]
    # Height of the reflection point on the straight (unfolded) path sensor → image.
    h_l = sc.light_height[lamp]
    frac = np.where(ok, t_w / np.maximum(dist, 1e-12), 0.0)
    h_hit = SENSOR_HEIGHT + (h_l - SENSOR_HEIGHT) * frac
    ok &= h_hit < sc.height[wall_ids]  # the path meets the wall below its top
    ok &= ~occluded(o, hit_point, np.full(len(o), SENSOR_HEIGHT), h_hit, sc, wall_ids)
    ok &= ~occluded(hit_point, sc.lights[lamp], h_hit, h_l, sc, wall_ids)
    d_dirs = np.repeat(dirs, W * L, axis=0)
    cos = np.maximum(np.sum(u * d_dirs, axis=1), 0.0) ** COS_POWER
    value = (sc.specular[wall_ids] * sc.light_intensity[lamp] * emission(sc, lamp, hit_point)
             * cos / (dist * dist + EPS_D2))
    return np.sum(np.where(ok, value, 0.0).reshape(S, W * L), axis=1)


def _own_wall_hit(o: np.ndarray, u: np.ndarray, seg: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Distance along ray r to segment ``seg[idx[r]]`` (inf where it misses), per ray."""
    out = np.full(len(o), np.inf)
    for w in range(len(seg)):
        rows = np.flatnonzero(idx == w)
        if len(rows):
            out[rows] = _ray_segment_distances(o[rows], u[rows], seg[w:w + 1])[:, 0]
    return out


class Patches(NamedTuple):
    """The matte walls cut into patches, with what the lamps give each (the lamps do not move,
    so the lamp → patch half of the diffuse term is computed once per scenario)."""

    centre: np.ndarray     # (P, 2) m
    normal: np.ndarray     # (P, 2) unit, horizontal
    area: np.ndarray       # (P,) m²
    owner: np.ndarray      # (P,) segment index
    z: np.ndarray          # (P,) height at which the patch is seen and lit (m)
    solid: np.ndarray      # (P,) 1.0: geometry in 3-D (a row of a tall wall); 0.0: in plan
    half: np.ndarray       # (P,) half the row's height (0 for a board)
    irradiance: np.ndarray  # (P, L) from each lamp, on the side facing it (0 when blocked)
    lamp_side: np.ndarray  # (P, L) sign of the lamp's side of the patch
    outer: np.ndarray | None = None  # (M,) the scenario's ``outer_walls`` (None: computed)


def _lamp_irradiance(sc: KoalaScenario, c: np.ndarray, n: np.ndarray, owner: np.ndarray,
                     z: np.ndarray, solid: np.ndarray) -> np.ndarray:
    """(N, L) irradiance of wall points ``c`` (normals ``n``, heights ``z``) from each lamp, on
    the side facing it: cosine of incidence over d² (3-D where ``solid``), 0 where blocked."""
    P, L = len(c), len(sc.lights)
    v = sc.lights[None, :, :] - c[:, None, :]                          # (P, L, 2)
    dz = sc.light_height[None, :] - z[:, None]
    d2 = np.sum(v * v, axis=-1) + solid[:, None] * dz * dz
    cos_in = np.abs(np.sum(v * n[:, None, :], axis=-1)) / np.sqrt(d2)
    blocked = occluded(np.repeat(c, L, axis=0), np.tile(sc.lights, (P, 1)),
                       np.repeat(z, L), np.tile(sc.light_height, P), sc,
                       np.repeat(owner, L)).reshape(P, L)
    emit = emission(sc, np.broadcast_to(np.arange(L)[None], (P, L)),
                    np.broadcast_to(c[:, None, :], (P, L, 2)))
    return np.where(blocked, 0.0, emit * sc.light_intensity[None] * cos_in / (d2 + EPS_D2))


def wall_patches(sc: KoalaScenario, patch_length: float = PATCH_LENGTH,
                 tall_patch: float = TALL_PATCH, row_height: float = ROW_HEIGHT,
                 sub_cell: float = SUB_CELL) -> Patches:
    """The patches of every wall with a diffuse part, and the irradiance the lamps give each.

    A wall up to ``TALL_WALL`` tall (a board) is one row of ``patch_length`` patches taken at
    sensor height, area = length × the wall's height (the lamp, above the boards, lights the
    whole face). A taller wall (the hall's) is cut into rows at most ``row_height`` tall and
    patches ``tall_patch`` long, each seen from its centre in 3-D (a board between it and the
    sensor hides only a wall's lower rows) and lit by the mean irradiance over ``sub_cell``
    cells (a lamp near the wall lights a coarse patch very unevenly; a board shades only the
    wall's lower part). Patches no lamp reaches are dropped (they add nothing).
    """
    L = len(sc.lights)
    parts: list[tuple] = []
    for m in np.flatnonzero(sc.diffuse >= MIN_DIFFUSE):
        a, b = sc.segments[m, 0:2], sc.segments[m, 2:4]
        length, height = float(np.linalg.norm(b - a)), float(sc.height[m])
        e = (b - a) / length
        normal = np.array([-e[1], e[0]])
        if height <= TALL_WALL:   # a board: as in plan, at sensor height
            k = max(1, int(np.ceil(length / patch_length - 1e-9)))
            c = a + ((np.arange(k) + 0.5) / k)[:, None] * (b - a)
            z, solid = np.full(k, SENSOR_HEIGHT), np.zeros(k)
            irr = _lamp_irradiance(sc, c, np.tile(normal, (k, 1)), np.full(k, m), z, solid)
            parts.append((c, z, solid, np.full(k, length / k * height), irr, m, normal,
                          np.zeros(k)))
            continue
        rows = max(1, int(np.ceil(height / row_height - 1e-9)))
        k = max(1, int(np.ceil(length / tall_patch - 1e-9)))
        ns, nz = (max(1, int(np.ceil(size / sub_cell - 1e-9)))
                  for size in (length / k, height / rows))
        # Patch centres (k·rows) and their sub-cell centres (k·rows, ns·nz).
        fu = (np.arange(k * ns) + 0.5) / (k * ns)                 # along, sub-cells
        fz = (np.arange(rows * nz) + 0.5) / (rows * nz) * height  # up, sub-cells
        su = a + fu[:, None] * (b - a)
        pts = np.broadcast_to(su[None, :, :], (rows * nz, k * ns, 2)).reshape(-1, 2)
        zz = np.broadcast_to(fz[:, None], (rows * nz, k * ns)).reshape(-1)
        irr = _lamp_irradiance(sc, pts, np.tile(normal, (len(pts), 1)), np.full(len(pts), m),
                               zz, np.ones(len(pts)))
        irr = irr.reshape(rows, nz, k, ns, L).mean(axis=(1, 3)).reshape(rows * k, L)
        c = np.tile(a + ((np.arange(k) + 0.5) / k)[:, None] * (b - a), (rows, 1))
        z = np.repeat((np.arange(rows) + 0.5) / rows * height, k)
        parts.append((c, z, np.ones(rows * k), np.full(rows * k, length / k * height / rows),
                      irr, m, normal, np.full(rows * k, 0.5 * height / rows)))
    if not parts or L == 0:
        z0 = np.zeros(0)
        return Patches(np.zeros((0, 2)), np.zeros((0, 2)), z0, np.zeros(0, np.int64), z0, z0,
                       z0, np.zeros((0, L)), np.zeros((0, L)))
    c = np.vstack([q[0] for q in parts])
    normals = np.vstack([np.tile(q[6], (len(q[0]), 1)) for q in parts])
    owner = np.concatenate([np.full(len(q[0]), q[5]) for q in parts]).astype(np.int64)
    irr = np.vstack([q[4] for q in parts])
    side = np.sign(np.sum((sc.lights[None, :, :] - c[:, None, :]) * normals[:, None, :], -1))
    keep = np.any(irr > 0.0, axis=1)
    return Patches(c[keep], normals[keep], np.concatenate([q[3] for q in parts])[keep],
                   owner[keep], np.concatenate([q[1] for q in parts])[keep],
                   np.concatenate([q[2] for q in parts])[keep],
                   np.concatenate([q[7] for q in parts])[keep], irr[keep], side[keep],
                   outer_walls(sc))


def diffuse_light(pos: np.ndarray, dirs: np.ndarray, sc: KoalaScenario,
                  patches: Patches | None = None) -> np.ndarray:
    """(S,) irradiance from the matte part of the walls, each patch a Lambertian emitter lit by
    the lamps (both paths occluded by walls, with heights: ``wall_patches``)."""
    pt = wall_patches(sc) if patches is None else patches
    c, n, owner = pt.centre, pt.normal, pt.owner
    n_s = len(pos)
    if len(c) == 0:
        return np.zeros(n_s)
    # Radiance towards each sensor: only from the lit side of the patch.
    wx = pos[:, 0, None] - c[None, :, 0]                               # (S, P)
    wy = pos[:, 1, None] - c[None, :, 1]
    along_n = wx * n[None, :, 0] + wy * n[None, :, 1]
    dz = pt.z - SENSOR_HEIGHT
    dw2 = wx * wx + wy * wy + (pt.solid * dz * dz)[None, :]
    dw = np.sqrt(np.maximum(dw2, 1e-24))
    cos_out = np.abs(along_n) / dw
    if pt.irradiance.shape[1] == 1:
        lit = np.where(np.sign(along_n) == pt.lamp_side[None, :, 0], pt.irradiance[None, :, 0],
                       0.0)
    else:
        lit = np.einsum("spl,pl->sp", (np.sign(along_n)[:, :, None] == pt.lamp_side[None]
                                       ).astype(float), pt.irradiance)
    # The sensor's cosine-power response to the patch's direction (in 3-D for a tall wall's
    # rows: a patch high above the sensor is seen off its axis).
    resp = np.maximum(-(wx * dirs[:, 0, None] + wy * dirs[:, 1, None]) / dw, 0.0) ** COS_POWER
    seen = visible_fraction(pos, pt, sc)
    # Radiance ρ E / π times the patch's area times the cosines over d².
    value = (sc.diffuse[owner][None] * lit * cos_out * pt.area[None] / (np.pi * (dw2 + EPS_D2))
             * resp)
    return np.sum(seen * value, axis=1)


def outer_walls(sc: KoalaScenario) -> np.ndarray:
    """(M,) for each segment the side (±1) of its line on which every other wall's ends and
    every lamp lie (on the line allowed), 0 if they are on both sides (or all on the line):
    e.g. the sides of a convex hall around everything else. A straight path between two
    points strictly on that side cannot cross such a segment, so it never occludes one."""
    seg = sc.segments
    pts = np.vstack([seg[:, 0:2], seg[:, 2:4], sc.lights])
    out = np.zeros(len(seg))
    for m in range(len(seg)):
        side = _side(np.broadcast_to(seg[m], (len(pts), 4)), pts)
        if not (np.any(side > 0) and np.any(side < 0)):
            out[m] = 1.0 if np.any(side > 0) else (-1.0 if np.any(side < 0) else 0.0)
    return out


def visible_fraction(pos: np.ndarray, pt: Patches, sc: KoalaScenario) -> np.ndarray:
    """(S, P) the fraction of each patch's vertical span ``z ± half`` that sensors at ``pos``
    (at ``SENSOR_HEIGHT``) see past the walls in between (not the patch's own). A wall of
    height H crossed at a fraction f of the way hides the patch's column below
    h + (H − h) / f, h the sensor's height: the span above the highest such cut is seen. A
    board's patch (``half`` 0, taken at one height): 1.0 if the straight path is clear, else
    0.0 (``occluded``). Outer walls (``outer_walls``) are skipped while every sensor is on
    their inner side."""
    seg = sc.segments
    if len(seg) == 0:
        return np.ones((len(pos), len(pt.centre)))
    outer = outer_walls(sc) if pt.outer is None else pt.outer
    inner = np.flatnonzero(outer == 0)
    if len(inner) < len(seg):
        o = np.flatnonzero(outer != 0)
        sides = _side(np.broadcast_to(seg[o][None], (len(pos), len(o), 4)), pos[:, None, :])
        if np.any(sides != outer[o][None]):
            inner = np.arange(len(seg))   # a sensor not strictly inside: test every wall
    h = SENSOR_HEIGHT
    z_top = (pt.z + pt.half)[None, :]
    if len(inner) == 0:
        return np.ones((len(pos), len(pt.centre)))
    cut = np.full((len(pos), len(pt.centre)), -np.inf)
    vx = pt.centre[None, :, 0] - pos[:, 0, None]                       # (S, P) path o → t
    vy = pt.centre[None, :, 1] - pos[:, 1, None]
    for m in inner:
        ax, ay, bx, by = seg[m]
        ex, ey = bx - ax, by - ay
        den = vx * ey - vy * ex
        ok = np.abs(den) >= 1e-12
        safe = np.where(ok, den, 1.0)
        wx, wy = ax - pos[:, 0, None], ay - pos[:, 1, None]
        f = (wx * ey - wy * ex) / safe                 # fraction of the way along the path
        u = (wx * vy - wy * vx) / safe                 # where along the segment
        cross = ok & (f >= 0.0) & (f < 1.0 - 1e-9) & (u >= 0.0) & (u <= 1.0) & (pt.owner != m)
        with np.errstate(divide="ignore"):
            cut = np.maximum(cut, np.where(cross, h + (sc.height[m] - h) / np.maximum(f, 1e-300),
                                           -np.inf))
    half = pt.half[None, :]
    return np.where(half > 0, np.clip((z_top - cut) / np.maximum(2 * half, 1e-12), 0.0, 1.0),
                    (pt.z[None, :] >= cut).astype(float))
