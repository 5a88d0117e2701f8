"""Ambient light seen by each of the Koala's 16 sensors: point lamps with inverse-square falloff,
a cosine-power angular response, occlusion by walls of finite height (one ray per sensor and
source, so shadows have sharp edges), and light reflected by walls — a mirror-image source for
the specular part of a wall's surface and a Lambertian (diffuse) term for its matte part.

Why reflections: without them a white board, blue boxes and carpet between robot and lamp look
the same to the robot (environments I0, I1, I2 of the Bayesian-map experiments).

Heights: the lamp at ``light_height``, the sensors at ``SENSOR_HEIGHT``; a ray from a sensor to
a source is blocked by a wall it crosses only where the ray is still below the wall's top, so a
wall lower than the lamp casts a shadow of finite length (length ∝ wall height).
"""

from __future__ import annotations

import numpy as np

# The simulator's reference ray-segment intersection (all rays against all segments): shared so
# that proximity and light agree on where a wall is.
from pipeline.sim.geometry import _ray_segment_distances
from pipeline.sim.koala_scenario import KoalaScenario

SENSOR_HEIGHT = 0.05  # m above the floor
COS_POWER = 2.0       # angular response cos(θ)^k: about ±50° at half power
EPS_D2 = 0.01         # m²: keeps 1/d² finite at the lamp
PATCH_LENGTH = 0.25   # m: walls are cut into patches this long for the diffuse term
#: Walls reflecting less than this diffusely are left out of the diffuse term: the hall's black
#: walls (0.02) add ~1 % of a board's light and cost most of the time.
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


def wall_patches(sc: KoalaScenario) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Centres (P, 2), unit normals (P, 2), lengths (P,) and segment index (P,) of the patches
    of every wall with a diffuse part."""
    centres, normals, lengths, owner = [], [], [], []
    for m in np.flatnonzero(sc.diffuse >= MIN_DIFFUSE):
        a, b = sc.segments[m, 0:2], sc.segments[m, 2:4]
        length = float(np.linalg.norm(b - a))
        k = max(1, int(np.ceil(length / PATCH_LENGTH)))
        f = (np.arange(k) + 0.5) / k
        centres.append(a + f[:, None] * (b - a))
        e = (b - a) / length
        normals.append(np.tile([-e[1], e[0]], (k, 1)))
        lengths.append(np.full(k, length / k))
        owner.append(np.full(k, m))
    if not centres:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=np.int64)
    return (np.vstack(centres), np.vstack(normals), np.concatenate(lengths),
            np.concatenate(owner).astype(np.int64))


def diffuse_light(pos: np.ndarray, dirs: np.ndarray, sc: KoalaScenario,
                  patches: tuple | None = None) -> np.ndarray:
    """(S,) irradiance from the matte part of the walls, each patch a Lambertian emitter lit by
    the lamps (both paths occluded by walls; patches are taken at sensor height)."""
    c, n, length, owner = wall_patches(sc) if patches is None else patches
    n_s = len(pos)
    if len(c) == 0 or len(sc.lights) == 0:
        return np.zeros(n_s)
    P, L = len(c), len(sc.lights)
    # Irradiance of each patch (P,), on the side facing each lamp.
    v = sc.lights[None, :, :] - c[:, None, :]
    d2 = np.sum(v * v, axis=-1)
    cos_in = np.abs(np.sum(v * n[:, None, :], axis=-1)) / np.sqrt(d2)
    lamp_side = np.sign(np.sum(v * n[:, None, :], axis=-1))          # (P, L)
    blocked = occluded(np.repeat(c, L, axis=0), np.tile(sc.lights, (P, 1)),
                       np.full(P * L, SENSOR_HEIGHT), np.tile(sc.light_height, P), sc,
                       np.repeat(owner, L)).reshape(P, L)
    emit = emission(sc, np.broadcast_to(np.arange(L)[None], (P, L)),
                    np.broadcast_to(c[:, None, :], (P, L, 2)))
    irr = np.where(blocked, 0.0, emit * sc.light_intensity[None] * cos_in / (d2 + EPS_D2))
    # Radiance towards each sensor: only from the lit side of the patch.
    w = pos[:, None, :] - c[None, :, :]                                # (S, P, 2)
    dw2 = np.sum(w * w, axis=-1)
    side = np.sign(np.sum(w * n[None], axis=-1))                        # (S, P)
    cos_out = np.abs(np.sum(w * n[None], axis=-1)) / np.sqrt(np.maximum(dw2, 1e-24))
    lit = np.einsum("spl,pl->sp", (side[:, :, None] == lamp_side[None]).astype(float), irr)
    resp, _ = _response(dirs, pos, np.broadcast_to(c[None], (n_s, P, 2)))
    seen = ~occluded(np.repeat(pos, P, axis=0), np.tile(c, (n_s, 1)),
                     np.full(n_s * P, SENSOR_HEIGHT), np.full(n_s * P, SENSOR_HEIGHT), sc,
                     np.tile(owner, n_s)).reshape(n_s, P)
    # A patch's area is its length times the wall's height (the lamp, above the boards,
    # lights the whole face): radiance ρ E / π times area times the cosines over d².
    area = length * sc.height[owner]
    value = (sc.diffuse[owner][None] * lit * cos_out * area[None] / (np.pi * (dw2 + EPS_D2))
             * resp)
    return np.sum(np.where(seen, value, 0.0), axis=1)
