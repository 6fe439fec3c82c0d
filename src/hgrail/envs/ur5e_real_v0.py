"""``hgrail/UR5eReal-v0``: the tabletop on a real UR5e with a Robotiq 2F-85 (or on ``hgrail robot simulate``).

The twin (:class:`~hgrail.envs.tabletop_v0.TabletopEnv`) is the base class: the tabletop contract
(:mod:`hgrail.envs.contract`: spaces, action rule, perception encoding, unclipped as in the twin) and the
contact geometry are the twin's; only where the numbers come from changes. The end effector is the
controller's TCP position; a press is a button's digital input; a grab closes the gripper and counts when
it reports "object detected"; a place opens it over a box; object positions come from the camera's
markers (a hidden marker: presence 0, its row the sentinel 0); the lit bits are the light outputs the
controller reports; the frame is the camera image, downsampled (the scene has no renderer). The
scenario's rules decide, as in the twin, which contact is an event: the gripper is only closed or opened
when that contact would change the scene.

Resets and snapshots are physical: a full reset (or restoring a snapshot) puts the cylinders where the
scene says, by a scripted pick-and-place or by the operator (robot file ``reset.mode``).
"""

from __future__ import annotations

import math
import sys
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from ..robot.link import RobotError, SimCamera, URLink
from ..robot.markers import MarkerCamera, open_camera
from ..robot.robot_file import RobotFile, load_robot
from ..scenarios import Scenario
from ..scenarios.world import Contact, WorldState
from .rendering import TopView
from .scene import check_action, is_partial_reset
from .tabletop_v0 import TabletopEnv

__all__ = ["UR5eRealEnv"]


class UR5eRealEnv(TabletopEnv):
    """The H-GRAIL tabletop on a UR5e cell described by a robot file.

    Parameters
    ----------
    scenario
        A tabletop scenario (name, path or loaded).
    robot
        Path of the robot file, or a loaded :class:`~hgrail.robot.robot_file.RobotFile`.
    image_size, image_noise, render_mode, **geometry
        As :class:`~hgrail.envs.tabletop_v0.TabletopEnv`.
    """

    def __init__(self, scenario: str | Scenario = "rldm2025-tabletop", *, robot: str | RobotFile,
                 **kwargs: Any) -> None:
        super().__init__(scenario, **kwargs)
        self.robot = robot if isinstance(robot, RobotFile) else load_robot(robot, self.scenario)
        self.link = URLink(self.robot)
        try:
            self.camera = self._open_camera()
        except RobotError:
            self.link.close()
            raise
        self._image_size = self.observation_space["image"].shape[0]
        self._home_xyz = {n: (*xy, 0.0) for n, xy in self._home.items()}
        self._sense()

    def _renderer(self, size: int) -> TopView | None:
        return None  # the frames are the camera's

    def _open_camera(self) -> SimCamera | MarkerCamera:
        return SimCamera(self.robot) if self.robot.simulated else open_camera(self.robot)

    # --- Gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """As the twin: a full reset puts the objects back; both move the tool to a random start point."""
        gym.Env.reset(self, seed=seed)
        if not is_partial_reset(options):
            self.scene.reset()
            self._arrange(self.scene.state)
        xy = self.np_random.uniform(self.contract.low[:2], self.contract.high[:2])
        self._travel((float(xy[0]), float(xy[1]), self.start_height))
        self._sense()
        return self._observation(), self.scene.info(())

    def step(self, action: NDArray[np.float32]):
        """The twin's displacement, executed and waited for; then what the sensors say happened."""
        a, norm = check_action(action)
        if norm > 1e-12:
            self.link.move(self.contract.target(self.ee, a, norm, self.max_move))
        self._sense()
        events = self._act(self._contacts())
        if events:
            self._sense()
        return self._observation(), 0.0, False, False, self.scene.info(events)

    def set_phase(self, index: int) -> None:
        """Apply phase ``index``: objects that leave the scenario leave the table (operator's hands)."""
        held = self.scene.state.held
        self.scene.set_phase(index)
        if held is not None and self.scene.state.held is None:
            self.link.gripper.open_fingers()
        self._operator("SET ABSENT " + ",".join(sorted(self.scene.absent)),
                       f"phase {index}: the table must hold every object except "
                       f"{', '.join(sorted(self.scene.absent)) or 'none'}")
        self._show_lights()
        self._sense()

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a :meth:`get_state` snapshot: the scene, then the cell made to match it."""
        self.scene.set_state(state["scene"])
        self.np_random.bit_generator.state = state["rng"]
        self._arrange(self.scene.state)
        self._travel(tuple(float(v) for v in state["ee"]))
        self._sense()

    def close(self) -> None:
        self.link.close()
        self.camera.close()

    # --- sensing ------------------------------------------------------------------------------
    def _sense(self) -> None:
        """Read the cell: TCP, digital inputs and outputs, object positions; refresh the encoding."""
        self.ee = self.link.tcp()
        self._inputs = self.link.inputs()
        self._seen = self.camera.objects()
        TabletopEnv._sync(self)  # the twin's encoding from the scene (held, phase presence, scales)
        names = self.contract.names
        present = self._tail[:len(names)]
        for i, name in enumerate(names):
            p = self._seen.get(name)
            if name == self.scene.state.held:  # at the tool (its row is the sentinel), whether seen or not
                continue
            if p is None:  # hidden or gone: presence 0 and the sentinel, never a stale position
                present[i], self._scale[i] = 0.0, 0.0
            else:
                self._obj_pos[i] = p
        outputs = self.link.outputs()
        lit = [float(outputs >> self.robot.button_lights[b] & 1) for b in self.contract.buttons]
        self._tail[len(names):len(names) + len(lit)] = lit

    def _observation(self) -> dict[str, NDArray[Any]]:
        self.scene.clean_frame = self.camera.frame(self._image_size)  # the twin's encoding and noise on it
        return super()._observation()

    def _contacts(self) -> list[Contact]:
        """The twin's contacts, from the sensors: presses from the digital inputs, grab and place from
        the TCP and the perceived positions with the twin's radii and heights."""
        x, y, z = self.ee
        held = self.scene.state.held
        inputs = self.robot.button_inputs
        out: list[Contact] = [("press", b) for b in self.contract.buttons if self._inputs >> inputs[b] & 1]
        r2, h = self._grasp if held is None else self._release
        if z <= h:
            near = [n for n in (self.contract.cylinders if held is None else self.contract.boxes)
                    if self._seen.get(n) is not None and _near(self._seen[n], x, y, r2)]
            out += [("grab", c) for c in near] if held is None else [("place", held, box) for box in near]
        return out

    def _act(self, contacts: list[Contact]) -> tuple[str, ...]:
        """Carry out the first contact that the scene's rules let change the state; return its events."""
        contact = next((c for c in contacts if self.scene.allows(c)), None)
        if contact is None:
            return ()
        if contact[0] == "grab" and not self.link.gripper.close_fingers():
            self.link.gripper.open_fingers()  # missed: nothing in the fingers, nothing happened
            return ()
        if contact[0] == "place":
            self.link.gripper.open_fingers()
        events = self.scene.touch([contact])
        self._show_lights()
        return events

    # --- the cell made to match the scene -------------------------------------------------------
    def _show_lights(self) -> None:
        """Light the lit buttons; wait until the controller reports the outputs switched."""
        self.link.set_lights({self.robot.button_lights[b]: b in self.scene.state.lit for b in self.contract.buttons})

    def _travel(self, xyz: tuple[float, ...]) -> None:
        """Go to ``xyz`` over the objects: up to the start height, across, down."""
        if math.dist(self.link.tcp(), xyz) < 1e-9:
            return
        up = max(self.start_height, xyz[2])
        x, y, z = self.link.tcp()
        for point in ((x, y, up), (xyz[0], xyz[1], up), xyz):
            self.link.move(point)

    def _arrange(self, state: WorldState) -> None:
        """Put every present cylinder where ``state`` says (holder, box or gripper); lights as ``state``."""
        self._show_lights()
        self._sense()
        holding = self._holding()
        want = {c: self._target(c, state) for c in self.contract.cylinders if c not in self.scene.absent}
        for c in sorted(want, key=lambda c: want[c] is None):  # the one that stays in the gripper goes last
            have = None if c == holding else self._seen.get(c)
            if have is None and c != holding:
                raise RobotError(f"{c} is not in view, so the cell cannot be reset; put it back by hand and resume")
            if (want[c] is None) == (have is None) and (have is None or math.dist(want[c][:2], have[:2]) < 0.005):
                continue
            if self.robot.reset == "operator":
                self._prompt(f"put {c} {'in the gripper' if want[c] is None else f'at {_xy(want[c])}'}")
                continue
            if have is not None:
                self._pick(have)
            if want[c] is not None:
                self._place(want[c])
        self._sense()

    def _target(self, cylinder: str, state: WorldState) -> tuple[float, float, float] | None:
        if state.held == cylinder:
            return None
        box = dict(state.placed).get(cylinder)
        return self._home_xyz[box if box is not None else cylinder]

    def _holding(self) -> str | None:
        """The cylinder in the fingers, if the gripper holds one: of the cylinders on the table, the one
        seen nearest the tool (in x, y: a camera sees it from above), or the one not seen at all."""
        present = [c for c in self.contract.cylinders if c not in self.scene.absent]
        if not present or not self.link.gripper.holding():
            return None
        return min(present, key=lambda c: 0.0 if self._seen.get(c) is None  # unseen: hidden by the fingers
                   else math.dist(self._seen[c][:2], self.ee[:2]))

    def _pick(self, at: tuple[float, ...]) -> None:
        self._travel((at[0], at[1], 0.5 * self._grasp[1]))
        if not self.link.gripper.close_fingers():
            raise RobotError(f"the scripted reset found no cylinder at {_xy(at)}; put it back by hand and resume")
        self._travel((at[0], at[1], self.start_height))

    def _place(self, at: tuple[float, ...]) -> None:
        self._travel((at[0], at[1], 0.5 * self._release[1]))
        self.link.gripper.open_fingers()
        self._travel((at[0], at[1], self.start_height))

    def _operator(self, command: str, instruction: str) -> None:
        """Something only hands can do: the simulator does it; on a real cell the operator is asked."""
        if self.robot.simulated:
            self.camera.operator(command)
        else:
            self._prompt(instruction)

    def _prompt(self, instruction: str) -> None:
        print(f"operator: {instruction}, then press Enter", file=sys.stderr, flush=True)
        if sys.stdin.readline() == "":
            raise RobotError("the operator prompt got no answer (stdin closed); run interactively, or use "
                             "reset.mode = \"scripted\"")


def _near(p: tuple[float, ...], x: float, y: float, r2: float) -> bool:
    return (p[0] - x) ** 2 + (p[1] - y) ** 2 <= r2


def _xy(p: tuple[float, ...]) -> str:
    return f"({p[0]:.3f}, {p[1]:.3f})"
