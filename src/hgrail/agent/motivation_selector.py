"""Motivation Selector (SPEC §5.4): once per epoch, ``discovery`` or ``competence``.

A 2-armed softmax bandit: V_C = max over known goals of the Goal Selector's q_g; V_D follows the number
of goals discovered in each discovery epoch, ``V_D <- V_D + beta_M (d - V_D)``, starting at 1 (our choice).
With no goal known, discovery is forced.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .softmax import sample_softmax

__all__ = ["MotivationSelectorConfig", "MotivationSelector", "DISCOVERY", "COMPETENCE"]

DISCOVERY, COMPETENCE = "discovery", "competence"


@dataclass(frozen=True)
class MotivationSelectorConfig:
    """Motivation Selector bandit."""

    tau: float = 0.05
    """Softmax temperature."""
    beta: float = 0.3
    """Learning rate of the discovery value."""
    initial_discovery_value: float = 1.0
    """V_D before the first discovery epoch."""
    renew_on_scene_change: bool = True
    """SPEC §5.9 (off in hgrail-authors): when the camera frame after a full reset differs from the
    previous full reset's (an object appeared or vanished), V_D goes back up to its initial value: a
    changed world is worth exploring again."""

    def __post_init__(self) -> None:
        if self.tau <= 0 or not 0 < self.beta <= 1:
            raise ValueError("motivation_selector: tau > 0 and beta in (0, 1]")


@dataclass
class MotivationSelector:
    """Value of discovery; the value of competence is read from the Goal Selector."""

    config: MotivationSelectorConfig = field(default_factory=MotivationSelectorConfig)
    discovery_value: float = 1.0

    def __post_init__(self) -> None:
        self.discovery_value = self.config.initial_discovery_value

    def select(self, goal_values: list[float], rng: np.random.Generator) -> str:
        """``discovery`` or ``competence``; discovery when no goal is known."""
        if not goal_values:
            return DISCOVERY
        values = [self.discovery_value, max(goal_values)]
        return (DISCOVERY, COMPETENCE)[sample_softmax(values, self.config.tau, rng)]

    def renew(self) -> None:
        """The world at rest looks different: value discovery as at the start."""
        self.discovery_value = max(self.discovery_value, self.config.initial_discovery_value)

    def update(self, discovered: int) -> None:
        """After a discovery epoch that created ``discovered`` goals."""
        self.discovery_value += self.config.beta * (discovered - self.discovery_value)
