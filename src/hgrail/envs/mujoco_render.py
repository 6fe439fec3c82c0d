"""The frames of ``hgrail/UR5eTabletop-v0``: the agent's camera, and pictures for people (``hgrail render``).

The agent's camera (:class:`AgentCamera`) is a fixed orthographic top camera, 64x64, rendered offscreen
(EGL) with only geom group 0 (the scene's objects: the robot is hidden, a held cylinder moves to group 1
and is hidden too), without shadows, reflections, skybox or MSAA. The frame is a pure function of what it
shows (button caps' heights, colours, cylinders' poses, quantised to 1 mm and 0.001), so frames are cached
by that key and a step renders only when something visible moved: exact (the key holds everything the
frame depends on).

For people: scene PNGs and short GIF and MP4 clips. The clip shows one epoch of a scripted tour: the arm
acts on the object of every goal the phase allows now, in scenario order, until nothing more can be
reached (the agent's own top view beside a perspective view with the robot). The tour reads the env's
geometry, as a person would; the agent never can.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from ..scenarios import Scenario
from ..scenarios.world import WorldState
from .mujoco_scene import SceneModel

__all__ = ["AgentCamera", "fast_flags", "make_render_env", "save_scene", "save_clip", "save_mp4", "tour"]

_RENDER_QUANT = (1e-3, 1e-3)  # metres, quaternion units
_CACHE = 4096  # frames kept; the cache starts again when full
_SAFE = 0.20  # above every object: flying here touches nothing
_ACT_HEIGHT = {"press": 0.01, "grab": 0.015, "place": 0.06}  # fingertip height per verb (as tests/scripted.py)


class AgentCamera:
    """The agent's top view of the objects (see the module docstring), rendered from a scratch MjData that
    holds only what the frame shows (quantised), and cached by it.

    Parameters
    ----------
    mj
        The ``mujoco`` module.
    sm
        The compiled scene.
    buttons, cylinders
        The scenario's buttons and cylinders, in scenario order.
    size
        Height and width of the frame in pixels.
    """

    def __init__(self, mj: Any, sm: SceneModel, buttons: list[str], cylinders: list[str], size: int) -> None:
        self.mj, self.sm, self.buttons, self.cylinders = mj, sm, buttons, cylinders
        self.renderer = mj.Renderer(sm.model, size, size)
        fast_flags(mj, self.renderer)
        self.option = mj.MjvOption()
        self.option.geomgroup[:] = [1, 0, 0, 0, 0, 0]
        self.data = mj.MjData(sm.model)
        self.cache: dict[tuple, NDArray[np.uint8]] = {}

    def key(self, data: Any, state: WorldState, absent: frozenset[str]) -> tuple:
        """What the frame of ``data`` shows: cap heights and free cylinders' poses (quantised), lights, absences."""
        qb, qq = _RENDER_QUANT
        caps = tuple(round(float(data.qpos[self.sm.button_qpos[b]]) / qb) for b in self.buttons)
        cyl = []
        for c in self.cylinders:
            if state.held == c:
                cyl.append(None)
                continue
            q = data.qpos[self.sm.cylinder_qpos[c]:self.sm.cylinder_qpos[c] + 7]
            cyl.append(tuple(round(float(v) / qb) for v in q[:3]) + tuple(round(float(v) / qq) for v in q[3:]))
        return (caps, tuple(cyl), state.lit, absent)

    def frame(self, data: Any, state: WorldState, absent: frozenset[str]) -> NDArray[np.uint8]:
        """The (read-only) frame of the simulation ``data`` in scene ``state``."""
        key = self.key(data, state, absent)
        hit = self.cache.get(key)
        if hit is not None:
            return hit
        d, mj = self.data, self.mj
        qb, qq = _RENDER_QUANT
        caps, cyls = key[0], key[1]
        for b, v in zip(self.buttons, caps):
            d.qpos[self.sm.button_qpos[b]] = v * qb
        for c, v in zip(self.cylinders, cyls):
            if v is not None:
                adr = self.sm.cylinder_qpos[c]
                d.qpos[adr:adr + 3] = np.array(v[:3]) * qb
                d.qpos[adr + 3:adr + 7] = np.array(v[3:]) * qq
        mj.mj_kinematics(self.sm.model, d)
        mj.mj_camlight(self.sm.model, d)
        self.renderer.update_scene(d, camera="top", scene_option=self.option)
        frame = self.renderer.render().copy()
        frame.flags.writeable = False
        if len(self.cache) >= _CACHE:
            self.cache.clear()
        self.cache[key] = frame
        return frame

    def close(self) -> None:
        self.renderer.close()


def fast_flags(mj: Any, renderer: Any) -> None:
    """Shadows, reflections and skybox off: 10-30x faster on llvmpipe (feasibility §2)."""
    for flag in (mj.mjtRndFlag.mjRND_SHADOW, mj.mjtRndFlag.mjRND_REFLECTION, mj.mjtRndFlag.mjRND_SKYBOX):
        renderer.scene.flags[flag] = False


def make_render_env(scenario: Scenario, phase: int, seed: int) -> Any:
    """The MuJoCo env of ``scenario`` in ``phase``, after a full reset with ``seed``."""
    from . import ENV_IDS  # the registered id: the env module imports this one, not the other way round

    env = gym.make(ENV_IDS["mujoco"][0], scenario=scenario, disable_env_checker=True).unwrapped
    env.reset(seed=seed)
    if phase:
        env.set_phase(phase)
        env.reset()
    return env


def _image_module() -> Any:
    try:
        from PIL import Image
    except ImportError:
        raise RuntimeError('saving pictures needs Pillow; install the extra: pip install "hgrail[images]"') from None
    return Image


def save_scene(env: Any, out: Path, view: str, scale: int = 8) -> Path:
    """Write the ``top`` agent frame (upscaled ``scale`` times, nearest) or the 640x480 ``perspective``."""
    Image = _image_module()
    if view == "top":
        frame = env.scene.clean_frame
        image = Image.fromarray(frame).resize((frame.shape[1] * scale, frame.shape[0] * scale), Image.NEAREST)
    else:
        image = Image.fromarray(env.render_view("perspective", 640, 480))
    image.save(out)
    return out


def _move(env: Any, point: tuple[float, float, float], frames: list, max_steps: int = 30) -> list[str]:
    events: list[str] = []
    for _ in range(max_steps):
        delta = (np.asarray(point) - np.asarray(env.ee)) / env.max_move
        if float(np.abs(delta).max()) * env.max_move < env.position_tolerance:
            break
        norm = float(np.linalg.norm(delta))
        action = delta / norm if norm > 1.0 else delta
        info = env.step(action.astype(np.float32))[4]
        events += info["events"]
        frames.append(_composite(env))
    return events


def _act(env: Any, event: tuple[str, ...], frames: list) -> list[str]:
    """Fly over the event's object (the box for a placement), go down to act, come back up."""
    x, y = env.scenario.object(event[-1]).position
    events = _move(env, (*env.ee[:2], max(env.ee[2], _SAFE)), frames)
    events += _move(env, (x, y, _SAFE), frames)
    events += _move(env, (x, y, _ACT_HEIGHT[event[0]]), frames)
    events += _move(env, (x, y, _SAFE), frames)
    return events


def tour(env: Any, frames: list, max_acts: int = 12) -> list[str]:
    """Act on every goal the phase allows, in scenario order, until none is left; return the events."""
    events: list[str] = []
    for _ in range(max_acts):
        flags = env.scene.flag_map
        todo = [g.event for g in env.scenario.goals
                if not flags[g.name] and env.scenario.goal_present(g, env.scene.phase) and env.scene.allows(g.event)
                and (g.event[0] != "place" or env.scene.state.held == g.event[1])]
        if not todo:
            break
        events += _act(env, todo[0], frames)
    return events


def _composite(env: Any, height: int = 192) -> NDArray[np.uint8]:
    """The agent's 64x64 top view (nearest, upscaled) beside a perspective view with the robot."""
    frame = env.scene.clean_frame
    top = np.repeat(np.repeat(frame, height // frame.shape[0], axis=0), height // frame.shape[1], axis=1)
    view = env.render_view("perspective", height * 4 // 3, height)
    return np.concatenate([top, view], axis=1)


def save_clip(env: Any, out: Path, fps: int = 8) -> tuple[list[Path], list[str], int]:
    """Write one scripted epoch (see :func:`tour`) as ``out`` with the suffix ``.gif``, and as ``.mp4``
    when imageio-ffmpeg is installed; return the paths written, the events and the frame count."""
    Image = _image_module()
    frames = [_composite(env)]
    events = tour(env, frames)
    gif = out.with_suffix(".gif")
    images = [Image.fromarray(f).quantize(colors=64, method=Image.Quantize.MEDIANCUT) for f in frames[::2]]
    images[0].save(gif, save_all=True, append_images=images[1:], duration=int(2000 / fps), loop=0, optimize=True)
    written = [gif]
    if _has_ffmpeg():
        written.append(save_mp4(frames, out.with_suffix(".mp4"), fps=2 * fps))  # every frame: the GIF keeps half
    return written, events, len(frames)


def _has_ffmpeg() -> bool:
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return False
    return True


def save_mp4(frames: list[NDArray[np.uint8]], out: Path, fps: int = 16) -> Path:
    """Write RGB frames ``(H, W, 3)`` as an H.264 MP4 with the ffmpeg that imageio-ffmpeg ships (nothing is
    downloaded); yuv420p, so that browsers and phones play it."""
    import imageio_ffmpeg

    height, width = frames[0].shape[:2]
    tmp = out.with_name(out.stem + ".tmp.mp4")  # a half-written clip never takes the final name
    writer = imageio_ffmpeg.write_frames(str(tmp), (width, height), fps=fps, codec="libx264", pix_fmt_in="rgb24",
                                         pix_fmt_out="yuv420p", macro_block_size=2, ffmpeg_log_level="error")
    writer.send(None)  # start the ffmpeg process
    try:
        for frame in frames:
            writer.send(np.ascontiguousarray(frame, dtype=np.uint8))
    finally:
        writer.close()
    tmp.replace(out)
    return out
