"""The world model the experts plan with (SPEC §5.7): the next perception for a candidate action."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

__all__ = ["WorldModel"]


class WorldModel:
    """Model of the perception change, ``x' - x = W f(x, a)``, fitted by ridge regression.

    ``f(x, a) = [x, a, 1]`` (linear) or, with ``interactions``, ``[x, a, 1, a (x) x]``: the products of
    every action component with every perception component let the effect of an action depend on the
    state (a held cylinder moves with the arm and reads 0; an absent object reads its sentinel), which a
    linear model averages into a wrong prediction for every goal. The kinematic part of a perception
    (object minus end effector) is then exact within a context. Refitted from running normal equations
    every ``refit`` transitions.
    """

    def __init__(self, n_obs: int, n_act: int, ridge: float, refit: int, interactions: bool = False) -> None:
        n = n_obs + n_act + 1 + (n_act * n_obs if interactions else 0)
        self._xtx = np.eye(n) * ridge
        self._xty = np.zeros((n, n_obs))
        self.weights = np.zeros((n, n_obs))
        # Transitions wait here and enter the normal equations as one matrix product per refit.
        self._features = np.ones((refit, n))
        self._deltas = np.zeros((refit, n_obs))
        self._n_obs, self._n_act, self._pending = n_obs, n_act, 0
        self.interactions = interactions

    def learn(self, x: Array, a: Array, x_next: Array) -> None:
        """Add one transition."""
        i, n_obs, n_act = self._pending, self._n_obs, self._n_act
        f = self._features[i]
        f[:n_obs] = x
        f[n_obs:n_obs + n_act] = a
        if self.interactions:
            np.multiply(a[:, None], x, out=f[n_obs + n_act + 1:].reshape(n_act, n_obs))  # a (x) x, in place
        self._deltas[i] = x_next - x
        self._pending += 1
        if self._pending == len(self._features):
            f = self._features
            self._xtx += f.T @ f
            self._xty += f.T @ self._deltas
            self.weights = np.linalg.solve(self._xtx, self._xty)
            self._pending = 0

    def predict(self, x: Array, actions: Array) -> Array:
        """Predicted next perceptions, one row per candidate action."""
        w, n_obs, n_act = self.weights, self._n_obs, self._n_act
        base = x + x @ w[:n_obs] + w[n_obs + n_act]
        gain = w[n_obs:n_obs + n_act]  # how each action component moves each perception component
        if self.interactions:
            gain = gain + x @ w[n_obs + n_act + 1:].reshape(n_act, n_obs, n_obs)  # one (x W_k) per k
        return base + actions @ gain

    def predict_each(self, xs: Array, actions: Array) -> Array:
        """:meth:`predict` from every row of ``xs``: shape ``(len(xs), len(actions), n_obs)``."""
        w, n_obs, n_act = self.weights, self._n_obs, self._n_act
        base = xs + xs @ w[:n_obs] + w[n_obs + n_act]
        gain = np.broadcast_to(w[n_obs:n_obs + n_act], (len(xs), n_act, n_obs))
        if self.interactions:
            gain = gain + np.einsum("mi,kij->mkj", xs, w[n_obs + n_act + 1:].reshape(n_act, n_obs, n_obs))
        return base[:, None, :] + np.einsum("ak,mkj->maj", actions, gain)
