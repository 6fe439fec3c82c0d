"""The MuJoCo tabletop with ArUco markers on its objects and on the table, seen by a pinhole camera: marker
perception (:mod:`hgrail.robot.markers`) tested and measured offline, on frames of a known world.

The camera stands across the table from the robot, looking down at the workspace at an angle, as a lab's
camera on a tripod would; the robot is in view (and in the way of some markers when it moves). Each object's
marker lies on its top face; the base marker lies flat on the table at ``BASE_AT``, its printed top edge
facing +y. A card (a mocap plate) can be held over any marker to hide it.
"""

from __future__ import annotations

import math
import os

import numpy as np

from ..scenarios import load_scenario
from . import mujoco_scene as ms

__all__ = ["MarkerWorld", "SIZE", "BASE_SIZE", "BASE_ID", "BASE_AT", "EYE"]

os.environ.setdefault("MUJOCO_GL", "egl")

SIZE, BASE_SIZE = 0.04, 0.10  # marker sides (black square), metres
BASE_ID, BASE_AT = 0, (0.0, 0.22, 0.0)
WIDTH, HEIGHT, FOVY = 960, 720, 50.0
EYE, LOOK = np.array([0.0, 1.25, 1.05]), np.array([0.0, 0.52, 0.0])  # across the table, facing the robot
_TOP = {"button": ms.BUTTON_CAP_HALF, "holder": ms.HOLDER_TOP, "box": ms.BOX_FLOOR,
        "cylinder": ms.CYLINDER_HALF}  # an object's top face in its body frame


def _marker_image(marker: int, px: int = 12) -> np.ndarray:
    """The marker with a white margin of one module, ``px`` pixels a module, RGB."""
    import cv2

    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    img = cv2.copyMakeBorder(cv2.aruco.generateImageMarker(d, marker, 6 * px), px, px, px, px,
                             cv2.BORDER_CONSTANT, value=255)
    return np.repeat(img[:, :, None], 3, axis=2)


class MarkerWorld:
    """The MuJoCo tabletop with a marker on every object, one on the table, a camera and a card that can
    hide a marker."""

    def __init__(self, scenario: str = "rldm2025-tabletop-mujoco") -> None:
        mujoco = ms.import_mujoco()

        self.mj, self.scenario = mujoco, load_scenario(scenario)
        self.ids = {o.name: k + 1 for k, o in enumerate(self.scenario.objects)}
        self.sm = ms.build_scene(self.scenario, decorate=self._decorate)
        self.model, self.data = self.sm.model, mujoco.MjData(self.sm.model)
        mujoco.mj_forward(self.model, self.data)
        self.renderer = mujoco.Renderer(self.model, HEIGHT, WIDTH)
        self.card = int(self.model.body_mocapid[self.model.body("card").id])

    def _plate(self, spec, body, name: str, marker: int, size: float, at: tuple[float, float, float]) -> None:
        mj = self.mj
        img = _marker_image(marker)
        tex = spec.add_texture(name=f"{name}/tex", type=mj.mjtTexture.mjTEXTURE_2D, width=img.shape[1],
                               height=img.shape[0], nchannel=3)
        tex.data = img.tobytes()
        mat = spec.add_material(name=f"{name}/mat")
        mat.textures[mj.mjtTextureRole.mjTEXROLE_RGB] = f"{name}/tex"
        half = size / 2 * 8 / 6  # the black square is 6 of the plate's 8 modules
        body.add_geom(type=mj.mjtGeom.mjGEOM_BOX, size=[half, half, 0.0005], pos=[at[0], at[1], at[2] + 0.0005],
                      material=f"{name}/mat", contype=0, conaffinity=0)

    def _decorate(self, spec, mj) -> None:
        for o in self.scenario.objects:
            self._plate(spec, spec.body(o.name), o.name, self.ids[o.name], SIZE, (0.0, 0.0, _TOP[o.kind]))
        self._plate(spec, spec.worldbody, "base", BASE_ID, BASE_SIZE, BASE_AT)
        card = spec.worldbody.add_body(name="card", mocap=True, pos=[0, 0, -3])
        card.add_geom(type=mj.mjtGeom.mjGEOM_BOX, size=[0.04, 0.04, 0.001], rgba=[0.9, 0.9, 0.9, 1],
                      contype=0, conaffinity=0)
        spec.visual.global_.offwidth, spec.visual.global_.offheight = WIDTH, HEIGHT
        forward = (LOOK - EYE) / np.linalg.norm(LOOK - EYE)
        right = np.cross(forward, [0, 0, 1])
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        spec.worldbody.add_camera(name="lab", pos=EYE.tolist(), xyaxes=[*right, *up], fovy=FOVY)

    @property
    def K(self) -> np.ndarray:
        """A pinhole camera matrix from the MuJoCo camera's vertical field of view."""
        f = HEIGHT / 2 / math.tan(math.radians(FOVY) / 2)
        # OpenCV puts pixel centres at integers, MuJoCo's optical axis through the image's middle: (W - 1) / 2
        return np.array([[f, 0, (WIDTH - 1) / 2], [0, f, (HEIGHT - 1) / 2], [0, 0, 1]])

    def height(self, name: str) -> float:
        """The height of an object's marker above the table, where the object stands now."""
        body_z = float(self.data.xpos[self.sm.body[name]][2])
        return body_z + _TOP[self.scenario.object(name).kind] + 0.001

    def put_cylinder(self, name: str, x: float, y: float) -> None:
        adr = self.sm.cylinder_qpos[name]
        self.data.qpos[adr:adr + 7] = [x, y, ms.CYLINDER_HALF, 1, 0, 0, 0]
        self.mj.mj_forward(self.model, self.data)

    def hide(self, name: str | None) -> None:
        """Hold the card 2 cm over an object's marker (None: put it away)."""
        pos = [0, 0, -3] if name is None else [*self.data.xpos[self.sm.body[name]][:2], self.height(name) + 0.02]
        self.data.mocap_pos[self.card] = pos
        self.mj.mj_forward(self.model, self.data)

    def image(self) -> np.ndarray:
        self.renderer.update_scene(self.data, camera="lab")
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()
