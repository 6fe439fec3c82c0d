"""Scripted test policies for the hgrail environments (a test helper, not a test file).

These helpers read the env's geometry (object positions, the end effector), which the agent must never
do: they exist only so that tests can drive the world to a known discrete state.

Both helpers return the goal names of the ``info["events"]`` seen, in order, and can record every
``(obs, info)`` pair of the steps they take in ``record``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np

__all__ = ["TARGET_HEIGHT", "SAFE_HEIGHT", "tabletop_do", "tabletop_move_to", "reach_ball", "reach_steer_to",
           "flat_events", "low_actions"]

# Height at which the end effector acts on an object of each kind, safely below the thresholds of
# SPEC §4.1 (press z <= 0.02, grasp z <= 0.03, release over a box z <= 0.10).
TARGET_HEIGHT = {"button": 0.01, "cylinder": 0.015, "box": 0.06, "holder": 0.06}
SAFE_HEIGHT = 0.20  # above every contact height: moving up here never touches anything
_EPS = 1e-7


def low_actions(n: int, seed: int) -> list[np.ndarray]:
    """Random tabletop actions that keep the arm low, so that contacts (and events) happen."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        a = rng.uniform(-1.0, 1.0, size=3)
        a[2] = rng.uniform(-1.0, 0.3)
        out.append(a.astype(np.float32))
    return out


def flat_events(infos: list[dict[str, Any]]) -> list[str]:
    """Concatenate the ``info["events"]`` of a list of infos."""
    return [name for info in infos for name in info["events"]]


def _step(env: Any, action: np.ndarray, record: list | None) -> dict[str, Any]:
    obs, _reward, terminated, truncated, info = env.step(action.astype(np.float32))
    assert not terminated and not truncated
    if record is not None:
        record.append((obs, info))
    return info


def _toward(env: Any, target: tuple[float, float, float]) -> np.ndarray:
    """The action that moves the end effector straight to ``target`` (or max_move towards it)."""
    delta = (np.asarray(target, dtype=np.float64) - np.asarray(env.ee, dtype=np.float64)) / env.max_move
    norm = float(np.linalg.norm(delta))
    return delta / norm if norm > 1.0 else delta


def _waypoints(env: Any, xy: tuple[float, float], height: float) -> Iterator[tuple[float, float, float]]:
    x, y, z = env.ee
    tolerance = getattr(env, "position_tolerance", _EPS)
    if abs(x - xy[0]) > tolerance or abs(y - xy[1]) > tolerance:
        yield (x, y, max(z, SAFE_HEIGHT))  # rise first, so that no other object is touched on the way
        yield (xy[0], xy[1], max(z, SAFE_HEIGHT))
    yield (xy[0], xy[1], height)


def tabletop_move_to(env: Any, xy: tuple[float, float], height: float, *, record: list | None = None,
                     max_steps: int = 200) -> list[str]:
    """Rise to a safe height, fly above ``xy``, descend to ``height``; return the goal events seen."""
    events: list[str] = []
    steps = 0
    tolerance = getattr(env, "position_tolerance", _EPS)  # a physics env gets within a few mm, not exactly
    for point in _waypoints(env, xy, height):
        while max(abs(a - b) for a, b in zip(env.ee, point)) > tolerance:
            events += _step(env, _toward(env, point), record)["events"]
            steps += 1
            if steps > max_steps:
                raise AssertionError(f"scripted policy did not reach {point} from {env.ee}")
    # One more still step at the target: contacts are checked after every step, moving or not.
    events += _step(env, np.zeros(3), record)["events"]
    return events


def tabletop_do(env: Any, name: str, *, height: float | None = None, record: list | None = None) -> list[str]:
    """Act on object ``name`` of a TabletopEnv (unwrapped): press a button, grasp a cylinder (at its home
    position) or release over a box; return the names in the ``info["events"]`` seen on the way."""
    obj = env.scenario.object(name)
    z = TARGET_HEIGHT[obj.kind] if height is None else height
    return tabletop_move_to(env, obj.position, z, record=record)


# --- Reach2D ----------------------------------------------------------------------------------
_LOW_LANE = 250.0  # plane y far below every ICDL-2022 ball (y >= 600, radius 40, touch radius 50)


def _heading_action(env: Any, target: tuple[float, float]) -> np.ndarray:
    desired = math.degrees(math.atan2(target[1] - env.ee[1], target[0] - env.ee[0]))
    change = (desired - env.heading + 180.0) % 360.0 - 180.0
    return np.array([min(max(change / env.max_turn, -1.0), 1.0)])


def reach_steer_to(env: Any, target: tuple[float, float], radius: float = 50.0, *, record: list | None = None,
                   max_steps: int = 400) -> list[str]:
    """Steer the heading toward ``target`` until the end effector is within ``radius`` of it."""
    events: list[str] = []
    for _ in range(max_steps):
        if math.dist(env.ee, target) < radius:
            return events
        events += _step(env, _heading_action(env, target), record)["events"]
    raise AssertionError(f"could not steer to {target} from {env.ee}")


def reach_ball(env: Any, name: str, *, record: list | None = None) -> list[str]:
    """Steer a Reach2DEnv (unwrapped) to ball ``name`` until within 50 units of it; return the events.

    The route goes down to a low lane, along it under the ball, then straight up, so that no other
    ball is touched on the way.
    """
    bx, by = env.scenario.object(name).position
    events: list[str] = []
    if math.dist(env.ee, (bx, by)) >= 50.0:
        events += reach_steer_to(env, (env.ee[0], _LOW_LANE), record=record)
        events += reach_steer_to(env, (bx, _LOW_LANE), record=record)
    events += reach_steer_to(env, (bx, by), record=record)
    return events
