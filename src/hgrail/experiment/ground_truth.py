"""The wall between the agent and the ground truth: a wrapper that strips ``info`` (SPEC §3).

The agent steps a :class:`GroundTruthRecorder`; it sees ``info == {}``. The recorder keeps, for the
experiment driver only, the events of every step (to map discoveries to ground-truth goals) and the
ground-truth goals achieved since the last full reset (to score evaluation epochs).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

__all__ = ["GroundTruthRecorder"]


class GroundTruthRecorder(gym.Wrapper):
    """Strips ``info`` from what the agent sees and records the ground truth beside it."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.steps = 0
        self.events_at: dict[int, tuple[str, ...]] = {}  #: env step (1-based) -> goals that became true
        self.achieved: set[str] = set()  #: ground-truth goals that held since the last full reset

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        if not (options or {}).get("partial", False):
            self.achieved = set()
        self.achieved |= {g for g, v in info["flags"].items() if v}
        return obs, {}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        if info["events"]:
            self.events_at[self.steps] = info["events"]
            self.achieved |= set(info["events"])
        return obs, reward, terminated, truncated, {}
