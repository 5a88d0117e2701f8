"""Learn robot behaviours from recorded sensor logs."""

import os

# OpenMP worker threads (numba's, and scikit-learn's histogram gradient boosting) busy-wait for
# the next parallel region by default. On a shared 2-core machine that burns whole time slices:
# the early warning's boosted trees took 235 s of CPU under load against 12 s on one thread.
# Set before any OpenMP runtime loads, so at the package's first import; a value already in
# the environment wins. (pipeline.sim.kernels says why numba needs it too.)
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
