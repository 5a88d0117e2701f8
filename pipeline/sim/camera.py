"""A first-person camera for the simulator: one ray per image column (pure numpy).

Why: the robot-monitoring view shows what the robot sees, with the laser's danger bands under
it. A column ray-cast (as old first-person games drew walls) is enough for a flat world of
walls, boxes and cylinders: each column's ray gives the distance and the colour id of the first
surface, the wall's drawn height is inversely proportional to the distance along the view axis
(no fish-eye), and farther surfaces are dimmed, so depth reads at a glance. The default field
of view, 54 degrees, is the monitoring study's camera.

Column 0 is the LEFT edge of the image (the most anticlockwise ray), as a camera image is seen.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.sim.geometry import NO_HIT, Scene, cast_rays_numpy, unit_directions

#: RGB of each scenario colour id (pipeline.sim.geometry.COLOURS order).
PALETTE = np.array([
    (128, 128, 128), (235, 235, 230), (30, 30, 30), (210, 40, 40), (40, 170, 60),
    (50, 90, 210), (230, 200, 40), (140, 90, 50), (240, 140, 30), (140, 60, 170),
], dtype=np.uint8)
SKY = np.array((200, 215, 235), dtype=np.uint8)
FLOOR = np.array((95, 90, 85), dtype=np.uint8)


@dataclass(frozen=True)
class ColumnCamera:
    """``width`` x ``height`` pixels over ``fov_deg`` horizontally; walls ``wall_height`` m
    tall seen from ``eye_height`` m; nothing is seen beyond ``max_range``."""

    width: int = 96
    height: int = 64
    fov_deg: float = 54.0
    max_range: float = 10.0
    wall_height: float = 1.0
    eye_height: float = 0.5
    dim_range: float = 8.0  # metres at which colours fade to half

    def __post_init__(self) -> None:
        if self.width < 1 or self.height < 2 or not 0 < self.fov_deg < 180:
            raise ValueError(f"need width >= 1, height >= 2, 0 < fov_deg < 180; got "
                             f"{self.width}, {self.height}, {self.fov_deg}")

    def column_angles(self) -> np.ndarray:
        """(W,) robot-frame bearing of each column's ray, left edge first (anticlockwise +)."""
        half = np.radians(self.fov_deg) / 2
        # pixel centres on a flat image plane, so columns are evenly spaced on the image
        u = (np.arange(self.width) + 0.5) / self.width * 2 - 1
        return np.arctan(-u * np.tan(half))

    def cast(self, scene: Scene, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per column: distance (W,) (inf = nothing within max_range) and colour id (W,)
        (NO_HIT = -1), from a robot at ``pose`` (x, y, theta). Moving obstacles: pass
        :meth:`scene_with` of the instant."""
        angles = self.column_angles() + float(pose[2])
        return cast_rays_numpy(np.asarray(pose[:2], dtype=np.float64), unit_directions(angles),
                               scene, self.max_range)

    def cast_many(self, scene: Scene, poses: np.ndarray, movers: np.ndarray | None = None,
                  mover_colours: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`cast` for many poses (F, 3) at once: (F, W) distances and colour ids;
        ``movers`` (F, K, 3) circles x, y, r where they are in each frame (colour ids (K,))."""
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        angles = self.column_angles()[None, :] + poses[:, 2:3]
        directions = unit_directions(angles)
        distances, ids = cast_rays_numpy(poses[:, None, :2], directions, scene, self.max_range)
        if movers is None or np.asarray(movers).shape[1] == 0:
            return distances, ids
        c = np.asarray(movers, dtype=np.float64)  # (F, K, 3)
        f = poses[:, None, None, :2] - c[:, None, :, :2]  # (F, 1, K, 2)
        b = (f * directions[:, :, None, :]).sum(axis=-1)  # (F, W, K)
        q = (f * f).sum(axis=-1) - c[:, None, :, 2] ** 2
        disc = b * b - q
        with np.errstate(invalid="ignore"):
            t = -b - np.sqrt(disc)
        t = np.where(q <= 0.0, 0.0, np.where((disc >= 0.0) & (t >= 0.0), t, np.inf))
        t = np.where(t <= self.max_range, t, np.inf)
        nearest = np.argmin(t, axis=-1)
        t_min = np.take_along_axis(t, nearest[..., None], axis=-1)[..., 0]
        closer = t_min < distances  # ties keep the static scene, as the kernels do
        colours = np.asarray(mover_colours, dtype=np.int64)[nearest]
        return np.where(closer, t_min, distances), np.where(closer, colours, ids)

    @staticmethod
    def colours(ids: np.ndarray) -> np.ndarray:
        """RGB (W, 3) of colour ids (no hit: grey, never drawn)."""
        ids = np.asarray(ids)
        return PALETTE[np.where(ids == NO_HIT, 0, ids) % len(PALETTE)]

    @staticmethod
    def scene_with(scene: Scene, movers: np.ndarray, colours: np.ndarray) -> Scene:
        """The static scene plus circles (K, 3) (the movers at one instant)."""
        extra = Scene.build(circles=np.asarray(movers).reshape(-1, 3), circle_colours=colours)
        return scene.merged(extra)

    def render(self, distances: np.ndarray, colours_rgb: np.ndarray) -> np.ndarray:
        """(..., H, W, 3) uint8 images of columns at ``distances`` (..., W) with RGB
        ``colours_rgb`` (..., W, 3): wall strips centred on the horizon, sky above, floor
        below. Leading dimensions are frames, rendered at once."""
        h, w = self.height, self.width
        d = np.asarray(distances, dtype=np.float64)
        if d.shape[-1] != w:
            raise ValueError(f"distances have {d.shape[-1]} columns, the camera {w}")
        # distance along the view axis: equal-height walls stay straight across the image
        axial = d * np.cos(self.column_angles())
        focal = (w / 2) / np.tan(np.radians(self.fov_deg) / 2)
        with np.errstate(divide="ignore"):
            top = h / 2 - focal * (self.wall_height - self.eye_height) / axial
            bottom = h / 2 + focal * self.eye_height / axial
        rows = np.arange(h)[:, None] + 0.5
        wall = (np.isfinite(d)[..., None, :] & (rows >= top[..., None, :])
                & (rows <= bottom[..., None, :]))
        background = np.where((rows < h / 2)[..., None], SKY, FLOOR)  # (H, 1, 3)
        fade = 1.0 / (1.0 + np.where(np.isfinite(d), d, 0.0) / self.dim_range)
        shaded = (np.asarray(colours_rgb, dtype=np.float64) * fade[..., None]).astype(np.uint8)
        return np.where(wall[..., None], shaded[..., None, :, :], background).astype(np.uint8)

    def image(self, scene: Scene, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(image (H, W, 3), distance (W,), colour id (W,)) of the scene from ``pose``."""
        distances, ids = self.cast(scene, pose)
        return self.render(distances, self.colours(ids)), distances, ids
