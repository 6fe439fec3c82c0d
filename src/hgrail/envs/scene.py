"""The discrete scene shared by the environments: world state, phase, goal flags and camera frames.

Each environment owns its geometry (where the end effector is, which object it touches) and hands the
touched objects to :meth:`Scene.touch`; the scene applies the scenario's rules and keeps the frame,
the ground-truth flags and the events of the step up to date. The frame comes from the scene's renderer
(the numpy :class:`~hgrail.envs.rendering.TopView`) or, without one, from the env (MuJoCo, a camera),
which sets :attr:`Scene.clean_frame` itself.
"""

from __future__ import annotations

import math
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..scenarios import Scenario, ScenarioError, load_scenario
from ..scenarios.world import START, Contact, WorldState
from .rendering import TopView

__all__ = ["Scene", "SceneEnvMixin", "resolve_scenario", "is_partial_reset"]


def resolve_scenario(scenario: str | Scenario, env: str) -> Scenario:
    """Load ``scenario`` (a name, a path or a :class:`Scenario`) and check that it targets ``env``."""
    loaded = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if loaded.env != env:
        raise ScenarioError(f"{loaded.source}: env: scenario is for env {loaded.env!r}, not {env!r}; "
                            f"use the matching environment")
    return loaded


def check_action(action: Any) -> tuple[NDArray[np.float64], float]:
    """The action as a float64 3-vector and its norm; a wrong shape or a non-finite value is a ValueError."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape != (3,):
        raise ValueError(f"action must have shape (3,), got {a.shape}")
    # Plain floats: on three numbers Python arithmetic is several times faster than numpy calls.
    ax, ay, az = a.tolist()
    norm = math.sqrt(ax * ax + ay * ay + az * az)
    if not math.isfinite(norm):
        raise ValueError(f"action must be finite, got {action!r}")
    return a, norm


def is_partial_reset(options: dict[str, Any] | None) -> bool:
    """Read the reset options of an env built on a :class:`Scene`: only ``partial`` exists."""
    options = options or {}
    unknown = set(options) - {"partial"}
    if unknown:
        raise ValueError(f"unknown reset option {sorted(unknown)[0]!r}; the only option is 'partial'")
    return bool(options.get("partial", False))


class SceneEnvMixin:
    """What every env built on a :class:`Scene` does the same way (needs ``scene``, ``render_mode``, ``_sync``)."""

    scene: Scene
    render_mode: str | None

    def render(self) -> NDArray[np.uint8] | None:
        """The noiseless camera frame (``render_mode="rgb_array"``)."""
        return self.scene.clean_frame.copy() if self.render_mode == "rgb_array" else None

    def set_phase(self, index: int) -> None:
        """Switch to phase ``index`` of the scenario's schedule (for the experiment driver only)."""
        self.scene.set_phase(index)
        self._sync()  # type: ignore[attr-defined]  # each env recomputes what depends on the scene


class Scene:
    """Discrete state of a scenario's objects, with its frame and ground-truth flags.

    Parameters
    ----------
    scenario
        A validated scenario.
    renderer
        Draws the frame of each discrete state; ``None`` when the env gives the frames (MuJoCo, a
        camera: it sets :attr:`clean_frame` itself).
    """

    def __init__(self, scenario: Scenario, renderer: TopView | None = None) -> None:
        self.scenario = scenario
        self.renderer = renderer
        self.rules = scenario.world_rules()
        self.clean_frame: NDArray[np.uint8] | None = None  #: the noiseless frame of now
        self.phase = 0
        self._phase_rules = scenario.phases[0].rules()
        self.state = START
        self._refresh()

    # --- phase and state ----------------------------------------------------------------------
    @property
    def absent(self) -> frozenset[str]:
        """Objects not on the table in the current phase."""
        return self._phase_rules.absent

    def set_phase(self, index: int) -> None:
        """Apply phase ``index`` of the schedule now; absent objects drop out of the state."""
        if not 0 <= index < len(self.scenario.phases):
            raise ValueError(f"phase {index} does not exist; scenario {self.scenario.name!r} has "
                             f"{len(self.scenario.phases)} phases (0..{len(self.scenario.phases) - 1})")
        self.phase = index
        self._phase_rules = self.scenario.phases[index].rules()
        gone = self.absent
        s = self.state
        self.state = WorldState(s.lit - gone, None if s.held in gone else s.held,
                                frozenset(p for p in s.placed if not set(p) & gone))
        self._refresh()

    def reset(self) -> None:
        """Full reset of the objects: nothing lit, held or placed."""
        self.state = START
        self._refresh()

    def touch(self, contacts: list[Contact]) -> tuple[str, ...]:
        """Apply the first contact that changes the state; return the goals that became true."""
        for contact in contacts:
            nxt = self.rules.apply(self.state, contact, self._phase_rules)
            if nxt is not None:
                before = self.flags
                self.state = nxt
                self._refresh()
                return tuple(n for n, b, a in zip(self.rules.goal_names, before, self.flags) if a and not b)
        return ()

    def allows(self, contact: Contact) -> bool:
        """Whether ``contact`` would change the discrete state now (its goal's precondition holds)."""
        return self.rules.apply(self.state, contact, self._phase_rules) is not None

    def drop(self) -> None:
        """The held cylinder left the fingers (physics, a real gripper): nothing is held any more."""
        self.state = WorldState(self.state.lit, None, self.state.placed)
        self._refresh()

    def _refresh(self) -> None:
        self.flags = self.rules.flags(self.state)
        self.flag_map = MappingProxyType(dict(zip(self.rules.goal_names, self.flags)))
        if self.renderer is not None:
            self.clean_frame = self.renderer.frame(self.state, self.absent)

    # --- observation --------------------------------------------------------------------------
    def frame(self, noise: float, rng: np.random.Generator) -> NDArray[np.uint8]:
        """The camera frame, with Gaussian pixel noise of standard deviation ``noise`` (0-255 scale).

        Without a renderer the env sets :attr:`clean_frame` first."""
        if noise <= 0.0:
            return self.clean_frame.copy()  # a new array each step: users keep the frames they get
        noisy = rng.standard_normal(self.clean_frame.shape, dtype=np.float32)
        noisy *= noise
        noisy += self.clean_frame
        np.clip(noisy, 0, 255, out=noisy)
        return np.rint(noisy, out=noisy).astype(np.uint8)

    def info(self, events: tuple[str, ...]) -> dict[str, Any]:
        """Ground truth of the step, for evaluation and tests only (SPEC §3)."""
        return {"events": events, "flags": self.flag_map, "phase": self.phase}

    # --- snapshot -----------------------------------------------------------------------------
    def get_state(self) -> dict[str, Any]:
        """JSON-ready snapshot of the discrete scene."""
        s = self.state
        return {"phase": self.phase, "lit": sorted(s.lit), "held": s.held, "placed": sorted(map(list, s.placed))}

    def set_state(self, snap: dict[str, Any]) -> None:
        """Restore a :meth:`get_state` snapshot."""
        self.set_phase(int(snap["phase"]))
        self.state = WorldState(frozenset(snap["lit"]), snap["held"], frozenset(tuple(p) for p in snap["placed"]))
        self._refresh()
