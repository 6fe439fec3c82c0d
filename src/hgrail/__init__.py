"""H-GRAIL: hierarchical goal-discovering robot architecture for intrinsically motivated learning.

Importing the package registers the environments ``hgrail/Tabletop-v0``, ``hgrail/UR5eTabletop-v0`` (MuJoCo)
and ``hgrail/Reach2D-v0``.
"""

import os

# The agent's matrices are tiny (the world model solves a ~100 x 100 system): a threaded BLAS only
# spins, and with one run per core it oversubscribes the machine (measured: a 116 x 116 solve 0.5 ms on
# one thread, 39 ms with two runs of two threads each on 2 cores). Set before numpy loads; spawned
# workers inherit it. An explicit setting in the environment wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from . import envs as envs  # noqa: E402  (registers the Gymnasium ids)

__version__ = "0.1.0"
__all__ = ["__version__", "envs"]
