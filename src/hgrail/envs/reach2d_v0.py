"""``hgrail/Reach2D-v0``: the authors' ICDL-2022 2-D reaching scenario, exact (SPEC §4.2).

Facts from the authors' simulator (public copy ``fededarold/evo_grail``, class ``Sim``): the end
effector is bounded to x in [100, 2400], y in [50, 800]; each action turns the arm's heading by up to
90 degrees and moves it 50 units, a move that would leave the bounds is refused; a ball lights when the
end effector comes within 50 units of its centre and its precondition holds, at most one per step, in
order; full reset: balls off, end effector at integer x in [100, 2400), y in [50, 300); partial reset:
y in [50, 200), balls and heading kept. The heading starts at 0 degrees and only a seeded reset sets it back.

Action: ``[a]`` in [-1, 1], the heading change ``90 * a`` degrees.
Perception: the distance from the end effector to each ball centre divided by 2420, then each ball's
lit bit.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from ..scenarios import Scenario
from .rendering import TopCamera, TopView
from .scene import Scene, SceneEnvMixin, is_partial_reset, resolve_scenario

__all__ = ["Reach2DEnv"]

_PLANE = (245, 245, 240)


class Reach2DEnv(SceneEnvMixin, gym.Env[dict[str, NDArray[Any]], NDArray[np.float32]]):
    """The ICDL-2022 plane with six interdependent balls.

    Parameters
    ----------
    scenario
        Built-in name, path, or loaded scenario with ``env = "reach2d"``.
    image_size, image_noise
        Camera frame size in pixels and Gaussian pixel noise (0-255 scale).
    move, touch_radius, normaliser, max_turn
        The authors' constants: 50 units per step, activation within 50 units, distances divided by
        2420, heading changes of at most 90 degrees.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}
    hidden_state = "the heading"
    """What an action's effect depends on that the perception leaves out: a learned world model cannot
    predict this env's moves, so ``agent.world_model = "auto"`` plans with :meth:`predict_perception`
    (:func:`hgrail.envs.world_model_kind`)."""
    label_horizon = 30
    """Steps before a success U_g labels (``experts.trace_length = 0``, the default): a partial reset puts
    the end effector up to 45 moves of 50 units from a ball, three times the tabletop's 15, and U_g is
    blind beyond its labels (chosen on seeds 10-14 and two development planes for the icdl2022 preset,
    docs/results/dev/README.md, "The eighteenth"; for every system since "The twenty-first")."""

    def __init__(self, scenario: str | Scenario = "icdl2022-reach", *, image_size: int = 64,
                 image_noise: float = 0.0, render_mode: str | None = None, move: float = 50.0,
                 touch_radius: float = 50.0, normaliser: float = 2420.0, max_turn: float = 90.0) -> None:
        self.scenario = resolve_scenario(scenario, "reach2d")
        if image_size < 8 or image_noise < 0:
            raise ValueError("image_size must be >= 8 and image_noise >= 0")
        self.render_mode = render_mode
        self.image_noise = float(image_noise)
        self.move, self.max_turn, self.normaliser = move, max_turn, normaliser
        self._r2 = touch_radius**2
        (x0, x1), (y0, y1) = self.scenario.workspace["x"], self.scenario.workspace["y"]
        self._bounds = (x0, x1, y0, y1)
        # The whole plane with a margin; balls are drawn at least 3 px wide so they show at 64x64.
        camera = TopCamera((x0 - 100, x1 + 100), (y0 - 50, y1 + 100), image_size, min_radius=3.0)
        self.scene = Scene(self.scenario, TopView(camera, self.scenario.objects, _PLANE, alpha_off=0.25))
        self._balls = [(o.name, o.position) for o in self.scenario.objects]
        self._centres = np.array([p for _, p in self._balls])
        n = len(self._balls)
        corners = np.array([(x0, y0), (x0, y1), (x1, y0), (x1, y1)])
        far = max(float(np.hypot(*(corners - c).T).max()) for c in self._centres) / normaliser
        self.observation_space = spaces.Dict({
            "perception": spaces.Box(0.0, max(1.0, far), shape=(2 * n,), dtype=np.float64),
            "image": spaces.Box(0, 255, shape=(image_size, image_size, 3), dtype=np.uint8),
        })
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.ee: tuple[float, float] = (float(x0), float(y0))
        self.heading = 0.0
        self._lit_bits = np.zeros(n)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Full reset, or a partial one with ``options={"partial": True}`` (balls and heading kept)."""
        super().reset(seed=seed)
        partial = is_partial_reset(options)
        if seed is not None:
            self.heading = 0.0  # a seeded reset restarts the env from scratch
        if not partial:
            self.scene.reset()
            self._sync()
        x0, x1, y0, y1 = self._bounds
        # The authors' start bands, y in [50, 300) (full) and [50, 200) (partial), as offsets from y0.
        y_high = min(y0 + (150 if partial else 250), y1)
        self.ee = (float(self.np_random.integers(x0, x1)), float(self.np_random.integers(y0, max(y_high, y0 + 1))))
        return self._observation(), self.scene.info(())

    def step(self, action: NDArray[np.float32]):
        """Turn by ``90 * action`` degrees, then move 50 units unless that leaves the bounds."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (1,) or not math.isfinite(a[0]):
            raise ValueError(f"action must be one finite number, got {action!r}")
        self.heading = (self.heading + self.max_turn * min(max(float(a[0]), -1.0), 1.0)) % 360.0
        rad = math.radians(self.heading)
        x, y = self.ee[0] + self.move * math.cos(rad), self.ee[1] + self.move * math.sin(rad)
        x0, x1, y0, y1 = self._bounds
        if x0 <= x <= x1 and y0 <= y <= y1:
            self.ee = (x, y)
        x, y = self.ee
        near = [("touch", n) for n, (bx, by) in self._balls if (bx - x) ** 2 + (by - y) ** 2 < self._r2]
        events = self.scene.touch(near)
        if events:
            self._sync()
        return self._observation(), 0.0, False, False, self.scene.info(events)



    def predict_perception(self, actions: NDArray[np.float64]) -> NDArray[np.float64]:
        """The env's exact forward model: the next perception for each candidate action, from now.

        The authors' experts scored candidates with this hand-coded model (SPEC §5.7); the
        ``icdl2022`` preset hands it to the agent. Ball bits are predicted unchanged.
        """
        a = np.asarray(actions, dtype=np.float64).reshape(-1)
        rad = np.radians((self.heading + self.max_turn * np.clip(a, -1.0, 1.0)) % 360.0)
        x = self.ee[0] + self.move * np.cos(rad)
        y = self.ee[1] + self.move * np.sin(rad)
        x0, x1, y0, y1 = self._bounds
        refused = (x < x0) | (x > x1) | (y < y0) | (y > y1)
        x[refused], y[refused] = self.ee  # a refused move stays put
        out = np.empty((a.size, 2 * len(self._balls)))
        n = len(self._balls)
        out[:, :n] = np.hypot(self._centres[:, 0] - x[:, None], self._centres[:, 1] - y[:, None])
        out[:, :n] /= self.normaliser
        out[:, n:] = self._lit_bits
        return out

    def get_state(self) -> dict[str, Any]:
        """Exact snapshot: end effector, heading, scene and the env's random generator."""
        return {"ee": list(self.ee), "heading": self.heading, "scene": self.scene.get_state(),
                "rng": self.np_random.bit_generator.state}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a :meth:`get_state` snapshot."""
        self.scene.set_state(state["scene"])
        self.ee = (float(state["ee"][0]), float(state["ee"][1]))
        self.heading = float(state["heading"])
        self.np_random.bit_generator.state = state["rng"]
        self._sync()

    def _sync(self) -> None:
        self._lit_bits = np.array([name in self.scene.state.lit for name, _ in self._balls], dtype=np.float64)

    def _observation(self) -> dict[str, NDArray[Any]]:
        dist = np.hypot(self._centres[:, 0] - self.ee[0], self._centres[:, 1] - self.ee[1]) / self.normaliser
        perception = np.concatenate((dist, self._lit_bits))
        return {"perception": perception, "image": self.scene.frame(self.image_noise, self.np_random)}
