"""Goal Selector (SPEC §5.5): a softmax bandit over known goals, valued by competence improvement.

``q_g <- q_g + beta (ir_g - q_g)``; ``P(g) = softmax(q_g / tau)``. Ablation ``mode = "random"`` picks
uniformly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np

from .softmax import sample_softmax

__all__ = ["GoalSelectorConfig", "GoalSelector", "GoalMode"]

GoalMode = Literal["softmax", "random"]


@dataclass(frozen=True)
class GoalSelectorConfig:
    """Goal Selector bandit."""

    beta: float = 0.3
    """Learning rate of the goal values."""
    tau: float = 0.02
    """Softmax temperature."""
    mode: GoalMode = "softmax"
    """softmax (H-GRAIL) or random (ablation)."""
    initial_value: float = 0.0
    """q of a newly discovered goal."""
    uncounted_no_gain: bool = False
    """SPEC §5.9 candidate: an epoch of top goal g in which no attempt of g counted (SPEC §5.3) moves q_g
    toward 0, not toward ir_g: the buffer did not change, so its ir_g is stale."""

    def __post_init__(self) -> None:
        if not 0 < self.beta <= 1 or self.tau <= 0 or self.mode not in get_args(GoalMode):
            raise ValueError("goal_selector: beta in (0, 1], tau > 0, mode softmax|random")


@dataclass
class GoalSelector:
    """Values q_g of the known goals."""

    config: GoalSelectorConfig = field(default_factory=GoalSelectorConfig)
    values: list[float] = field(default_factory=list)

    def add_goal(self) -> None:
        """A new arm, valued ``initial_value``."""
        self.values.append(self.config.initial_value)

    def select(self, rng: np.random.Generator) -> int:
        """The epoch's top goal."""
        if self.config.mode == "random":
            return int(rng.integers(len(self.values)))
        return sample_softmax(self.values, self.config.tau, rng)

    def update(self, goal: int, improvement: float, counted: bool = True) -> None:
        """Move q_g toward the goal's current competence improvement (toward 0 with ``uncounted_no_gain``
        when ``counted`` is False: the epoch added no outcome of g)."""
        if self.config.uncounted_no_gain and not counted:
            improvement = 0.0
        self.values[goal] += self.config.beta * (improvement - self.values[goal])
