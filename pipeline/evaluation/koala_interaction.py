"""The sensorimotor interaction, run: a BM_prox behaviour drives the Koala through an
environment-type scenario while BM_light's Lum is observed. The map is any object with
``posterior(readings)`` and ``action_distribution(behaviour, posterior)`` (BMProx), so the
simulator side never imports a model.
"""

from __future__ import annotations

import math

import numpy as np

from pipeline.sim.koala import KoalaWorld
from pipeline.sim.koala_runs import Drive
from pipeline.sim.koala_scenario import load_koala_scenario


def follow_and_observe(bm, env: str, rng: np.random.Generator, steps: int, lum_every: int,
                       start_spread_m: float, drive: Drive, sectors: np.ndarray, hold: int,
                       trace: dict | None = None, behaviour: str = "wall_left") -> np.ndarray:
    """Lum observed every ``lum_every`` steps while BM_prox's ``behaviour`` drives in scenario
    ``env_<env>`` from its start pose jittered along the board; ``trace`` (a dict) collects
    every step's pose, MAP (Dir, Prox), Lum, Rot and the drawn action's probability.

    ``wall_right`` starts heading the other way along the board (the start faces +x with the
    board on the left): the same side of the board, the board on the robot's right."""
    from pipeline.models.bayesmap.interaction import lum_of

    world = KoalaWorld(load_koala_scenario(f"env_{env}"), rng)
    x, y, th = world.pose
    th += math.pi if behaviour == "wall_right" else 0.0
    world.pose = np.array([x + rng.uniform(-start_spread_m, start_spread_m),
                           y + rng.normal(0.0, 0.02), th + rng.normal(0.0, math.radians(8.0))])
    lums, action, prob, post = [], 1, 1.0 / 3.0, None
    for k in range(steps):
        if k % hold == 0:
            post = bm.posterior(world.proximity())
            p = bm.action_distribution(behaviour, post)
            action = int(rng.choice(3, p=p))
            prob = float(p[action])
        lum = np.nan
        if k % lum_every == 0:
            lum = int(lum_of(world.light(), sectors))
            lums.append(lum)
        if trace is not None:
            best = int(np.argmax(post))
            for key, value in (("pose", world.pose.copy()), ("Dir", best // 3 - 5),
                               ("Prox", best % 3), ("Lum", lum), ("action_probability", prob),
                               ("Rot", action - 1)):
                trace.setdefault(key, []).append(value)
        world.step(drive.v, (action - 1) * drive.omega, drive.dt)
    return np.asarray(lums, dtype=np.int64)
