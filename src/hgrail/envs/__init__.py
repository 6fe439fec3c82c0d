"""The environments, registered under the ``hgrail/`` Gymnasium namespace (SPEC §3).

Every env takes a ``scenario`` (built-in name, path or loaded scenario). :func:`make_env` builds the
env a scenario asks for.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import load_env_creator

from ..scenarios import Scenario, ScenarioError, load_scenario

__all__ = ["ENV_IDS", "REAL_ENV_ID", "make_env", "env_class", "world_model_kind", "label_horizon"]

# scenario ``env`` key -> (Gymnasium id, entry point, default scenario)
ENV_IDS = {
    "tabletop": ("hgrail/Tabletop-v0", "hgrail.envs.tabletop_v0:TabletopEnv", "rldm2025-tabletop"),
    "mujoco": ("hgrail/UR5eTabletop-v0", "hgrail.envs.ur5e_tabletop_v0:UR5eTabletopEnv", "rldm2025-tabletop-mujoco"),
    "reach2d": ("hgrail/Reach2D-v0", "hgrail.envs.reach2d_v0:Reach2DEnv", "icdl2022-reach"),
}

# The same tabletop on a real UR5e cell (or `hgrail robot simulate`): a scenario plus a robot file.
REAL_ENV_ID = "hgrail/UR5eReal-v0"

for _env_id, _entry, _default in ENV_IDS.values():
    if _env_id not in gym.registry:
        gym.register(_env_id, entry_point=_entry, kwargs={"scenario": _default})
if REAL_ENV_ID not in gym.registry:
    gym.register(REAL_ENV_ID, entry_point="hgrail.envs.ur5e_real_v0:UR5eRealEnv",
                 kwargs={"scenario": "rldm2025-tabletop"})


def make_env(scenario: str | Scenario, robot: str | None = None, **kwargs: Any) -> gym.Env:
    """Make the registered env that ``scenario`` targets (``env`` key of the file); with a robot file,
    the real cell (a tabletop scenario only)."""
    loaded = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if robot is not None:
        if loaded.env != "tabletop":
            raise ScenarioError(f"{loaded.source}: env: the real robot runs tabletop scenarios, not {loaded.env!r}")
        return gym.make(REAL_ENV_ID, scenario=loaded, robot=robot, disable_env_checker=True, **kwargs)
    env_id = ENV_IDS[loaded.env][0]
    return gym.make(env_id, scenario=loaded, disable_env_checker=True, **kwargs)


def env_class(scenario: Scenario) -> type[gym.Env]:
    """The env class ``scenario`` targets (without making it)."""
    return load_env_creator(ENV_IDS[scenario.env][1])


def world_model_kind(kind: str, env: Any) -> str:
    """The world model ``agent.world_model = kind`` gives a run on ``env`` (an env or its class): ``auto``
    is the env's exact model where the perception hides what a move depends on (``hidden_state``) and the
    env offers that model (``predict_perception``), the learned one everywhere else."""
    if kind != "auto":
        return kind
    return "exact" if getattr(env, "hidden_state", None) and hasattr(env, "predict_perception") else "learned"


def label_horizon(trace_length: int, env: Any) -> int:
    """``experts.trace_length`` for a run on ``env`` (an env or its class): 0 becomes the env's
    ``label_horizon`` where it declares one; the agent reads a 0 left as the authors' 15."""
    return trace_length or getattr(env, "label_horizon", 0)
