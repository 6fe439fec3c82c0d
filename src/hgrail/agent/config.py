"""The whole agent's configuration: one frozen dataclass composing every component's (SPEC §6).

It lives beside the components so that the agent package imports nothing from the experiment layer;
:mod:`hgrail.config` re-exports it with the systems built on it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, get_args

from .competence import CompetenceConfig
from .experts import ExpertConfig
from .goal_discovery import GoalDiscoveryConfig
from .goal_matching import GoalMatchingConfig
from .goal_selector import GoalSelectorConfig
from .motivation_selector import MotivationSelectorConfig
from .state_selector import StateSelectorConfig
from .subgoal_selector import SubGoalSelectorConfig

__all__ = ["AgentConfig", "ConfigError", "Goals", "WorldModelKind", "Skills"]

Goals = Literal["discovered", "given"]
WorldModelKind = Literal["auto", "learned", "exact"]
Skills = Literal["learned", "oracle"]


class ConfigError(ValueError):
    """A configuration value that cannot be used (raised here and by :mod:`hgrail.config`)."""


@dataclass(frozen=True)
class AgentConfig:
    """The whole agent; the switches select the system (SPEC §6)."""

    use_motivation_selector: bool = True
    """Choose discovery vs competence each epoch (off: every epoch is a competence epoch)."""
    use_state_selector: bool = True
    """Start discovery epochs from archived states (off: from the full reset)."""
    max_trial_steps: int = 70
    """Steps per trial."""
    max_trials_per_epoch: int = 8
    """Trials per epoch."""
    goals: Goals = "discovered"
    """discovered (from camera frames) or given (preloaded from the scenario, as the ICDL-2022 code does)."""
    world_model: WorldModelKind = "auto"
    """learned (online, from every transition), exact (the env's own forward model, where it has one), or
    auto: exact where the env's perception hides what its moves depend on (its ``hidden_state``: the
    heading on the ICDL-2022 plane, where the authors too planned with the simulator) and the env offers
    the model, learned everywhere else. A learned model cannot predict a move whose effect the perception
    does not determine (SPEC §5.7: "the environment's exact kinematic model where the env offers one")."""
    skills: Skills = "learned"
    """learned utility models, or oracle (scripted from the env's geometry: the diagnostic upper bound)."""
    goal_discovery: GoalDiscoveryConfig = field(default_factory=GoalDiscoveryConfig)
    goal_matching: GoalMatchingConfig = field(default_factory=GoalMatchingConfig)
    competence: CompetenceConfig = field(default_factory=CompetenceConfig)
    motivation_selector: MotivationSelectorConfig = field(default_factory=MotivationSelectorConfig)
    goal_selector: GoalSelectorConfig = field(default_factory=GoalSelectorConfig)
    subgoal_selector: SubGoalSelectorConfig = field(default_factory=SubGoalSelectorConfig)
    state_selector: StateSelectorConfig = field(default_factory=StateSelectorConfig)
    experts: ExpertConfig = field(default_factory=ExpertConfig)

    def __post_init__(self) -> None:
        if self.max_trial_steps < 1 or self.max_trials_per_epoch < 1:
            raise ConfigError("max_trial_steps and max_trials_per_epoch must be >= 1")
        if self.goals not in get_args(Goals) or self.world_model not in get_args(WorldModelKind) \
                or self.skills not in get_args(Skills):
            raise ConfigError("agent.goals must be discovered|given, agent.world_model auto|learned|exact and "
                              "agent.skills learned|oracle")
