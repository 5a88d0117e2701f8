"""What adapted networks do on a fresh test: why most champions score low.

Per robot, over one test from fresh start poses: the share of steps with both wheels on, one
wheel on, both off, any sensor bit on, and in contact with an obstacle, and the test's
fitness. A champion is then

* ``avoids``: fitness ≥ 0.7 (drives straight, turns away in time);
* ``stuck``: in contact for over half the test (typically both wheels on, pressed against a
  wall, the outputs blind to the sensor bits);
* ``not_driving``: both wheels on for under 30 % of the steps (stopped or turning in place);
* ``other``: the rest (drives, but bumps and loses time).
"""

from __future__ import annotations

import numpy as np

from pipeline.models.boolnet import step
from pipeline.models.boolnet.adaptation import step_fitness
from pipeline.sim.proximity_coupling import ProximityEnvironment

KINDS = ("avoids", "stuck", "not_driving", "other")


def behaviour(env: ProximityEnvironment, net, n_steps: int = 1200) -> dict[str, np.ndarray]:
    """Shares (R,) of the test's steps per behaviour, the fitness (R,) and the kind (R,)."""
    r = net.n_robots
    counts = {k: np.zeros(r) for k in ("both_on", "one_on", "stopped", "sensing", "contact")}
    fitness = np.zeros(r)
    for _ in range(n_steps):
        bits, pmax = env.sense()
        wheels = step(net, bits)
        on = wheels.sum(axis=1)
        counts["both_on"] += on == 2
        counts["one_on"] += on == 1
        counts["stopped"] += on == 0
        counts["sensing"] += bits.any(axis=1)
        fitness += step_fitness(pmax, wheels)
        env.act(wheels)
        counts["contact"] += env.sim.contact
    out = {k: v / n_steps for k, v in counts.items()}
    out["fitness"] = fitness / n_steps
    kind = np.where(out["fitness"] >= 0.7, 0,
                    np.where(out["contact"] > 0.5, 1, np.where(out["both_on"] < 0.3, 2, 3)))
    out["kind"] = np.array(KINDS)[kind]
    return out


def kind_shares(kinds: list[str]) -> dict[str, float]:
    """Share of the champions of each kind."""
    n = max(1, len(kinds))
    return {k: sum(x == k for x in kinds) / n for k in KINDS}
