"""Scripted skills for the diagnostic ``hgrail-oracle-skills`` system: an upper bound, never a baseline.

Its utility models are written from the env's geometry instead of learned from traces: U_g rises as the
end effector nears the point where ground-truth goal g's event fires (1 - distance / 2 on the tabletop,
1 - normalised distance on the plane, so the expert is always in control). With the env's exact world
model this shows what the selectors achieve when every skill is reliable, which separates "the
selectors cannot sequence" from "the skills are unreliable". It reads ground truth by design (the goal
map of the driver and the scenario's geometry), so it is for diagnosis only.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..config import ConfigError
from ..envs.reach2d_v0 import Reach2DEnv
from ..envs.tabletop_v0 import TabletopEnv
from ..scenarios import Scenario

__all__ = ["OracleUtility", "OracleSkills"]

Array = NDArray[np.float64]

# Heights at which each event fires safely (SPEC §4.1: press z <= 0.02, grasp <= 0.03, release <= 0.10).
_TARGET_Z = {"press": 0.01, "grab": 0.015, "place": 0.06}


class OracleUtility:
    """A scripted U_g with the learned utility model's interface; learning calls do nothing."""

    trained = True

    def __init__(self, skills: OracleSkills, goal: int) -> None:
        self.skills, self.goal = skills, goal
        self.n_traces = 0

    @property
    def trusted(self) -> bool:
        """In control once the driver has mapped the goal to a ground-truth goal."""
        return self.goal in self.skills.goal_map

    def __call__(self, x: Array) -> Array:
        return self.skills.utility(self.skills.goal_map[self.goal], x)

    def add_trace(self, states: Array, labels: Array) -> None:
        self.n_traces += 1

    def add(self, states: Array, labels: Array) -> None:
        pass

    def add_negative(self, x: Array) -> None:
        pass

    def train(self, rng: np.random.Generator) -> float:
        return 0.0


class OracleSkills:
    """Builds an :class:`OracleUtility` per agent goal from the env's geometry and the driver's goal map."""

    def __init__(self, env: TabletopEnv | Reach2DEnv, scenario: Scenario, goal_map: dict[int, str]) -> None:
        self.goal_map = goal_map
        events = {g.name: g.event for g in scenario.goals}
        self._plane = isinstance(env, Reach2DEnv)
        if isinstance(env, TabletopEnv):
            names = [o.name for o in scenario.objects]
            self._targets: dict[str, tuple[int, Array, Array]] = {}
            for goal, event in events.items():
                obj = event[-1]  # the button pressed, the cylinder grabbed, the box placed into
                home = np.array([*scenario.object(obj).position, 0.0])
                self._targets[goal] = (names.index(obj), home, home + [0.0, 0.0, _TARGET_Z[event[0]]])
            self._extent = 1.0 / env.contract.inv_extent
        elif self._plane:
            self._balls = {goal: [name for name, _ in env._balls].index(event[1]) for goal, event in events.items()}
        else:
            raise ConfigError(f"agent.skills=oracle: no scripted skills for env {scenario.env!r}; "
                              "use the tabletop or reach2d env")

    def make(self, goal: int) -> OracleUtility:
        """The scripted utility of agent goal ``goal``."""
        return OracleUtility(self, goal)

    def utility(self, ground_truth: str, x: Array) -> Array:
        """U of each row of ``x`` (perceptions) for ground-truth goal ``ground_truth``."""
        if self._plane:
            return 1.0 - x[:, self._balls[ground_truth]]
        slot, home, target = self._targets[ground_truth]
        ee = home - x[:, 3 * slot:3 * slot + 3] * self._extent  # the perception holds object minus end effector
        return 1.0 - np.sqrt(((ee - target) ** 2).sum(axis=1)) / 2.0
