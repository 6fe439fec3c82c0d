"""H-GRAIL: hierarchical goal-discovering robot architecture for intrinsically motivated learning.

Importing the package registers the environments ``hgrail/Tabletop-v0``, ``hgrail/UR5eTabletop-v0`` (MuJoCo)
and ``hgrail/Reach2D-v0``.
"""

import os
import sys

# The agent's matrices are tiny (the world model solves a ~100 x 100 system): a threaded BLAS only
# spins, and with one run per core it oversubscribes the machine (measured: a 116 x 116 solve 0.5 ms on
# one thread, 39 ms with two runs of two threads each on 2 cores). Set before numpy loads; spawned
# workers inherit it. An explicit setting in the environment wins.
_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
_explicit = any(v in os.environ for v in _THREAD_VARS)
for _var in _THREAD_VARS:
    os.environ.setdefault(_var, "1")
if "numpy" in sys.modules and not _explicit:
    # numpy came first, so its BLAS already started its threads: limit them now (measured: one run with
    # numpy imported first took 127 CPU s in 69 s, the second core spinning; 67 CPU s with one thread).
    from threadpoolctl import threadpool_limits

    threadpool_limits(1, user_api="blas")

from . import envs as envs  # noqa: E402  (registers the Gymnasium ids)

__version__ = "0.1.0"
__all__ = ["__version__", "envs"]
