"""State Selector (SPEC §5.8, H-GRAIL only): Go-Explore's "first return, then explore".

The archive holds the goal-flag states reached so far (plus the all-false start). A discovery epoch
starts from a state drawn with ``P(s) ∝ w_s = (n_disc(s) + 1) / sqrt(1 + n_chosen(s))`` (our choice:
discoveries made from s, with Go-Explore's count bonus 1/sqrt(1 + N), Ecoffet et al. 2021). The agent
returns to s with its learned skills, then explores by novelty.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["StateSelector", "state_weights"]


def state_weights(n_disc: list[int], n_chosen: list[int]) -> np.ndarray:
    """Unnormalised weights ``(n_disc + 1) / sqrt(1 + n_chosen)``.

    Examples
    --------
    >>> state_weights([0, 3], [0, 3]).tolist()
    [1.0, 2.0]
    """
    return (np.asarray(n_disc, float) + 1.0) / np.sqrt(1.0 + np.asarray(n_chosen, float))


@dataclass
class StateSelector:
    """Archive of reached goal-flag states (bitmasks) with their statistics."""

    states: list[int] = field(default_factory=lambda: [0])
    n_disc: list[int] = field(default_factory=lambda: [0])
    n_chosen: list[int] = field(default_factory=lambda: [0])

    def add(self, state: int) -> None:
        """Archive a reached state (once)."""
        if state not in self.states:
            self.states.append(state)
            self.n_disc.append(0)
            self.n_chosen.append(0)

    def select(self, rng: np.random.Generator) -> int:
        """A start state for a discovery epoch."""
        w = state_weights(self.n_disc, self.n_chosen)
        i = int(min(np.searchsorted(np.cumsum(w), rng.random() * w.sum(), side="right"), len(w) - 1))
        self.n_chosen[i] += 1
        return self.states[i]

    def update(self, state: int, discovered: int) -> None:
        """Credit ``state`` with the goals discovered after starting from it."""
        self.n_disc[self.states.index(state)] += discovered
