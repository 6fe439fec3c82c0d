"""Seeding: one root seed, one ``np.random.Generator`` per component, spawned (append-only order)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Rngs", "make_rngs"]


@dataclass(frozen=True)
class Rngs:
    """Independent generators of the agent's components, plus the env's integer seed."""

    motivation: np.random.Generator
    goal: np.random.Generator
    subgoal: np.random.Generator
    state: np.random.Generator
    expert: np.random.Generator
    init: np.random.Generator
    env: int


def make_rngs(seed: int | np.random.SeedSequence) -> Rngs:
    """Spawn every stream from ``seed``; new streams go at the end so old ones never move."""
    root = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    children = root.spawn(7)
    gens = [np.random.default_rng(c) for c in children[:6]]
    return Rngs(*gens, env=int(children[6].generate_state(1)[0]))
