"""A short demonstration run of an environment with a random policy (the foundation's main job).

The random policy follows the time scales of SPEC §2 (trials of at most 70 steps separated by partial
resets, epochs of at most 8 trials starting with a full reset), so what it prints reads like what the
agent will face: which ground-truth events happened, and when.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .envs import make_env
from .scenarios import Scenario

__all__ = ["DemoEvent", "run_demo"]


@dataclass(frozen=True)
class DemoEvent:
    """One ground-truth event seen during the demo."""

    epoch: int
    trial: int
    step: int
    goal: str
    description: str


def run_demo(scenario: Scenario, *, epochs: int, seed: int, trial_steps: int = 70,
             trials_per_epoch: int = 8) -> tuple[list[DemoEvent], list[tuple[str, NDArray[np.uint8]]]]:
    """Run a random policy; return the events and the frames worth saving (start and each event)."""
    env = make_env(scenario)
    rng = np.random.default_rng(seed)
    env.action_space.seed(seed)
    describe = {g.name: g.description for g in scenario.goals}
    obs, _ = env.reset(seed=seed)
    frames = [("start", obs["image"])]
    events: list[DemoEvent] = []
    for epoch in range(epochs):
        if epoch:
            obs, _ = env.reset()
        for trial in range(trials_per_epoch):
            if trial:
                obs, _ = env.reset(options={"partial": True})
            # Correlated random moves (a random direction held for a few steps) reach farther than
            # white noise, so the demo shows a few events.
            action = rng.uniform(-1, 1, env.action_space.shape)
            for step in range(trial_steps):
                if rng.random() < 0.2:
                    action = rng.uniform(-1, 1, env.action_space.shape)
                obs, _, _, _, info = env.step(action.astype(np.float32))
                for goal in info["events"]:
                    events.append(DemoEvent(epoch, trial, step, goal, describe[goal]))
                    frames.append((f"epoch{epoch:03d}_trial{trial}_step{step:02d}_{goal}", obs["image"]))
    env.close()
    return events, frames


def save_frames(frames: list[tuple[str, NDArray[np.uint8]]], out: Path, scale: int = 4) -> list[Path]:
    """Save frames as PNG files, enlarged ``scale`` times (nearest neighbour) for people to look at."""
    from PIL import Image

    paths = []
    for name, frame in frames:
        path = out / f"{name}.png"
        Image.fromarray(frame.repeat(scale, 0).repeat(scale, 1)).save(path)
        paths.append(path)
    return paths
