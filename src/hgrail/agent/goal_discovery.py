"""Goal discovery and the Goal Representation Map (GR-M), SPEC §5.1.

At every step the frame after the action is compared with the frame before it. A change is
interesting when the fraction of pixels whose colour moved by more than ``pixel_threshold`` (on any
channel) exceeds ``min_changed_fraction``: small enough to see a button light up, large enough that
camera noise never triggers it. The goal representation is the post-change frame restricted to the
changed region (mask + pixels). Goals are never deleted.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["GoalDiscoveryConfig", "GoalRepresentation", "changed_mask", "detect", "GoalRepresentationMap"]

Frame = NDArray[np.uint8]


@dataclass(frozen=True)
class GoalDiscoveryConfig:
    """Change detection."""

    pixel_threshold: int = 40
    """A pixel changed when a channel moved by more than this (0-255)."""
    min_changed_fraction: float = 0.002
    """A change is interesting above this fraction of the frame's pixels (8 of 4096 at 64x64)."""

    def __post_init__(self) -> None:
        if not 0 < self.pixel_threshold < 255 or not 0 < self.min_changed_fraction < 1:
            raise ValueError("goal_discovery: pixel_threshold in (0, 255), min_changed_fraction in (0, 1)")


@dataclass(frozen=True)
class GoalRepresentation:
    """A goal as stored in the GR-M: where the scene changed and what it looked like after."""

    index: NDArray[np.intp]
    """Flat indices of the changed pixels."""
    pixels: NDArray[np.int16]
    """Their colours after the change, shape (n, 3)."""


def changed_mask(before: Frame, after: Frame, pixel_threshold: int) -> NDArray[np.bool_]:
    """Pixels (H, W) whose colour moved by more than ``pixel_threshold`` on some channel."""
    diff = np.maximum(before, after) - np.minimum(before, after)  # |after - before| without casting
    # Channel by channel: a reduction over a length-3 last axis is several times slower.
    return np.maximum(np.maximum(diff[..., 0], diff[..., 1]), diff[..., 2]) > pixel_threshold


def detect(before: Frame, after: Frame, config: GoalDiscoveryConfig) -> GoalRepresentation | None:
    """The change from ``before`` to ``after`` as a goal representation, or None if it is not interesting."""
    if before.tobytes() == after.tobytes():  # the common case with a clean camera: nothing moved
        return None
    mask = changed_mask(before, after, config.pixel_threshold).ravel()
    count = int(np.count_nonzero(mask))
    if count <= config.min_changed_fraction * mask.size:
        return None
    index = np.flatnonzero(mask)
    return GoalRepresentation(index, after.reshape(-1, after.shape[-1])[index].astype(np.int16))


@dataclass
class GoalRepresentationMap:
    """The goals discovered so far, with their discovery epochs."""

    goals: list[GoalRepresentation] = field(default_factory=list)
    discovery_epochs: list[int] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.goals)

    def add(self, goal: GoalRepresentation, epoch: int) -> int:
        """Store a new goal; return its id."""
        self.goals.append(goal)
        self.discovery_epochs.append(epoch)
        return len(self.goals) - 1
