"""The wall between the agent and the ground truth: a wrapper that strips ``info`` (SPEC §3).

The agent steps a :class:`GroundTruthRecorder`; it sees ``info == {}``. The recorder keeps, for the
experiment driver only, the events of every step (to map discoveries to ground-truth goals) and the
ground-truth goals achieved since the last full reset (to score evaluation epochs). Its state (the
env's exact state with those records) can be set aside and restored, around an evaluation or through a
checkpoint.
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

    def set_phase(self, phase: int) -> None:
        """Switch the env to scenario phase ``phase``."""
        self.env.set_phase(phase)

    def get_state(self) -> tuple[Any, int, dict[int, tuple[str, ...]], set[str]]:
        """The env's exact state, the step count, the events and the goals achieved (copies)."""
        return self.env.get_state(), self.steps, dict(self.events_at), set(self.achieved)

    def set_state(self, state: tuple[Any, int, dict[int, tuple[str, ...]], set[str]]) -> None:
        """Return to a state of :meth:`get_state`: later steps and their events are forgotten."""
        env_state, self.steps, events_at, achieved = state
        self.env.set_state(env_state)
        self.events_at, self.achieved = dict(events_at), set(achieved)
