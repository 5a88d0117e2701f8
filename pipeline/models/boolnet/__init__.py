"""Random Boolean networks as robot controllers, batched over robots, with online adaptation.

- :mod:`.network` — the batched network (state, wiring, truth tables) and its synchronous step;
- :mod:`.edits` — the edit operators of the six adaptation processes;
- :mod:`.adaptation` — the online (1+1) loop that tests, keeps or reverts edits.

Models never import the simulator: the loop talks to an environment with ``sense()`` and
``act(wheels)`` (see :class:`.adaptation.Environment`).
"""

from pipeline.models.boolnet.adaptation import AdaptationConfig, AdaptationResult, adapt
from pipeline.models.boolnet.edits import PROCESSES, apply_edits, knuth_poisson
from pipeline.models.boolnet.network import Networks, random_networks, step

__all__ = ["PROCESSES", "AdaptationConfig", "AdaptationResult", "Networks", "adapt",
           "apply_edits", "knuth_poisson", "random_networks", "step"]
