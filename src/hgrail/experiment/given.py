"""What the ``icdl2022`` preset hands the agent from the scenario: its goals and the env's exact model.

The authors' ICDL-2022 code preloads the six goals and scores candidate actions with the simulator's
hand-coded kinematics. Here the goal representations are what goal discovery would store: the change
between the frame of the reset scene and the frame in which just that goal holds, drawn by the env's
own camera. They are built once, before the run, by the driver; the agent still never sees ``info``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from ..agent.goal_discovery import GoalDiscoveryConfig, GoalRepresentation, detect
from ..config import ConfigError
from ..scenarios import Scenario
from ..scenarios.world import START, WorldState

__all__ = ["given_goals", "EnvForwardModel"]


def _state_where(event: tuple[str, ...]) -> WorldState:
    if event[0] in ("press", "touch"):
        return START._replace(lit=frozenset({event[1]}))
    if event[0] == "grab":
        return START._replace(held=event[1])
    return START._replace(placed=frozenset({(event[1], event[2])}))


def given_goals(env: gym.Env, scenario: Scenario, config: GoalDiscoveryConfig) -> list[GoalRepresentation]:
    """One goal representation per ground-truth goal, in scenario order."""
    renderer = env.unwrapped.scene.renderer
    if renderer is None:
        raise ConfigError(f"agent.goals=given: env {scenario.env!r} draws its frames with no top-view renderer "
                          "to draw the goals with; use agent.goals=discovered")
    draw = lambda state: renderer.frame(state, frozenset())  # noqa: E731
    before = draw(START)
    goals = []
    for goal in scenario.goals:
        rep = detect(before, draw(_state_where(goal.event)), config)
        if rep is None:
            raise ConfigError(f"agent.goals=given: goal {goal.name} ({' '.join(goal.event)}) changes too few pixels "
                              f"of the camera frame to be given; give its object a colour that stands out, "
                              f"lower agent.goal_discovery.pixel_threshold, or use agent.goals=discovered")
        goals.append(rep)
    return goals


class EnvForwardModel:
    """The env's exact forward model (``env.predict_perception``) behind the agent's world-model protocol."""

    def __init__(self, env: gym.Env) -> None:
        self.bind(env)

    def bind(self, env: gym.Env) -> None:
        """Predict with ``env`` (after a checkpoint is loaded, with the rebuilt env)."""
        self._predict = env.unwrapped.predict_perception

    def __getstate__(self) -> dict:
        return {}  # the env is checkpointed on its own; Run rebinds the model to the rebuilt env

    def predict(self, x: NDArray[np.float64], actions: NDArray[np.float64]) -> NDArray[np.float64]:
        """Next perceptions from the env's current state (``x`` is that state's perception)."""
        return self._predict(actions)

    def learn(self, x: NDArray[np.float64], a: NDArray[np.float64], x_next: NDArray[np.float64]) -> None:
        """Nothing to learn: the model is exact."""
