"""Numerically safe softmax choice and the weighted draw under it, shared by every selector of H-GRAIL (SPEC §5)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["softmax", "sample_softmax", "draw"]


def softmax(values: ArrayLike, tau: float) -> NDArray[np.float64]:
    """Boltzmann probabilities ``exp(v / tau) / sum``, computed after subtracting the max.

    Examples
    --------
    >>> softmax([1000.0, 1000.0], 0.01).tolist()
    [0.5, 0.5]
    """
    if tau <= 0:
        raise ValueError(f"temperature must be positive, got {tau}")
    z = np.asarray(values, dtype=np.float64) / tau
    z = np.exp(z - z.max())
    return z / z.sum()


def sample_softmax(values: ArrayLike, tau: float, rng: np.random.Generator) -> int:
    """Index drawn with :func:`softmax` probabilities."""
    return draw(softmax(values, tau), rng)


def draw(weights: NDArray[np.float64], rng: np.random.Generator) -> int:
    """Index drawn with probability proportional to the non-negative ``weights`` (one ``rng.random()``)."""
    return int(min(np.searchsorted(np.cumsum(weights), rng.random() * weights.sum(), side="right"),
                   len(weights) - 1))
