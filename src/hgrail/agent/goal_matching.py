"""Goal Matching (SPEC §5.2): is a stored goal achieved in the current frame?

Goal g is achieved when, inside g's mask, the frame matches g's stored pixels: mean absolute
difference below ``match_threshold``. A new change is the same goal as a stored one when their masks
mostly overlap (IoU >= ``same_goal_iou``) and the stored goal matches the frame after the change; a
frame that merely still shows an older goal does not absorb a change elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .goal_discovery import GoalRepresentation

__all__ = ["GoalMatchingConfig", "mismatch", "is_achieved", "flags", "same_goal", "holds", "lowest_goal"]


@dataclass(frozen=True)
class GoalMatchingConfig:
    """Goal matching."""

    match_threshold: float = 20.0
    """Largest mean absolute difference (0-255) inside the mask for a match."""
    same_goal_iou: float = 0.5
    """Smallest mask overlap (intersection over union) for a change to be an already known goal."""

    def __post_init__(self) -> None:
        if not 0 < self.match_threshold < 255 or not 0 < self.same_goal_iou <= 1:
            raise ValueError("goal_matching: match_threshold in (0, 255), same_goal_iou in (0, 1]")


def mismatch(frame: NDArray[np.uint8], goal: GoalRepresentation) -> float:
    """Mean absolute colour difference between ``frame`` and the goal, inside the goal's mask."""
    seen = frame.reshape(-1, frame.shape[-1])[goal.index].astype(np.int16)
    diff = np.abs(seen - goal.pixels)
    # The sum of integers is exact, so this is the float of diff.mean(), at a fraction of its overhead.
    return float(diff.sum() / diff.size)


def is_achieved(frame: NDArray[np.uint8], goal: GoalRepresentation, config: GoalMatchingConfig) -> bool:
    """Whether ``frame`` shows ``goal``."""
    return mismatch(frame, goal) < config.match_threshold


def flags(frame: NDArray[np.uint8], goals: list[GoalRepresentation], config: GoalMatchingConfig) -> int:
    """Goal-flag state: bitmask of the goals achieved in ``frame``."""
    state = 0
    for g, goal in enumerate(goals):
        if is_achieved(frame, goal, config):
            state |= 1 << g
    return state


def holds(state: int, goal: int) -> bool:
    """Whether ``goal``'s bit is set in the goal-flag state ``state``.

    >>> holds(0b101, 2), holds(0b101, 1)
    (True, False)
    """
    return bool(state >> goal & 1)


def lowest_goal(state: int) -> int:
    """The lowest goal whose bit is set in a non-zero ``state`` (isolate the lowest set bit).

    >>> lowest_goal(0b10100)
    2
    """
    return (state & -state).bit_length() - 1


def same_goal(candidate: GoalRepresentation, goals: list[GoalRepresentation], frame: NDArray[np.uint8],
              config: GoalMatchingConfig) -> int | None:
    """Id of the stored goal that ``candidate`` (seen in ``frame``) is, or None if it is new."""
    for g, goal in enumerate(goals):
        inter = np.intersect1d(candidate.index, goal.index, assume_unique=True).size
        union = candidate.index.size + goal.index.size - inter
        if inter / union >= config.same_goal_iou and is_achieved(frame, goal, config):
            return g
    return None
