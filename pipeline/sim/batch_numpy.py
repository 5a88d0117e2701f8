"""Plain-numpy batched sensing and stepping: the readable reference for the compiled kernels.

Same inputs, rules, operation order and tie-breaking as :mod:`pipeline.sim.kernels`, by
broadcasting every ray of every robot against every primitive. It is what a straightforward
numpy simulator does, and the benchmark's reference for the kernels' speed.
"""

from __future__ import annotations

import numpy as np

from pipeline.sim.geometry import (
    NO_HIT,
    Scene,
    _first_hit,
    _norm,
    _ray_circle_distances,
    _ray_segment_distances,
    point_clearance_numpy,
)
from pipeline.sim.robot import integrate_arc


def _world_rays(poses: np.ndarray, ray_origins: np.ndarray, ray_dirs: np.ndarray):
    """World-frame ray origins and directions (N, R, 2) of body-frame rays (R, 2)."""
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    ox = poses[:, 0:1] + (c * ray_origins[None, :, 0] - s * ray_origins[None, :, 1])
    oy = poses[:, 1:2] + (s * ray_origins[None, :, 0] + c * ray_origins[None, :, 1])
    dx = c * ray_dirs[None, :, 0] - s * ray_dirs[None, :, 1]
    dy = s * ray_dirs[None, :, 0] + c * ray_dirs[None, :, 1]
    return np.stack([ox, oy], axis=-1), np.stack([dx, dy], axis=-1)


def _ray_circles_per_robot(o: np.ndarray, d: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """(N, R, K) distances from robot n's rays (N, R, 2) to robot n's circles (N, K, 3); the
    arithmetic of :func:`pipeline.sim.geometry._ray_circle_distances`, broadcast per robot."""
    fx = o[:, :, None, 0] - circles[:, None, :, 0]
    fy = o[:, :, None, 1] - circles[:, None, :, 1]
    b = fx * d[:, :, None, 0] + fy * d[:, :, None, 1]
    c = fx * fx + fy * fy - circles[:, None, :, 2] ** 2
    disc = b * b - c
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(disc)
    hit = (disc >= 0.0) & (t >= 0.0)
    return np.where(c <= 0.0, 0.0, np.where(hit, t, np.inf))


def _moving_circles(poses, world_of, dyn_pos, dyn_radius, shared, robot_radius):
    """(N, K + N?, 3) moving circles each robot sees: its world's movers, then other robots."""
    n = len(poses)
    movers = np.concatenate([dyn_pos[world_of],
                             np.broadcast_to(dyn_radius, (n, len(dyn_radius)))[..., None]], -1)
    if not shared:
        return movers, np.zeros((n, 0), dtype=bool)
    robots = np.broadcast_to(np.concatenate([poses[:, :2], np.full((n, 1), robot_radius)], 1),
                             (n, n, 3))
    others = ~np.eye(n, dtype=bool)
    mask = np.concatenate([np.ones((n, movers.shape[1]), dtype=bool), others], axis=1)
    return np.concatenate([movers, robots], axis=1), mask


def sense(poses, world_of, ray_origins, ray_dirs, rays_per_beam, max_range, scene: Scene,
          dyn_pos, dyn_radius, dyn_colour, shared, robot_radius, robot_colour):
    """Per beam (N, B): nearest hit distance over its rays (inf = none) and that hit's colour."""
    n, r = len(poses), len(ray_origins)
    o, d = _world_rays(poses, ray_origins, ray_dirs)
    flat_o, flat_d = o.reshape(-1, 2), d.reshape(-1, 2)
    t_static = np.concatenate([_ray_segment_distances(flat_o, flat_d, scene.segments),
                               _ray_circle_distances(flat_o, flat_d, scene.circles)], axis=1)
    circles, mask = _moving_circles(poses, world_of, dyn_pos, dyn_radius, shared, robot_radius)
    t_moving = _ray_circles_per_robot(o, d, circles)
    if shared:
        t_moving = np.where(mask[:, None, :], t_moving, np.inf)
    t = np.concatenate([t_static.reshape(n, r, -1), t_moving], axis=2)
    colours = np.concatenate([scene.segment_colours, scene.circle_colours, dyn_colour,
                              np.full(n if shared else 0, robot_colour, dtype=np.int64)])
    ray_range, ray_colour = _first_hit(t.reshape(n * r, -1), colours, max_range, (n, r))
    beams = ray_range.reshape(n, -1, rays_per_beam)
    best = np.argmin(beams, axis=2)
    beam_range = np.take_along_axis(beams, best[..., None], axis=2)[..., 0]
    beam_colour = np.take_along_axis(ray_colour.reshape(n, -1, rays_per_beam), best[..., None],
                                     axis=2)[..., 0]
    return beam_range, np.where(np.isfinite(beam_range), beam_colour, NO_HIT)


def clearance(points, robots, poses, world_of, scene: Scene, dyn_pos, dyn_radius, shared,
              radius):
    """Footprint clearance (P,) and nearest-surface normals (P, 2) of ``robots[p]`` standing at
    ``points[p]``, against the scene, its world's movers and (shared) the other robots."""
    dist, normal = point_clearance_numpy(points, scene)
    dists, normals = [dist[:, None]], [normal[:, None, :]]
    circles, mask = _moving_circles(poses, world_of, dyn_pos, dyn_radius, shared, radius)
    circles, mask = circles[robots], mask[robots]
    diff = points[:, None, :] - circles[..., 0:2]
    length = _norm(diff)
    d = length - circles[..., 2]
    if shared:
        d = np.where(mask, d, np.inf)
    unit = np.where(length[..., None] > 0.0,
                    diff / np.where(length > 0.0, length, 1.0)[..., None], 0.0)
    dists.append(d)
    normals.append(unit)
    all_d, all_n = np.concatenate(dists, axis=1), np.concatenate(normals, axis=1)
    best = np.argmin(all_d, axis=1)
    rows = np.arange(len(points))
    return all_d[rows, best] - radius, all_n[rows, best]


def _resolve(old, proposed, robots, poses, world_of, scene, dyn_pos, dyn_radius, shared,
             radius, slide):
    """Final positions and contact flags of ``robots`` moving from old to proposed (P, 2)."""
    args = (poses, world_of, scene, dyn_pos, dyn_radius, shared, radius)
    c_old, _ = clearance(old, robots, *args)
    c_new, normal = clearance(proposed, robots, *args)
    accept = (c_new >= 0.0) | (c_new >= c_old)
    final = np.where(accept[:, None], proposed, old)
    c_fin = np.where(accept, c_new, c_old)
    if slide >= 0.0:  # slide = the friction coefficient; < 0: stop
        delta = proposed - old
        dot = np.sum(delta * normal, axis=1)
        try_slide = ~accept & (dot < 0.0)
        tangent = delta - dot[:, None] * normal
        if slide > 0.0:  # Coulomb: the push into the obstacle brakes the slide
            tn = np.hypot(tangent[:, 0], tangent[:, 1])
            with np.errstate(divide="ignore", invalid="ignore"):
                keep = np.where(tn > 0.0, np.maximum(0.0, 1.0 - slide * (-dot) / tn), 0.0)
            tangent = tangent * keep[:, None]
        slid = old + tangent
        c_s, _ = clearance(slid, robots, *args)
        take = try_slide & ((c_s >= 0.0) | (c_s >= c_old))
        final = np.where(take[:, None], slid, final)
        c_fin = np.where(take, c_s, c_fin)
    return final, (c_new < 0.0) | (c_fin < 0.0)


def step(poses, commands, eps, drive, dt, world_of, scene: Scene, dyn_pos, dyn_radius, shared,
         radius, slide, contact, contact_events, contact_steps) -> None:
    """Move every robot one step, in place: poses (N, 3) and the contact counters (N,).
    ``drive`` = (v_max, omega_max, noise_v, noise_omega); ``eps`` (N, 2) standard normals."""
    limit = drive[None, 0:2]
    twists = np.minimum(np.maximum(commands, -limit), limit) * (1.0 + drive[None, 2:4] * eps)
    proposed = integrate_arc(poses, twists, dt)
    if not shared:
        robots = np.arange(len(poses))
        final, touching = _resolve(poses[:, :2], proposed[:, :2], robots, poses, world_of,
                                   scene, dyn_pos, dyn_radius, False, radius, slide)
        poses[:, :2] = final
        poses[:, 2] = proposed[:, 2]
    else:
        touching = np.zeros(len(poses), dtype=bool)
        for i in range(len(poses)):  # robot order, each seeing the others where they are now
            final, hit = _resolve(poses[i:i + 1, :2].copy(), proposed[i:i + 1, :2],
                                  np.array([i]), poses, world_of, scene, dyn_pos, dyn_radius,
                                  True, radius, slide)
            poses[i, :2], poses[i, 2], touching[i] = final[0], proposed[i, 2], hit[0]
    contact_events += touching & ~contact
    contact_steps += touching
    contact[:] = touching
