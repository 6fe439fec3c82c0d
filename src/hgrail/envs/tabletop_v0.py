"""``hgrail/Tabletop-v0``: the RLDM-2025 UR5e tabletop as a fast kinematic twin in numpy (SPEC §3, §4.1).

No physics engine: the end effector moves at most ``max_move`` (5 cm) per step inside the workspace;
buttons latch when touched from above; grasp and release are automatic. The camera is a 64x64 top
view of the table in which the arm is never drawn. Spaces and perception: the tabletop contract
(:mod:`hgrail.envs.contract`), unclipped (see :class:`~hgrail.envs.contract.TabletopContract`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from ..scenarios import Scenario
from ..scenarios.world import Contact
from .contract import TabletopContract
from .rendering import TopCamera, TopView
from .scene import Scene, SceneEnvMixin, check_action, is_partial_reset, resolve_scenario

__all__ = ["TabletopEnv"]

_TABLE = (150, 138, 120)


class TabletopEnv(SceneEnvMixin, gym.Env[dict[str, NDArray[Any]], NDArray[np.float32]]):
    """Kinematic twin of the H-GRAIL UR5e tabletop.

    Parameters
    ----------
    scenario
        Built-in name, path of a TOML file, or a loaded :class:`~hgrail.scenarios.Scenario` with
        ``env = "tabletop"``.
    image_size
        Height and width of the camera frame in pixels.
    image_noise
        Standard deviation of Gaussian pixel noise (0-255 scale); 0 gives clean frames.
    max_move, press_radius, press_height, grasp_radius, grasp_height, release_radius, release_height,
    start_height
        Geometry of SPEC §4.1, in metres.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, scenario: str | Scenario = "rldm2025-tabletop", *, image_size: int = 64,
                 image_noise: float = 0.0, render_mode: str | None = None, max_move: float = 0.05,
                 press_radius: float = 0.04, press_height: float = 0.02, grasp_radius: float = 0.04,
                 grasp_height: float = 0.03, release_radius: float = 0.06, release_height: float = 0.10,
                 start_height: float = 0.20) -> None:
        self.scenario = resolve_scenario(scenario, "tabletop")
        if image_size < 8 or image_noise < 0 or max_move <= 0:
            raise ValueError("image_size must be >= 8, image_noise >= 0 and max_move > 0")
        self.render_mode = render_mode
        self.image_noise = float(image_noise)
        self.max_move = max_move
        self._press = (press_radius**2, press_height)
        self._grasp = (grasp_radius**2, grasp_height)
        self._release = (release_radius**2, release_height)
        self.contract = TabletopContract(self.scenario, image_size, clip=False)
        self.observation_space, self.action_space = self.contract.observation_space, self.contract.action_space
        self.start_height = self.contract.height(start_height)
        self.scene = Scene(self.scenario, self._renderer(image_size))
        self._home = {o.name: (o.position[0], o.position[1]) for o in self.scenario.objects}
        self.ee: tuple[float, float, float] = self.contract.centre(self.start_height)
        self._sync()

    def _renderer(self, size: int) -> TopView | None:
        """The numpy top view of the table (the real cell's frames come from its camera instead)."""
        return TopView(self._camera(size), self.scenario.objects, _TABLE)

    def _camera(self, size: int) -> TopCamera:
        # A square view centred on the workspace with a 5 cm margin: pixels are square, as in a camera.
        (x0, x1), (y0, y1) = self.scenario.workspace["x"], self.scenario.workspace["y"]
        half = max(x1 - x0, y1 - y0) / 2 + 0.05
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        return TopCamera((cx - half, cx + half), (cy - half, cy + half), size)

    # --- Gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Full reset (default) or, with ``options={"partial": True}``, a partial one.

        A full reset clears the scene; a partial reset keeps every object state (a held cylinder stays
        in the gripper). Both put the end effector at a random point of the workspace at ``start_height``.
        """
        super().reset(seed=seed)
        if not is_partial_reset(options):
            self.scene.reset()
        xy = self.np_random.uniform(self.contract.low[:2], self.contract.high[:2])
        self.ee = (float(xy[0]), float(xy[1]), self.start_height)
        self._sync()
        return self._observation(), self.scene.info(())

    def step(self, action: NDArray[np.float32]):
        """Move the end effector; touching an object may fire one ground-truth event."""
        a, norm = check_action(action)
        self.ee = self.contract.target(self.ee, a, norm, self.max_move)
        events = self.scene.touch(self._contacts())
        if events:
            self._sync()
        return self._observation(), 0.0, False, False, self.scene.info(events)

    def predict_perception(self, actions: NDArray[np.float64]) -> NDArray[np.float64]:
        """The env's exact kinematic model: the next perception for each candidate action, from now.

        Object states (bits, held, placed) are predicted unchanged; for ``agent.world_model = "exact"``
        and the diagnostic ``hgrail-oracle-skills`` system only.
        """
        a = np.asarray(actions, dtype=np.float64).reshape(-1, 3)
        norm = np.sqrt(np.einsum("ij,ij->i", a, a))
        k = self.max_move * np.minimum(norm, 1.0) / np.maximum(norm, 1e-12)
        ee = np.clip(np.asarray(self.ee) + k[:, None] * a, self.contract.low, self.contract.high)
        return self.contract.perceptions(self._obj_pos, ee, self._scale, self._tail)

    @property
    def perception_slots(self) -> NDArray[np.float64]:
        """The components of each object in ``perception`` (:meth:`TabletopContract.slots`)."""
        return self.contract.slots()

    def get_state(self) -> dict[str, Any]:
        """Exact snapshot: end effector, scene, phase and the env's random generator."""
        return {"ee": list(self.ee), "scene": self.scene.get_state(),
                "rng": self.np_random.bit_generator.state}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a :meth:`get_state` snapshot."""
        self.scene.set_state(state["scene"])
        x, y, z = (float(v) for v in state["ee"])
        self.ee = (x, y, z)
        self.np_random.bit_generator.state = state["rng"]
        self._sync()

    # --- geometry -----------------------------------------------------------------------------
    def _contacts(self) -> list[Contact]:
        x, y, z = self.ee
        state, c = self.scene.state, self.contract
        out: list[Contact] = []
        r2, h = self._press
        if z <= h:
            out += [("press", b) for b in c.buttons if _near(self._home[b], x, y, r2)]
        if state.held is None:
            r2, h = self._grasp
            if z <= h:
                out += [("grab", cyl) for cyl in c.cylinders if _near(self._home[cyl], x, y, r2)]
        else:
            r2, h = self._release
            if z <= h:
                out += [("place", state.held, box) for box in c.boxes if _near(self._home[box], x, y, r2)]
        return out

    def _sync(self) -> None:
        """Recompute what changes only with the scene: object positions, presence, bits."""
        state = self.scene.state
        placed = dict(state.placed)
        pos = np.zeros((len(self.contract.names), 3))
        for i, name in enumerate(self.contract.names):
            pos[i, :2] = self._home[placed[name]] if name in placed else self._home[name]
        self._obj_pos = pos
        present, self._scale = self.contract.scales(state, self.scene.absent)
        self._tail = self.contract.tail(present, state)

    def _observation(self) -> dict[str, NDArray[Any]]:
        perception = self.contract.perception(self._obj_pos, self.ee, self._scale, self._tail)
        return {"perception": perception, "image": self.scene.frame(self.image_noise, self.np_random)}


def _near(centre: tuple[float, float], x: float, y: float, r2: float) -> bool:
    return (centre[0] - x) ** 2 + (centre[1] - y) ** 2 <= r2
