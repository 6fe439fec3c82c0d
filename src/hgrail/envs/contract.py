"""The tabletop contract: what every tabletop env shows the agent and how it reads an action (SPEC §3, §4.1).

``Tabletop-v0`` (the kinematic twin), ``UR5eTabletop-v0`` (MuJoCo) and ``UR5eReal-v0`` (a real cell) share
it; only where the numbers come from differs. The envs keep the facts (object positions, end effector,
scene) and call :class:`TabletopContract` to turn them into the observation.

Action: a 3-vector; the end effector moves ``max_move * min(|a|, 1)`` along ``a``, inside the workspace.

Perception layout (all floats; ``n`` objects in scenario order, ``b`` buttons): ``[3n]`` object position
minus end effector, per axis divided by the workspace extent (a held cylinder and an absent object read
the sentinel 0); ``[n]`` presence bits; ``[b]`` button lit bits; ``[1]`` gripper force (holding something).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from ..scenarios import Scenario
from ..scenarios.world import WorldState

__all__ = ["TabletopContract"]

Array = NDArray[np.float64]


class TabletopContract:
    """Spaces, action rule and perception encoding of a tabletop scenario.

    Parameters
    ----------
    scenario
        A tabletop scenario (its objects and workspace).
    image_size
        Height and width of the camera frame in pixels.
    clip
        Clip the relative positions to [-1, 1]. Needed where physics or sensors give the positions:
        MuJoCo's fingertip overshoots the top of the workspace (measured on random steps: 45 of 3232
        perceptions had a z value below -1, down to -1.00005, 16 micrometres; another run reached 1.0068,
        2 mm). The twin does not clip: its end effector stays in the workspace and the schema keeps the
        objects inside it, so with a workspace whose heights include the table (``z = [0, 0.3]``, every
        built-in and generated scenario) its values are within [-1, 1] by construction (measured: at
        most 1.0 in 3064 random steps) and a clip on its hot path would change nothing. Only a workspace
        that starts above the table would take it outside: it stays unclipped there, as before, so that
        every env keeps its numbers. The real cell is the twin's subclass and does not clip either.
    """

    def __init__(self, scenario: Scenario, image_size: int, *, clip: bool) -> None:
        ws = scenario.workspace
        self.low = np.array([ws["x"][0], ws["y"][0], ws["z"][0]])
        self.high = np.array([ws["x"][1], ws["y"][1], ws["z"][1]])
        self.inv_extent = 1.0 / (self.high - self.low)
        self.clip = clip
        self._bounds = (tuple(self.low.tolist()), tuple(self.high.tolist()))
        objects = scenario.objects
        self.names = [o.name for o in objects]
        self.buttons = [o.name for o in objects if o.kind == "button"]
        self.cylinders = [o.name for o in objects if o.kind == "cylinder"]
        self.boxes = [o.name for o in objects if o.kind == "box"]
        n, b = len(objects), len(self.buttons)
        self.observation_space = spaces.Dict({
            "perception": spaces.Box(-1.0, 1.0, shape=(4 * n + b + 1,), dtype=np.float64),
            "image": spaces.Box(0, 255, shape=(image_size, image_size, 3), dtype=np.uint8),
        })
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)

    # --- the end effector -----------------------------------------------------------------------
    def height(self, z: float) -> float:
        """``z`` clamped to the workspace's heights."""
        return float(min(max(z, self.low[2]), self.high[2]))

    def centre(self, z: float) -> tuple[float, float, float]:
        """The middle of the workspace at height ``z``."""
        return (float(np.mean((self.low[0], self.high[0]))), float(np.mean((self.low[1], self.high[1]))), z)

    def target(self, ee: Any, a: NDArray[np.float64], norm: float, max_move: float,
               floor: Array | None = None) -> tuple[float, float, float]:
        """Where action ``a`` (of norm ``norm``) sends the end effector from ``ee``: ``max_move * min(|a|, 1)``
        along ``a``, clamped to the workspace (its lower corner raised to ``floor`` when given)."""
        (x0, y0, z0), (x1, y1, z1) = self._bounds if floor is None else (floor.tolist(), self._bounds[1])
        x, y, z = ee
        if norm > 1e-12:
            # Plain floats: on three numbers Python arithmetic is several times faster than numpy calls.
            k = max_move * min(norm, 1.0) / norm
            ax, ay, az = a.tolist()
            x, y, z = x + k * ax, y + k * ay, z + k * az
        return (min(max(x, x0), x1), min(max(y, y0), y1), min(max(z, z0), z1))

    # --- perception -----------------------------------------------------------------------------
    def scales(self, state: WorldState, absent: frozenset[str]) -> tuple[Array, Array]:
        """The presence bits, and the factor of each object's row: the workspace's inverse extent, zero
        (the sentinel) for an absent object and for the held cylinder, which sits at the end effector."""
        present = np.array([n not in absent for n in self.names], dtype=np.float64)
        scale = present[:, None] * self.inv_extent
        if state.held is not None:
            scale[self.names.index(state.held)] = 0.0
        return present, scale

    def tail(self, present: Array, state: WorldState) -> Array:
        """Presence bits, button lit bits and the gripper force: the perception after the positions."""
        lit = [b in state.lit for b in self.buttons]
        return np.concatenate([present, lit, [state.held is not None]]).astype(np.float64)

    def slots(self) -> Array:
        """Which perception components belong to each object: row j marks object j's three relative
        coordinates and its presence bit, the components that read the sentinel 0 when it is absent.
        Sensor layout, not ground truth: the agent may use it (``experts.slot_dropout``)."""
        n = len(self.names)
        slots = np.zeros((n, int(self.observation_space["perception"].shape[0])))
        for j in range(n):
            slots[j, 3 * j:3 * j + 3] = slots[j, 3 * n + j] = 1.0
        return slots

    def perception(self, pos: Array, ee: Any, scale: Array, tail: Array) -> Array:
        """The perception of objects at ``pos`` (``(n, 3)``) from end effector ``ee``."""
        rel = pos - ee
        rel *= scale
        if self.clip:
            np.clip(rel, -1.0, 1.0, out=rel)
        return np.concatenate((rel.ravel(), tail))

    def perceptions(self, pos: Array, ees: Array, scale: Array, tail: Array) -> Array:
        """:meth:`perception` for each row of ``ees`` (``(m, 3)``): one perception per row."""
        rel = pos[None] - ees[:, None]
        rel *= scale[None]
        if self.clip:
            np.clip(rel, -1.0, 1.0, out=rel)
        return np.concatenate((rel.reshape(len(ees), -1), np.broadcast_to(tail, (len(ees), tail.size))), axis=1)
