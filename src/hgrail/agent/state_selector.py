"""State Selector (SPEC §5.8, H-GRAIL only): Go-Explore's "first return, then explore".

The archive holds the goal-flag states reached so far (plus the all-false start). A discovery epoch
starts from a state drawn with ``P(s) ∝ w_s = (n_disc(s) + 1) / sqrt(1 + n_chosen(s))`` (our choice:
discoveries made from s, with Go-Explore's count bonus 1/sqrt(1 + N), Ecoffet et al. 2021). The agent
returns to s with its learned skills, then explores by novelty.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .softmax import draw

__all__ = ["StateSelectorConfig", "StateSelector", "state_weights"]


@dataclass(frozen=True)
class StateSelectorConfig:
    """State Selector weights."""

    depth_weight: float = 1.0
    """SPEC §5.9: weights grow as ``(1 + goals true in s) ** depth_weight``, so discovery starts from the
    deepest states reached, where the goals that need many others are found (0: SPEC §5.8)."""
    skip_failed_returns: bool = False
    """SPEC §5.9 candidate (measured, not adopted): on the way back to the chosen state, a goal whose
    trial changed nothing is given up for the rest of the epoch and the return goes on with the next one
    (off: SPEC §5.8, the lowest missing goal is pursued until the epoch ends, which after a change can
    spend every trial on a goal that has become impossible)."""

    failed_return_decay: float = 1.0
    """SPEC §5.9 candidate: a state's weight is multiplied by this for every discovery epoch that chose it
    and ended before the return got there (none left to explore), since the state was last reached; 1:
    off. After a change, the states holding a goal the world no longer allows stop drawing the epochs."""

    def __post_init__(self) -> None:
        if self.depth_weight < 0:
            raise ValueError(f"state_selector.depth_weight must be >= 0, got {self.depth_weight}")
        if not 0 < self.failed_return_decay <= 1:
            raise ValueError(f"state_selector.failed_return_decay must be in (0, 1], got {self.failed_return_decay}")


def state_weights(n_disc: list[int], n_chosen: list[int], depth: list[int] | None = None,
                  depth_weight: float = 0.0, n_failed: list[int] | None = None, decay: float = 1.0) -> np.ndarray:
    """Unnormalised weights ``(n_disc + 1) (1 + depth) ** depth_weight decay ** n_failed / sqrt(1 + n_chosen)``.

    Examples
    --------
    >>> state_weights([0, 3], [0, 3]).tolist()
    [1.0, 2.0]
    >>> state_weights([0, 0], [0, 0], depth=[0, 3], depth_weight=1.0).tolist()
    [1.0, 4.0]
    """
    w = (np.asarray(n_disc, float) + 1.0) / np.sqrt(1.0 + np.asarray(n_chosen, float))
    if depth_weight:
        w *= (1.0 + np.asarray(depth, float)) ** depth_weight
    if decay != 1.0:
        w *= decay ** np.asarray(n_failed, float)
    return w


@dataclass
class StateSelector:
    """Archive of reached goal-flag states (bitmasks) with their statistics."""

    config: StateSelectorConfig = field(default_factory=StateSelectorConfig)
    states: list[int] = field(default_factory=lambda: [0])
    n_disc: list[int] = field(default_factory=lambda: [0])
    n_chosen: list[int] = field(default_factory=lambda: [0])
    n_failed: list[int] = field(default_factory=lambda: [0])
    """Failed returns to each state since it was last reached (``failed_return_decay``)."""

    def add(self, state: int) -> None:
        """Archive a reached state (once); it is reachable again."""
        if state not in self.states:
            self.states.append(state)
            self.n_disc.append(0)
            self.n_chosen.append(0)
            self.n_failed.append(0)
        elif self.config.failed_return_decay != 1.0:
            self.n_failed[self.states.index(state)] = 0

    def select(self, rng: np.random.Generator) -> int:
        """A start state for a discovery epoch."""
        c = self.config
        w = state_weights(self.n_disc, self.n_chosen, [s.bit_count() for s in self.states], c.depth_weight,
                          self.n_failed, c.failed_return_decay)
        i = draw(w, rng)
        self.n_chosen[i] += 1
        return self.states[i]

    def update(self, state: int, discovered: int, returned: bool = True) -> None:
        """Credit ``state`` with the goals discovered after starting from it; count a failed return."""
        i = self.states.index(state)
        self.n_disc[i] += discovered
        self.n_failed[i] += not returned
