"""The sensorimotor interaction, run: a BM_prox behaviour drives the Koala through an
environment-type scenario while BM_light's Lum is observed. The map (BMProx, or any object
with its ``location_posterior``, ``current_prox``, ``action_distribution``, ``predict_location``
and ``decision``) drives through its closed-loop controller (bayesmap.controller): the
decision the map carries, as stage bayes_maps judges it.
"""

from __future__ import annotations

import math

import numpy as np

from pipeline.sim.koala import KoalaWorld
from pipeline.sim.koala_runs import Drive
from pipeline.sim.koala_scenario import load_koala_scenario


def follow_and_observe(bm, env: str, rng: np.random.Generator, steps: int, lum_every: int,
                       start_spread_m: float, drive: Drive, sectors: np.ndarray, hold: int,
                       trace: dict | None = None, behaviour: str = "wall_left",
                       levels: list | None = None,
                       positions: list | None = None,
                       steadiness: list | None = None, placed: bool = False) -> np.ndarray:
    """Lum observed every ``lum_every`` steps while BM_prox's ``behaviour`` drives in scenario
    ``env_<env>`` from its start pose jittered along the board; ``trace`` (a dict) collects
    every step's pose, MAP (Dir, Prox), Lum, Rot and the taken action's probability, and the
    proximity readings (16,), location belief (36,) and action distribution (3,) it acted on.

    ``levels`` (a list) collects the brightest light reading of each observation (how dark it
    is: the Lum of a reading that is only noise says nothing); ``positions`` (a list) the robot's
    (x, y) at each observation (where along the board a recognition goes wrong);
    ``steadiness`` (a list) every step's (heading relative to the board's direction, the
    nearest wall in the goal band on the follower's side, turning: Rot ≠ 0, the distance to
    the nearest wall; true poses) — how steady the follower is.

    ``wall_right`` starts heading the other way along the board (the start faces +x with the
    board on the left): the same side of the board, the board on the robot's right.

    ``placed``: the robot is placed by hand beside the board, and the map knows it: the
    location starts from the placement's prior and the follower follows from the first step
    (``Controller.place``); otherwise it starts as the map's settings say (seeking a wall as
    from an unknown start when they have the seeking phase)."""
    from pipeline.evaluation.koala_behaviours import WALL_BAND
    from pipeline.models.bayesmap.controller import Controller, placement_prior
    from pipeline.models.bayesmap.interaction import lum_of

    world = KoalaWorld(load_koala_scenario(f"env_{env}"), rng)
    x, y, th = world.pose
    th += math.pi if behaviour == "wall_right" else 0.0
    along, side = th, (1.0 if behaviour == "wall_left" else -1.0)  # the board's direction
    world.pose = np.array([x + rng.uniform(-start_spread_m, start_spread_m),
                           y + rng.normal(0.0, 0.02), th + rng.normal(0.0, math.radians(8.0))])
    lums, controller = [], Controller(bm, behaviour, rng)
    if placed:
        controller.place(placement_prior(behaviour, controller.settings.filter_mix))
    for k in range(steps):
        if k % hold == 0:
            ir = world.proximity()
            controller.decide(ir)
        action, post = controller.action, controller.posterior
        lum = np.nan
        if k % lum_every == 0:
            light = world.light()
            lum = int(lum_of(light, sectors))
            lums.append(lum)
            if levels is not None:
                levels.append(float(light.max()))
            if positions is not None:
                positions.append(world.pose[:2].copy())
        if steadiness is not None:
            d, b = world.nearest_obstacle()
            rel = math.remainder(world.pose[2] - along, 2.0 * math.pi)
            steadiness.append((rel, WALL_BAND[0] <= d <= WALL_BAND[1]
                               and math.radians(30.0) <= side * b <= math.radians(150.0),
                               action != 1, d))
        if trace is not None:
            best = int(np.argmax(post))
            for key, value in (("pose", world.pose.copy()), ("Dir", best // 3 - 5),
                               ("Prox", best % 3), ("Lum", lum),
                               ("action_probability", controller.probability),
                               ("Rot", action - 1), ("ir", ir), ("belief", post),
                               ("action_distribution", controller.answer)):
                trace.setdefault(key, []).append(value)
        world.step(drive.v, (action - 1) * drive.omega, drive.dt)
    return np.asarray(lums, dtype=np.int64)


def light_sources(env: str, n_poses: int = 21, along_m: float = 1.0) -> dict:
    """What the light sensors see in ``env_<env>``, noise-free, at ``n_poses`` poses along the
    followed board from the start (±``along_m``): for the brightest sensor, the share of its
    light from the lamp seen directly, from mirror images and from diffuse walls (means over
    the poses), the fraction of poses where the mirror image outshines the direct light on the
    brightest sensor, the fraction of poses no light reaches, and how often each Lum value is
    the brightest direction (lit poses)."""
    from pipeline.models.bayesmap.interaction import N_LUM, lum_sectors
    from pipeline.sim.koala import SENSOR_ANGLES_DEG
    from pipeline.sim.koala_light import diffuse_light, direct_light, mirror_light, wall_patches

    sc = load_koala_scenario(f"env_{env}")
    world = KoalaWorld(sc, np.random.default_rng(0))
    patches = wall_patches(sc)
    sectors = lum_sectors(np.asarray(SENSOR_ANGLES_DEG))
    x, y, th = sc.start
    parts, lum, dark = [], np.zeros(N_LUM, dtype=np.int64), 0
    for dx in np.linspace(-along_m, along_m, n_poses):
        pos, ang = world.sensor_frames(np.array([x + dx, y, th]))
        dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        e = np.stack([direct_light(pos, dirs, sc), mirror_light(pos, dirs, sc),
                      diffuse_light(pos, dirs, sc, patches)])          # (3, 16)
        best = int(np.argmax(e.sum(axis=0)))
        if e[:, best].sum() <= 0.0:  # no light reaches any sensor: Lum would be noise
            dark += 1
            continue
        parts.append(e[:, best] / e[:, best].sum())
        lum[sectors[best]] += 1
    share = np.mean(parts, axis=0) if parts else np.zeros(3)
    return {"direct": float(share[0]), "mirror": float(share[1]), "diffuse": float(share[2]),
            "mirror_wins": float(np.mean([p[1] > p[0] for p in parts])) if parts else 0.0,
            "dark_fraction": dark / n_poses, "lum_counts": lum.tolist()}
