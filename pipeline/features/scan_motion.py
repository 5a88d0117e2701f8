"""Static or moving: what a short sequence of scans says about the obstacle on each side.

Why point distances after odometry: between two scans the robot itself moves and turns, so
raw range differences are large even in a static world. Each earlier scan's hit points are
moved into the current robot frame with the pose change (odometry); a static surface then
lies where it was seen (residual ≈ beam spacing + noise) and a person is displaced by its own
walk (≈ speed × lag). Each current hit point's residual is its distance to the nearest earlier
point among beams within ``window`` of it (after the rotation shift), in metres.

Per side (left: bearings 0..+90°, right: 0..-90°) the features are taken over the beams that
see the side's nearest obstacle (within ``band_m`` of the nearest reading): median, 80th
percentile and max residual, the share above ``moving_m``, for every lag, and the nearest
distance itself. A side with no valid reading gets zeros and the view limit.
"""

from __future__ import annotations

import numpy as np

from pipeline.features.danger import _row_percentile

SIDES = ("left", "right")


def hit_points(ranges: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(..., B, 2) robot-frame points of finite readings, NaN elsewhere."""
    r = np.where(np.isfinite(ranges) & (ranges > 0), ranges, np.nan)
    return np.stack([r * np.cos(angles), r * np.sin(angles)], axis=-1)


def to_current_frame(points: np.ndarray, pose_then: np.ndarray,
                     pose_now: np.ndarray) -> np.ndarray:
    """Points (N, B, 2) in the robot frame at ``pose_then`` (N, 3) into the frame at
    ``pose_now`` (N, 3)."""
    c0, s0 = np.cos(pose_then[:, 2]), np.sin(pose_then[:, 2])
    wx = pose_then[:, None, 0] + c0[:, None] * points[..., 0] - s0[:, None] * points[..., 1]
    wy = pose_then[:, None, 1] + s0[:, None] * points[..., 0] + c0[:, None] * points[..., 1]
    dx, dy = wx - pose_now[:, None, 0], wy - pose_now[:, None, 1]
    c1, s1 = np.cos(pose_now[:, 2]), np.sin(pose_now[:, 2])
    return np.stack([c1[:, None] * dx + s1[:, None] * dy, -s1[:, None] * dx + c1[:, None] * dy],
                    axis=-1)


def residuals(ranges_now: np.ndarray, ranges_then: np.ndarray, pose_now: np.ndarray,
              pose_then: np.ndarray, angles: np.ndarray, window: int = 6,
              max_gap: float = 0.3) -> np.ndarray:
    """:func:`residuals_numpy`, compiled."""
    from pipeline.features.scan_motion_kernel import residuals_kernel

    now = np.ascontiguousarray(hit_points(ranges_now, angles))
    then = np.ascontiguousarray(to_current_frame(hit_points(ranges_then, angles), pose_then,
                                                 pose_now))
    increment = float(angles[1] - angles[0])
    shift = np.rint((pose_now[:, 2] - pose_then[:, 2]) / increment).astype(np.int64)
    out = np.empty(ranges_now.shape)
    residuals_kernel(now, then, shift, int(window), float(max_gap), out)
    return out


def residuals_numpy(ranges_now: np.ndarray, ranges_then: np.ndarray, pose_now: np.ndarray,
                    pose_then: np.ndarray, angles: np.ndarray, window: int = 6,
                    max_gap: float = 0.3) -> np.ndarray:
    """(N, B) distance from each current hit point to the earlier surface (odometry-
    compensated); NaN where the current beam has no hit or no earlier point is near it."""
    now = hit_points(ranges_now, angles)
    then = to_current_frame(hit_points(ranges_then, angles), pose_then, pose_now)
    increment = float(angles[1] - angles[0])
    n, b = ranges_now.shape
    shift = np.rint((pose_now[:, 2] - pose_then[:, 2]) / increment).astype(np.int64)
    best = np.full((n, b), np.inf)
    cols = np.arange(b)
    rows = np.arange(n)[:, None]
    for s in range(-window, window + 1):
        k = cols[None, :] + shift[:, None] + s  # earlier beam pointing where this one does
        ok = (k >= 0) & (k < b - 1)
        a = then[rows, np.clip(k, 0, b - 2)]
        e = then[rows, np.clip(k + 1, 1, b - 1)] - a
        # distance to the earlier surface between neighbouring beams (same surface only):
        # point-to-point alone would read a wall seen at a grazing angle, whose points are
        # far apart, as moving
        ee = np.sum(e * e, axis=-1)
        u = np.clip(np.sum((now - a) * e, axis=-1) / np.maximum(ee, 1e-12), 0.0, 1.0)
        on_segment = np.hypot(*(now - a - u[..., None] * e).transpose(2, 0, 1))
        to_point = np.hypot(*(now - a).transpose(2, 0, 1))
        d = np.where(ee < max_gap ** 2, on_segment, to_point)
        best = np.fmin(best, np.where(ok, d, np.nan))
    return np.where(np.isfinite(best), best, np.nan)


def side_masks(angles: np.ndarray) -> dict[str, np.ndarray]:
    return {"left": (angles >= 0) & (angles <= np.pi / 2 + 1e-6),
            "right": (angles <= 0) & (angles >= -np.pi / 2 - 1e-6)}


def motion_features(now: np.ndarray, pose_now: np.ndarray,
                    earlier: dict[int, tuple[np.ndarray, np.ndarray]], angles: np.ndarray,
                    view_limit: float = 3.5, band_m: float = 0.3, moving_m: float = 0.05,
                    window: int = 6) -> dict[str, np.ndarray]:
    """Features per side of the scans ``now`` (M, B) at odometry poses ``pose_now`` (M, 3),
    against ``earlier[lag] = (ranges, poses)`` of the scans ``lag`` steps before."""
    valid = np.isfinite(now) & (now > 0)
    near = np.where(valid, now, np.inf)
    out: dict[str, np.ndarray] = {}
    per_lag = {lag: residuals(now, r, pose_now, p, angles, window)
               for lag, (r, p) in earlier.items()}
    for side, mask in side_masks(angles).items():
        d = np.where(mask[None, :], near, np.inf).min(axis=1)
        member = mask[None, :] & (near <= d[:, None] + band_m) & np.isfinite(d)[:, None]
        out[f"{side}_nearest"] = np.minimum(d, view_limit)
        for lag, res in per_lag.items():
            r = np.where(member, res, np.nan)
            n_valid = np.sum(np.isfinite(r), axis=1)
            out[f"{side}_med{lag}"] = _row_percentile(r, 50.0, 0.0)
            out[f"{side}_p80_{lag}"] = _row_percentile(r, 80.0, 0.0)
            out[f"{side}_max{lag}"] = np.where(n_valid > 0, np.nanmax(
                np.where(n_valid[:, None] > 0, r, 0.0), axis=1), 0.0)
            out[f"{side}_moving_share{lag}"] = np.sum(r > moving_m, axis=1) / np.maximum(n_valid, 1)
    return out


def side_feature_names(side: str, lags: tuple[int, ...]) -> list[str]:
    names = [f"{side}_nearest"]
    for lag in lags:
        names += [f"{side}_med{lag}", f"{side}_p80_{lag}", f"{side}_max{lag}",
                  f"{side}_moving_share{lag}"]
    return names


def nearest_is_mover(ranges: np.ndarray, colours: np.ndarray, angles: np.ndarray,
                     mover_colours: np.ndarray, band_m: float = 0.3) -> dict[str, np.ndarray]:
    """Ground truth per side: does a mover (known by its colour) make up what the side's
    features look at, the hits within ``band_m`` of the side's nearest reading?"""
    near = np.where(np.isfinite(ranges) & (ranges > 0), ranges, np.inf)
    mover = np.isin(colours, mover_colours)
    out = {}
    for side, mask in side_masks(angles).items():
        masked = np.where(mask[None, :], near, np.inf)
        d = masked.min(axis=1)
        member = (masked <= d[:, None] + band_m) & np.isfinite(d)[:, None]
        out[side] = np.any(member & mover, axis=1)
    return out
