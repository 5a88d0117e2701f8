"""All compiled code of the simulator: ray casting, clearance, arcs, batched sense and step.

Why one file: numba's on-disk cache (``cache=True``) notices only edits to the file of the
function it caches, not to the helpers it calls from other files, so helpers and the kernels
that inline them live together here.

The mathematics, operation order and tie rules are those of the plain-numpy references
(:mod:`pipeline.sim.geometry`, :func:`pipeline.sim.robot.integrate_arc`,
:mod:`pipeline.sim.batch_numpy`); the tests check they agree (to 1e-12, and bit for bit on
whole runs). Written as loops over a robot's bundle of rays, one robot at a time.

Batched kernels. Each robot's work is a function of its index (``_sense_one``, ``_step_one``);
a driver loops over robots serially or with ``prange`` over the cores. Results do not depend
on the driver: robot i writes only row i and, in independent worlds, reads only its own
world. In a shared world the step runs serially in robot order (Gauss–Seidel: robot i sees
robots j < i where they have just moved to and j > i where they were), so no two robots can
move into the same free space in one step; the rules are in :mod:`pipeline.sim.robot`.
Obstacles a robot sees and hits: static segments, static circles, the moving circles of its
world (``dyn_pos[world_of[i]]``) and, in a shared world, the other robots' discs, in that
order (which decides exact ties).
"""

from __future__ import annotations

import math
import os

import numpy as np
from numba import njit, prange

from pipeline.sim.geometry import NO_HIT, PARALLEL_EPS, Scene
from pipeline.sim.robot import STRAIGHT_EPS

# Worker threads of a parallel region busy-wait for the next region by default (libgomp's
# active wait policy). On a shared 2-core machine any other load then costs whole time slices
# at every barrier: 50 robots ran 60 times slower under a load average of 9. Waiting passively
# costs tens of microseconds per region instead, which pipeline.sim.batch.PARALLEL_FROM
# amortises. Set before numba starts its thread pool (at the first parallel call); an
# OMP_WAIT_POLICY already in the environment wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

# ---- a bundle of rays -------------------------------------------------------------------
# Rays are held as arrays ox, oy, dx, dy (one entry per ray) with the nearest hit so far in
# best, colour. Each primitive is tested against every ray of the bundle in a branch-free
# inner loop, which the compiler can vectorise: rays fan out in all directions, so per-ray
# branches would mispredict half the time (3x slower, measured).


@njit(cache=True, error_model="numpy")
def rays_segments(ox, oy, dx, dy, max_range, segments, colours, best, colour):
    """Ray o + t·d against segment a + u·e: hit iff t ≥ 0 and 0 ≤ u ≤ 1. The numerators are
    sign-normalised by the denominator instead of divided (one division, for t)."""
    for k in range(segments.shape[0]):
        ax, ay = segments[k, 0], segments[k, 1]
        ex, ey = segments[k, 2] - ax, segments[k, 3] - ay
        ck = colours[k]
        for r in range(ox.shape[0]):
            den = dx[r] * ey - dy[r] * ex
            wx, wy = ax - ox[r], ay - oy[r]
            t_num = wx * ey - wy * ex
            u_num = wx * dy[r] - wy * dx[r]
            flip = den < 0.0
            den = -den if flip else den
            t_num = -t_num if flip else t_num
            u_num = -u_num if flip else u_num
            t = t_num / max(den, PARALLEL_EPS)  # = t_num / den whenever it counts, exactly
            hit = ((den >= PARALLEL_EPS) & (t_num >= 0.0) & (u_num >= 0.0) & (u_num <= den)
                   & (t <= max_range) & (t < best[r]))
            best[r] = t if hit else best[r]
            colour[r] = ck if hit else colour[r]


@njit(cache=True, error_model="numpy")
def rays_circle(ox, oy, dx, dy, max_range, cx, cy, radius, ck, best, colour):
    """Rays against one circle: 0 from inside, the near root from outside, else no hit."""
    for r in range(ox.shape[0]):
        fx, fy = ox[r] - cx, oy[r] - cy
        b = fx * dx[r] + fy * dy[r]
        c = fx * fx + fy * fy - radius * radius
        disc = b * b - c
        t = -b - math.sqrt(max(disc, 0.0))
        t = 0.0 if c <= 0.0 else (t if (disc >= 0.0) & (t >= 0.0) else np.inf)
        hit = (t <= max_range) & (t < best[r])
        best[r] = t if hit else best[r]
        colour[r] = ck if hit else colour[r]


@njit(cache=True, error_model="numpy")
def rays_circles(ox, oy, dx, dy, max_range, circles, colours, best, colour):
    for k in range(circles.shape[0]):
        rays_circle(ox, oy, dx, dy, max_range, circles[k, 0], circles[k, 1], circles[k, 2],
                    colours[k], best, colour)


# ---- one point -----------------------------------------------------------------------------

@njit(cache=True, error_model="numpy")
def point_segments(px, py, segments, best, nx, ny):
    """Nearest of (best, normal) and the distance to every segment."""
    for k in range(segments.shape[0]):
        ax, ay = segments[k, 0], segments[k, 1]
        ex, ey = segments[k, 2] - ax, segments[k, 3] - ay
        ee = max(ex * ex + ey * ey, 1e-300)
        u = min(max(((px - ax) * ex + (py - ay) * ey) / ee, 0.0), 1.0)
        qx, qy = px - (ax + u * ex), py - (ay + u * ey)
        d = math.sqrt(qx * qx + qy * qy)
        if d < best:
            best, nx, ny = d, qx, qy
    return best, nx, ny


@njit(cache=True, error_model="numpy")
def point_circle(px, py, cx, cy, r, best, nx, ny):
    qx, qy = px - cx, py - cy
    d = math.sqrt(qx * qx + qy * qy) - r
    if d < best:
        return d, qx, qy
    return best, nx, ny


@njit(cache=True, error_model="numpy")
def unit(nx, ny):
    length = math.sqrt(nx * nx + ny * ny)
    if length > 0.0:
        return nx / length, ny / length
    return 0.0, 0.0


@njit(cache=True, error_model="numpy")
def cast_rays_kernel(origins, directions, segments, segment_colours, circles, circle_colours,
                     max_range, out_range, out_colour):
    """Rays in bundles of 64 (small enough to stay in the L1 cache)."""
    n = origins.shape[0]
    for start in range(0, n, 64):
        stop = min(start + 64, n)
        ox, oy = origins[start:stop, 0].copy(), origins[start:stop, 1].copy()
        dx, dy = directions[start:stop, 0].copy(), directions[start:stop, 1].copy()
        best = np.full(stop - start, np.inf)
        colour = np.full(stop - start, NO_HIT, dtype=np.int64)
        rays_segments(ox, oy, dx, dy, max_range, segments, segment_colours, best, colour)
        rays_circles(ox, oy, dx, dy, max_range, circles, circle_colours, best, colour)
        out_range[start:stop] = best
        out_colour[start:stop] = colour


@njit(cache=True, error_model="numpy")
def point_clearance_kernel(points, segments, circles, out_dist, out_normal):
    for i in range(points.shape[0]):
        px, py = points[i, 0], points[i, 1]
        best, nx, ny = point_segments(px, py, segments, np.inf, 0.0, 0.0)
        for k in range(circles.shape[0]):
            best, nx, ny = point_circle(px, py, circles[k, 0], circles[k, 1], circles[k, 2],
                                        best, nx, ny)
        out_dist[i] = best
        out_normal[i, 0], out_normal[i, 1] = unit(nx, ny)


@njit(cache=True, error_model="numpy")
def arc_step(x, y, th, v, w, dt):
    """Scalar :func:`integrate_arc` (same formulas, same order)."""
    th_new = th + w * dt
    if abs(w) < STRAIGHT_EPS:
        mid = th + 0.5 * w * dt
        x_new, y_new = x + v * dt * math.cos(mid), y + v * dt * math.sin(mid)
    else:
        x_new = x + v / w * (math.sin(th_new) - math.sin(th))
        y_new = y + -v / w * (math.cos(th_new) - math.cos(th))
    th_wrapped = math.pi - ((math.pi - th_new) % (2.0 * math.pi))
    return x_new, y_new, th_wrapped


# ---- batched sensing and stepping ---------------------------------------------------------

@njit(cache=True, error_model="numpy")
def _sense_one(i, poses, world_of, ray_origins, ray_dirs, rays_per_beam, max_range, segments,
               segment_colours, circles, circle_colours, dyn_pos, dyn_radius, dyn_colour, shared,
               robot_radius, robot_colour, out_range, out_colour):
    """Robot i's rays (body frame -> world frame), cast, then the nearest hit per beam."""
    n_rays = ray_origins.shape[0]
    ox, oy, dx, dy = np.empty(n_rays), np.empty(n_rays), np.empty(n_rays), np.empty(n_rays)
    best = np.full(n_rays, np.inf)
    colour = np.full(n_rays, NO_HIT, dtype=np.int64)
    x, y = poses[i, 0], poses[i, 1]
    c, s = math.cos(poses[i, 2]), math.sin(poses[i, 2])
    for r in range(n_rays):
        ox[r] = x + (c * ray_origins[r, 0] - s * ray_origins[r, 1])
        oy[r] = y + (s * ray_origins[r, 0] + c * ray_origins[r, 1])
        dx[r] = c * ray_dirs[r, 0] - s * ray_dirs[r, 1]
        dy[r] = s * ray_dirs[r, 0] + c * ray_dirs[r, 1]
    rays_segments(ox, oy, dx, dy, max_range, segments, segment_colours, best, colour)
    rays_circles(ox, oy, dx, dy, max_range, circles, circle_colours, best, colour)
    w = world_of[i]
    for k in range(dyn_pos.shape[1]):
        rays_circle(ox, oy, dx, dy, max_range, dyn_pos[w, k, 0], dyn_pos[w, k, 1],
                    dyn_radius[k], dyn_colour[k], best, colour)
    if shared:
        for j in range(poses.shape[0]):
            if j != i:
                rays_circle(ox, oy, dx, dy, max_range, poses[j, 0], poses[j, 1], robot_radius,
                            robot_colour, best, colour)
    for b in range(n_rays // rays_per_beam):
        beam_best, beam_colour = np.inf, NO_HIT
        for r in range(b * rays_per_beam, (b + 1) * rays_per_beam):
            if best[r] < beam_best:
                beam_best, beam_colour = best[r], colour[r]
        out_range[i, b], out_colour[i, b] = beam_best, beam_colour


@njit(cache=True, error_model="numpy")
def sense_serial(poses, world_of, ray_origins, ray_dirs, rays_per_beam, max_range, segments,
                 segment_colours, circles, circle_colours, dyn_pos, dyn_radius, dyn_colour,
                 shared, robot_radius, robot_colour, out_range, out_colour):
    for i in range(poses.shape[0]):
        _sense_one(i, poses, world_of, ray_origins, ray_dirs, rays_per_beam, max_range,
                   segments, segment_colours, circles, circle_colours, dyn_pos, dyn_radius,
                   dyn_colour, shared, robot_radius, robot_colour, out_range, out_colour)


@njit(cache=True, parallel=True, error_model="numpy")
def sense_parallel(poses, world_of, ray_origins, ray_dirs, rays_per_beam, max_range, segments,
                   segment_colours, circles, circle_colours, dyn_pos, dyn_radius, dyn_colour,
                   shared, robot_radius, robot_colour, out_range, out_colour):
    for i in prange(poses.shape[0]):
        _sense_one(i, poses, world_of, ray_origins, ray_dirs, rays_per_beam, max_range,
                   segments, segment_colours, circles, circle_colours, dyn_pos, dyn_radius,
                   dyn_colour, shared, robot_radius, robot_colour, out_range, out_colour)


@njit(cache=True, error_model="numpy")
def _clearance(i, px, py, w, poses, segments, circles, dyn_pos, dyn_radius, shared, radius):
    """Footprint clearance of robot i at (px, py) and the unit normal of the nearest surface."""
    best, nx, ny = point_segments(px, py, segments, np.inf, 0.0, 0.0)
    for k in range(circles.shape[0]):
        best, nx, ny = point_circle(px, py, circles[k, 0], circles[k, 1], circles[k, 2],
                                    best, nx, ny)
    for k in range(dyn_pos.shape[1]):
        best, nx, ny = point_circle(px, py, dyn_pos[w, k, 0], dyn_pos[w, k, 1], dyn_radius[k],
                                    best, nx, ny)
    if shared:
        for j in range(poses.shape[0]):
            if j != i:
                best, nx, ny = point_circle(px, py, poses[j, 0], poses[j, 1], radius,
                                            best, nx, ny)
    nx, ny = unit(nx, ny)
    return best - radius, nx, ny


@njit(cache=True, error_model="numpy")
def _step_one(i, poses, commands, eps, drive, dt, world_of, segments, circles, dyn_pos,
              dyn_radius, shared, radius, slide, contact, contact_events, contact_steps):
    """Robot i: limit and perturb its command, propose the arc, apply the collision rule,
    update its contact counters. ``drive`` = (v_max, omega_max, noise_v, noise_omega)."""
    v = min(max(commands[i, 0], -drive[0]), drive[0]) * (1.0 + drive[2] * eps[i, 0])
    w_cmd = min(max(commands[i, 1], -drive[1]), drive[1]) * (1.0 + drive[3] * eps[i, 1])
    x, y, th = poses[i, 0], poses[i, 1], poses[i, 2]
    w = world_of[i]
    xn, yn, thn = arc_step(x, y, th, v, w_cmd, dt)
    c_old, _, _ = _clearance(i, x, y, w, poses, segments, circles, dyn_pos, dyn_radius,
                             shared, radius)
    c_new, nx, ny = _clearance(i, xn, yn, w, poses, segments, circles, dyn_pos, dyn_radius,
                               shared, radius)
    fx, fy, c_fin = xn, yn, c_new
    if not (c_new >= 0.0 or c_new >= c_old):
        fx, fy, c_fin = x, y, c_old
        if slide >= 0.0:  # slide = the friction coefficient; < 0: stop
            ddx, ddy = xn - x, yn - y
            dot = ddx * nx + ddy * ny
            if dot < 0.0:
                tx, ty = ddx - dot * nx, ddy - dot * ny
                if slide > 0.0:  # Coulomb: the push into the obstacle brakes the slide
                    tn = np.sqrt(tx * tx + ty * ty)
                    keep = max(0.0, 1.0 - slide * (-dot) / tn) if tn > 0.0 else 0.0
                    tx, ty = tx * keep, ty * keep
                sx, sy = x + tx, y + ty
                c_s, _, _ = _clearance(i, sx, sy, w, poses, segments, circles, dyn_pos,
                                       dyn_radius, shared, radius)
                if c_s >= 0.0 or c_s >= c_old:
                    fx, fy, c_fin = sx, sy, c_s
    poses[i, 0], poses[i, 1], poses[i, 2] = fx, fy, thn
    touching = c_new < 0.0 or c_fin < 0.0
    if touching:
        contact_steps[i] += 1
        if not contact[i]:
            contact_events[i] += 1
    contact[i] = touching


@njit(cache=True, error_model="numpy")
def step_serial(poses, commands, eps, drive, dt, world_of, segments, circles, dyn_pos,
                dyn_radius, shared, radius, slide, contact, contact_events, contact_steps):
    for i in range(poses.shape[0]):
        _step_one(i, poses, commands, eps, drive, dt, world_of, segments, circles, dyn_pos,
                  dyn_radius, shared, radius, slide, contact, contact_events, contact_steps)


@njit(cache=True, parallel=True, error_model="numpy")
def step_parallel(poses, commands, eps, drive, dt, world_of, segments, circles, dyn_pos,
                  dyn_radius, shared, radius, slide, contact, contact_events, contact_steps):
    """Independent worlds only (robot i reads no other robot)."""
    for i in prange(poses.shape[0]):
        _step_one(i, poses, commands, eps, drive, dt, world_of, segments, circles, dyn_pos,
                  dyn_radius, shared, radius, slide, contact, contact_events, contact_steps)


# ---- array wrappers -----------------------------------------------------------------------

def cast_rays(origins: np.ndarray, directions: np.ndarray, scene: Scene,
              max_range: float) -> tuple[np.ndarray, np.ndarray]:
    """Compiled :func:`pipeline.sim.geometry.cast_rays_numpy`: same arguments, same results."""
    o = np.asarray(origins, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    shape = np.broadcast_shapes(o.shape, d.shape)[:-1]
    o = np.ascontiguousarray(np.broadcast_to(o, shape + (2,)).reshape(-1, 2))
    d = np.ascontiguousarray(np.broadcast_to(d, shape + (2,)).reshape(-1, 2))
    out_range = np.empty(len(o))
    out_colour = np.empty(len(o), dtype=np.int64)
    cast_rays_kernel(o, d, scene.segments, scene.segment_colours, scene.circles,
                     scene.circle_colours, float(max_range), out_range, out_colour)
    return out_range.reshape(shape), out_colour.reshape(shape)


def point_clearance(points: np.ndarray, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Compiled :func:`pipeline.sim.geometry.point_clearance_numpy`."""
    p = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 2))
    out_dist, out_normal = np.empty(len(p)), np.empty((len(p), 2))
    point_clearance_kernel(p, scene.segments, scene.circles, out_dist, out_normal)
    return out_dist, out_normal
