"""The physical table behind ``hgrail robot simulate``: the tool, the gripper, the objects, the button
switches and lights, and a top camera, with the geometry of the kinematic twin (SPEC §4.1).

This is physics, not the scenario's rules: a button's switch closes while the tool presses it (its
digital input is high), its light is whatever the digital output says; the gripper closes on a cylinder
within the twin's grasp radius and height; an opened gripper drops its cylinder into the box (or holder)
below it, or onto the table. Which of these count as goal events is decided by the robot env, from the
scenario, exactly as the twin does.
"""

from __future__ import annotations

import math
import threading

import numpy as np
from numpy.typing import NDArray

from ..envs.tabletop_v0 import TabletopEnv
from ..scenarios import Scenario
from ..scenarios.world import WorldState

__all__ = ["SimWorld"]


class SimWorld:
    """Objects and switches of a scenario's table (the twin's geometry), moved by a simulated tool.

    Parameters
    ----------
    scenario
        A tabletop scenario.
    inputs, lights
        Digital input (switch) and digital output (light) of each button.
    """

    def __init__(self, scenario: Scenario, inputs: dict[str, int], lights: dict[str, int]) -> None:
        self.twin = TabletopEnv(scenario)  # geometry, camera and table colour of the twin
        self.scenario = scenario
        self.inputs, self.lights = inputs, lights
        self.lock = threading.RLock()
        self.digital_outputs = 0
        self.absent: frozenset[str] = frozenset()
        self.reset()

    def reset(self) -> None:
        """Every object at its scenario position, the gripper open, the tool at the twin's start height."""
        with self.lock:
            self.tcp = self.twin.contract.centre(self.twin.start_height)
            self.where = {o.name: (*o.position, 0.0) for o in self.scenario.objects}
            self.closed, self.held = False, None

    # --- actuators ----------------------------------------------------------------------------
    def move_tool(self, xyz: list[float]) -> None:
        with self.lock:
            self.tcp = (float(xyz[0]), float(xyz[1]), float(xyz[2]))
            if self.held is not None:
                self.where[self.held] = self.tcp

    def set_outputs(self, mask: int, bits: int) -> None:
        with self.lock:
            self.digital_outputs = (self.digital_outputs & ~mask) | (bits & mask)

    def close_gripper(self) -> bool:
        """Close the fingers; True when they stopped on a cylinder (Robotiq's "object detected")."""
        with self.lock:
            self.closed = True
            if self.held is None:
                r2, h = self.twin._grasp
                self.held = next((c for c in self.twin.contract.cylinders if c not in self.absent and self.tcp[2] <= h
                                  and _near(self.where[c], self.tcp, r2)), None)
            return self.held is not None

    def open_gripper(self) -> None:
        """Open the fingers; a held cylinder falls into the box or holder below, else onto the table."""
        with self.lock:
            self.closed = False
            if self.held is None:
                return
            r2, h = self.twin._release
            below = [o for o in self.scenario.objects if o.kind in ("box", "holder") and o.name not in self.absent
                     and self.tcp[2] <= h and _near((*o.position, 0.0), self.tcp, r2)]
            x, y = below[0].position if below else self.tcp[:2]
            self.where[self.held] = (x, y, 0.0)
            self.held = None

    # --- sensors ------------------------------------------------------------------------------
    def digital_inputs(self) -> int:
        """Bit ``inputs[b]`` is set while the tool holds button ``b`` down (the twin's press geometry)."""
        with self.lock:
            r2, h = self.twin._press
            bits = 0
            for b, k in self.inputs.items():
                if b not in self.absent and self.tcp[2] <= h and _near(self.where[b], self.tcp, r2):
                    bits |= 1 << k
            return bits

    def lit(self) -> frozenset[str]:
        return frozenset(b for b, k in self.lights.items() if self.digital_outputs >> k & 1)

    def positions(self) -> dict[str, list[float] | None]:
        """What a perfect camera reports: every object's position, None for an absent one."""
        with self.lock:
            return {name: None if name in self.absent else list(p) for name, p in self.where.items()}

    def frame(self) -> NDArray[np.uint8]:
        """The twin's 64x64 top view of the current table (lights from the digital outputs)."""
        with self.lock:
            homes = {o.name: o.position for o in self.scenario.objects if o.kind in ("box", "holder")}
            placed = frozenset((c, box) for c in self.twin.contract.cylinders if c != self.held
                               for box, xy in homes.items() if box in self.twin.contract.boxes
                               and math.dist(self.where[c][:2], xy) < 1e-9)
            return self.twin.scene.renderer.frame(WorldState(self.lit(), self.held, placed), self.absent)


def _near(obj: tuple[float, ...], tcp: tuple[float, ...], r2: float) -> bool:
    return (obj[0] - tcp[0]) ** 2 + (obj[1] - tcp[1]) ** 2 <= r2
