"""Top-view camera frames drawn in numpy (SPEC §3: objects only, the arm is never drawn).

A frame depends only on the discrete state of the scene (what is lit, held, placed, absent), so a
:class:`TopView` draws each distinct frame once and caches it: stepping costs no drawing at all.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..scenarios import ObjectSpec
from ..scenarios.world import WorldState

__all__ = ["TopCamera", "TopView", "COLORS", "MIN_CONTRAST", "draw_scene"]

Frame = NDArray[np.uint8]

COLORS = {
    "orange": (230, 120, 20), "green": (30, 170, 60), "blue": (40, 80, 220), "red": (210, 25, 25),
    "purple": (140, 50, 170), "cyan": (20, 180, 200), "yellow": (220, 200, 30), "white": (235, 235, 235),
    "gray": (128, 128, 128), "black": (20, 20, 20), "brown": (120, 80, 40), "pink": (230, 110, 170),
}
_HOLDER = (60, 60, 60)
_BOX_RIM, _BOX_FLOOR = (110, 72, 36), (165, 120, 70)


class TopCamera:
    """Maps plane coordinates to the pixels of an ``(size, size, 3)`` frame, far side at the top row.

    Parameters
    ----------
    x, y
        The ``(low, high)`` extent of the plane that the frame covers.
    size
        Frame height and width in pixels.
    min_radius
        Smallest drawn radius in pixels, so that tiny objects stay visible on coarse frames.
    """

    def __init__(self, x: tuple[float, float], y: tuple[float, float], size: int, min_radius: float = 0.0):
        self.size = size
        self.min_radius = min_radius
        self._sx = size / (x[1] - x[0])
        self._sy = size / (y[1] - y[0])
        self._x0, self._y1 = x[0], y[1]
        centres = np.arange(size) + 0.5
        self._cols, self._rows = np.meshgrid(centres, centres)

    def pixel(self, x: float, y: float) -> tuple[float, float]:
        """(column, row) of a plane point."""
        return (x - self._x0) * self._sx, (self._y1 - y) * self._sy

    def disk(self, x: float, y: float, radius: float) -> NDArray[np.bool_]:
        """Pixels inside a disk (an ellipse when the two axes have different scales)."""
        col, row = self.pixel(x, y)
        rx = max(radius * self._sx, self.min_radius)
        ry = max(radius * self._sy, self.min_radius)
        return ((self._cols - col) / rx) ** 2 + ((self._rows - row) / ry) ** 2 <= 1.0

    def square(self, x: float, y: float, half: float) -> NDArray[np.bool_]:
        """Pixels inside an axis-aligned square of half side ``half``."""
        col, row = self.pixel(x, y)
        return (np.abs(self._cols - col) <= half * self._sx) & (np.abs(self._rows - row) <= half * self._sy)


MIN_CONTRAST = 50
"""Smallest change, on the channel that changes most, between a button's or ball's unlit and lit colour: a
goal must show in the frame (goal discovery's default ``pixel_threshold`` is 40)."""


def _lit_color(name: str, lit: bool, background: tuple[int, int, int], alpha_off: float) -> NDArray[np.uint8]:
    base = np.array(COLORS.get(name, COLORS["gray"]), dtype=np.float64)
    off = (alpha_off * base + (1.0 - alpha_off) * np.array(background)).round()
    if not lit:
        return off.astype(np.uint8)
    # Lit: the colour brightened towards white, so the change is large on every channel; a pale colour on a
    # pale background (pink, grey or white on the plane) would hardly change, so it is darkened instead.
    bright = (0.55 * base + 0.45 * 255.0).round()
    color = bright if np.abs(bright - off).max() >= MIN_CONTRAST else (0.55 * base).round()
    return color.astype(np.uint8)


def draw_scene(camera: TopCamera, objects: tuple[ObjectSpec, ...], state: WorldState,
               absent: frozenset[str], background: tuple[int, int, int], alpha_off: float = 0.55) -> Frame:
    """Draw the frame of a discrete scene state.

    Buttons and balls are drawn dark (off) or bright (lit); a held cylinder is hidden (the arm covers
    it); a placed cylinder is drawn in its box.
    """
    frame = np.empty((camera.size, camera.size, 3), dtype=np.uint8)
    frame[:] = background
    present = [o for o in objects if o.name not in absent]
    where = {cyl: box for cyl, box in state.placed}
    order = {"holder": 0, "box": 1, "button": 2, "ball": 2, "cylinder": 3}
    for obj in sorted(present, key=lambda o: order[o.kind]):
        x, y = obj.position
        if obj.kind == "holder":
            frame[camera.disk(x, y, obj.size)] = _HOLDER
        elif obj.kind == "box":
            shape = camera.square if obj.shape == "square" else camera.disk
            frame[shape(x, y, obj.size)] = _BOX_RIM
            frame[shape(x, y, obj.size * 0.7)] = _BOX_FLOOR
        elif obj.kind in ("button", "ball"):
            frame[camera.disk(x, y, obj.size)] = _lit_color(obj.color, obj.name in state.lit, background, alpha_off)
        elif state.held != obj.name:
            box = where.get(obj.name)
            if box is not None:
                if box in absent:
                    continue
                x, y = next(o.position for o in objects if o.name == box)
            frame[camera.disk(x, y, obj.size)] = COLORS.get(obj.color, COLORS["red"])
    frame.flags.writeable = False
    return frame


class TopView:
    """The numpy renderer of a :class:`~hgrail.envs.scene.Scene`: each distinct frame drawn once, then cached.

    Parameters
    ----------
    camera
        The top camera that draws frames.
    objects
        The scenario's objects.
    background
        RGB colour of the table (or plane).
    alpha_off
        Opacity of an unlit button's colour over the background.
    """

    def __init__(self, camera: TopCamera, objects: tuple[ObjectSpec, ...], background: tuple[int, int, int],
                 alpha_off: float = 0.55) -> None:
        self.camera, self.objects, self.background, self.alpha_off = camera, objects, background, alpha_off
        self._frames: dict[tuple[WorldState, frozenset[str]], Frame] = {}

    def frame(self, state: WorldState, absent: frozenset[str]) -> Frame:
        """The (read-only) frame of ``state`` with the ``absent`` objects off the table."""
        key = (state, absent)
        if key not in self._frames:
            self._frames[key] = draw_scene(self.camera, self.objects, state, absent, self.background, self.alpha_off)
        return self._frames[key]
