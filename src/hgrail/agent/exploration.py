"""The experts' candidate actions and intrinsic moves (SPEC §5.7): novelty search while learning, a
Brownian walk in frozen tests."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

__all__ = ["candidate_actions", "CandidatePool", "novelty", "TrialMemory", "SeenRange", "brownian"]


def candidate_actions(n: int, low: Array, high: Array, rng: np.random.Generator) -> Array:
    """``n`` random actions: uniform in the box for one dimension; with several, a direction uniform on
    the unit sphere times a speed uniform in (0, 1] (the paper's experts control "the direction of
    movement, the height of the arm, and its speed", SPEC §5.7)."""
    if low.size == 1:
        return rng.uniform(low[0], high[0], (n, 1))
    actions = rng.standard_normal((n, low.size))
    speed = 1.0 - rng.random(n)  # (0, 1]: never a null move
    actions *= (speed / (np.sqrt(np.einsum("ij,ij->i", actions, actions)) + 1e-12))[:, None]
    return actions


class CandidatePool:
    """Candidate actions drawn ``block`` steps at a time: one generator call instead of one per step."""

    def __init__(self, n: int, low: Array, high: Array, block: int = 256) -> None:
        self.n, self.low, self.high, self.block = n, low, high, block
        self._pool: Array = np.empty((0, n, low.size))
        self._next = 0

    def draw(self, rng: np.random.Generator) -> Array:
        """The next ``(n, action_dim)`` set of candidates."""
        if self._next == len(self._pool):
            flat = candidate_actions(self.n * self.block, self.low, self.high, rng)
            self._pool, self._next = flat.reshape(self.block, self.n, -1), 0
        self._next += 1
        return self._pool[self._next - 1]


def novelty(predicted: Array, visited: Array, visited_sq: Array | None = None, neighbours: int = 0) -> Array:
    """Mean of distance^0.5 from each predicted perception (rows) to the visited ones (with ``neighbours``,
    to that many nearest ones).

    ``visited_sq`` (the visited rows' squared norms) may be passed in when the caller keeps them.
    """
    if visited_sq is None:
        visited_sq = np.einsum("ij,ij->i", visited, visited)
    d2 = np.einsum("ij,ij->i", predicted, predicted)[:, None] + visited_sq
    d2 -= (2.0 * predicted) @ visited.T  # doubling is exact: the same bits as 2 * (P @ V.T), fewer flops
    if 0 < neighbours < d2.shape[1]:
        d2 = np.partition(d2, neighbours - 1, axis=1)[:, :neighbours]
    # np.add.reduce: ndarray.sum without its Python wrapper (the same reduction)
    return np.add.reduce(np.sqrt(np.sqrt(np.maximum(d2, 0.0, out=d2), out=d2), out=d2), 1) / d2.shape[1]


class TrialMemory:
    """The last ``size`` states of a trial, for novelty search, with their squared norms kept as they come."""

    def __init__(self, size: int, n_obs: int, neighbours: int = 0) -> None:
        self._x = np.empty((size, n_obs))
        self._sq = np.empty(size)
        self._n, self.neighbours = 0, neighbours

    def add(self, x: Array) -> None:
        """Remember ``x`` (the oldest state goes once ``size`` are kept)."""
        i = self._n % len(self._sq)
        row = self._x[i : i + 1]
        row[0] = x
        self._sq[i] = np.einsum("ij,ij->i", row, row)[0]  # the same reduction as a whole-array einsum
        self._n += 1

    def novelty(self, predicted: Array) -> Array:
        """:func:`novelty` of ``predicted`` against the kept states."""
        n = min(self._n, len(self._sq))
        return novelty(predicted, self._x[:n], self._sq[:n], self.neighbours)


class SeenRange:
    """The range of each perception component over the perceptions seen so far (``novelty_in_seen_range``)."""

    def __init__(self, n_obs: int) -> None:
        self.low, self.high = np.full(n_obs, np.inf), np.full(n_obs, -np.inf)

    def add(self, x: Array) -> None:
        np.minimum(self.low, x, out=self.low)
        np.maximum(self.high, x, out=self.high)

    def clip(self, predicted: Array) -> Array:
        """``predicted`` with every component kept within the range seen."""
        return np.clip(predicted, self.low, self.high)


def brownian(previous: Array, steps_left: int, low: Array, high: Array,
             rng: np.random.Generator) -> tuple[Array, int]:
    """Evaluation-time intrinsic move: keep going, with a new random heading every 1-3 steps."""
    if steps_left > 0:
        return previous, steps_left - 1
    return candidate_actions(1, low, high, rng)[0], int(rng.integers(0, 3))
