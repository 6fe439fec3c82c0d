"""Competence and competence-based intrinsic motivation (CB-IM), SPEC §5.3.

C_g is the mean of the last ``2 * PT`` attempt outcomes of goal g (the buffer starts as [0]);
the improvement is ``ir_g = max(0, mean(newest half) - mean(oldest half))``. A failure is not counted
when the trial started from a goal-flag state in which g has never been reached: the goal may be
impossible from there (a missing precondition, a vanished object), and counting it would poison C_g.
"""

from __future__ import annotations

import functools
import operator
from dataclasses import dataclass, field

import numpy as np

__all__ = ["CompetenceConfig", "Competence", "competence_improvement"]


@dataclass(frozen=True)
class CompetenceConfig:
    """Competence buffers."""

    window: int = 20
    """Outcomes kept per goal (2 * PT, PT = 10)."""
    credit_exploration: bool = True
    """SPEC §5.9: a known goal reached other than by its own expert (in a novelty-exploration trial, or
    while another sub-goal was pursued) counts as a 0.5 attempt of it (hindsight)."""

    def __post_init__(self) -> None:
        if self.window < 2:
            raise ValueError(f"competence.window must be >= 2, got {self.window}")


def competence_improvement(buffer: list[float]) -> float:
    """``max(0, mean(newest half) - mean(oldest half))`` of an outcome buffer (oldest first).

    Examples
    --------
    >>> competence_improvement([0.0, 0.0, 1.0, 1.0])
    1.0
    >>> competence_improvement([1.0, 0.0])
    0.0
    """
    if len(buffer) < 2:
        return 0.0
    half = len(buffer) // 2
    return max(0.0, float(np.mean(buffer[-half:]) - np.mean(buffer[:-half])))


@dataclass
class Competence:
    """Outcome buffers of every known goal, plus where each goal has been reached from."""

    config: CompetenceConfig = field(default_factory=CompetenceConfig)
    buffers: list[list[float]] = field(default_factory=list)
    reached_from: list[set[int]] = field(default_factory=list)
    counted: list[int] = field(default_factory=list)
    """How many outcomes of each goal have counted so far."""
    _feasible: dict[tuple[int, bool, int], int] = field(default_factory=dict, repr=False)
    """:meth:`feasible` of the flag states asked about since the last new start."""

    def add_goal(self) -> None:
        """Start the buffer of a new goal as [0]."""
        self.buffers.append([0.0])
        self.reached_from.append(set())
        self.counted.append(0)

    def counts(self, goal: int, start: int, outcome: float) -> bool:
        """Whether an outcome from ``start`` counts (the "never reached from here" rule)."""
        return outcome > 0 or start in self.reached_from[goal]

    def update(self, goal: int, start: int, outcome: float) -> bool:
        """Record an attempt outcome of ``goal`` from flag state ``start``; return whether it counted."""
        if not self.counts(goal, start, outcome):
            return False
        if outcome > 0 and start not in self.reached_from[goal]:
            self.reached_from[goal].add(start)
            self._feasible.clear()  # a new start: every cached mask may grow
        self.counted[goal] += 1
        buffer = self.buffers[goal]
        buffer.append(outcome)
        del buffer[: max(0, len(buffer) - self.config.window)]
        return True

    def retract(self, goal: int, start: int) -> None:
        """``goal`` is no longer taken to be reachable from ``start`` (a contradicted record)."""
        self.reached_from[goal].discard(start)
        self._feasible.clear()

    def feasible(self, state: int, common: bool = False, slack: int = 0) -> int:
        """The goals (bitmask) reached before from a flag state whose true goals all hold in ``state``
        (all but ``slack`` of them); with ``common``, where the goals true in every such start hold."""
        key = (state, common, slack)
        mask = self._feasible.get(key)
        if mask is None:
            mask = self._feasible[key] = self._feasible_now(state, common, slack)
        return mask

    def _feasible_now(self, state: int, common: bool, slack: int) -> int:
        def holds_enough(start: int) -> bool:  # at most ``slack`` goals true in ``start`` are false in ``state``
            return (start & ~state).bit_count() <= slack

        if common:
            return sum(1 << g for g, starts in enumerate(self.reached_from)
                       if starts and holds_enough(functools.reduce(operator.and_, starts)))
        return sum(1 << g for g, starts in enumerate(self.reached_from) if any(map(holds_enough, starts)))

    def competence(self, goal: int) -> float:
        """C_g, the mean of the buffer."""
        return float(np.mean(self.buffers[goal]))

    def improvement(self, goal: int) -> float:
        """ir_g, the CB-IM signal."""
        return competence_improvement(self.buffers[goal])
