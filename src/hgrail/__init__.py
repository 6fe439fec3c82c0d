"""H-GRAIL: hierarchical goal-discovering robot architecture for intrinsically motivated learning.

Importing the package registers the environments ``hgrail/Tabletop-v0`` and ``hgrail/Reach2D-v0``.
"""

from . import envs as envs  # registers the Gymnasium ids

__version__ = "0.1.0"
__all__ = ["__version__", "envs"]
