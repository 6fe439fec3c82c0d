"""Typed configuration: the experiment's, the systems built on the agent's, and ``--set`` overrides.

The three systems of SPEC §6 and the ablations are presets of the same :class:`AgentConfig` (defined in
:mod:`hgrail.agent.config`, beside its components, and re-exported here).
"""

from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from dataclasses import dataclass, field
from typing import Any

from .agent.config import AgentConfig, ConfigError

__all__ = ["AgentConfig", "ExperimentConfig", "AUTHORS", "SYSTEMS", "system_config", "apply_overrides", "ConfigError"]


# The mechanisms of SPEC §5.9 (beyond the authors' code) at the values that switch them off: the
# exact rules of §5.1-5.8. Every other system shares the defaults, so the baselines get every mechanism.
AUTHORS: dict[str, Any] = {
    "experts.world_model_interactions": False,
    "experts.label_success_state": False,
    "experts.label_predicted_success": False,
    "experts.relabel_radius": 0.0,
    "experts.anti_trace_patience": 1,
    "experts.explore_after_anti_trace": False,
    "experts.label_by_path": False,
    "experts.trace_length": 15,
    "experts.train_batches": 16,
    "experts.hidden": 32,
    "experts.novelty_neighbours": 0,
    "subgoal_selector.learn_all_top_goals": False,
    "subgoal_selector.replay": 0,
    "subgoal_selector.tau_max": 0.6,
    "subgoal_selector.feasible_only": False,
    "subgoal_selector.feasible_explore": 0.0,
    "subgoal_selector.forget_contradicted": 0,
    "competence.credit_exploration": False,
    "state_selector.depth_weight": 0.0,
    "motivation_selector.renew_on_scene_change": False,
}

SYSTEMS: dict[str, dict[str, Any]] = {
    "hgrail": {},
    "hgrail-authors": AUTHORS,
    "s-gd": {"use_state_selector": False},
    "rnd-gd": {"use_motivation_selector": False, "use_state_selector": False},
    # ablations beyond the paper
    "hgrail-fixed-temperature": {"subgoal_selector.mode": "fixed"},
    "hgrail-flat": {"subgoal_selector.mode": "flat"},
    "hgrail-random-goal": {"goal_selector.mode": "random"},
    # the authors' ICDL-2022 code: goals preloaded, no Motivation or State Selector, the exact forward model;
    # U_g labels the plane's 30 moves before a success like every system but hgrail-authors (the env's
    # label_horizon, docs/results/dev/README.md, "The eighteenth" and "The twenty-first")
    "icdl2022": {"use_motivation_selector": False, "use_state_selector": False, "goals": "given",
                 "world_model": "exact"},
    # diagnostic upper bound, never a baseline: skills scripted from the env's geometry (reads ground truth)
    "hgrail-oracle-skills": {"skills": "oracle", "world_model": "exact"},
}


def system_config(name: str) -> AgentConfig:
    """The agent configuration of a named system."""
    if name not in SYSTEMS:
        raise ConfigError(f"unknown system {name!r}; use one of {', '.join(SYSTEMS)}")
    return apply_overrides(AgentConfig(), {k: v for k, v in SYSTEMS[name].items()})


@dataclass(frozen=True)
class ExperimentConfig:
    """One run: a system on a scenario with a seed."""

    scenario: str = "rldm2025-tabletop"
    """Built-in scenario name or TOML path."""
    system: str = "hgrail"
    """hgrail, s-gd, rnd-gd or an ablation."""
    seed: int = 0
    """Root seed; every component's generator is spawned from it."""
    epochs: int = 0
    """Run length; 0 takes the scenario's."""
    eval_every: int = 50
    """Epochs between evaluations (SPEC §7)."""
    eval_epochs: int = 10
    """Test epochs per ground-truth goal in an evaluation."""
    image_noise: float = 0.0
    """Gaussian pixel noise of the camera (0-255)."""
    agent: AgentConfig = field(default_factory=AgentConfig)

    def __post_init__(self) -> None:
        if self.epochs < 0 or self.eval_every < 1 or self.eval_epochs < 1 or self.image_noise < 0 or self.seed < 0:
            raise ConfigError("epochs must be > 0 (or 0 for the scenario's), eval_every and eval_epochs >= 1, "
                              "image_noise and seed >= 0")

    def to_json(self) -> str:
        """The resolved configuration as JSON (``config.json``)."""
        return json.dumps(dataclasses.asdict(self), indent=2, sort_keys=True)


def _convert(value: Any, kind: Any, key: str) -> Any:
    if isinstance(kind, str):  # postponed annotations
        kind = {"int": int, "float": float, "bool": bool, "str": str}.get(kind, kind)
    if isinstance(value, str) and kind in (int, float, str, bool):
        value = _parse(value, kind, key)
    if isinstance(value, float) and not math.isfinite(value):  # nan would pass every "> 0" check
        raise ConfigError(f"--set {key}={value}: expected a finite number")
    if not isinstance(value, str) or kind is str:
        return value
    raise ConfigError(f"--set {key}: is a group of settings, not a value; set one of its fields")


def _parse(value: str, kind: type, key: str) -> Any:
    try:
        if kind is bool:
            if value.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError
            return value.lower() in ("true", "1", "yes")
        return kind(value)
    except ValueError:
        raise ConfigError(f"--set {key}={value}: expected a {kind.__name__} value") from None


def apply_overrides(config: Any, overrides: dict[str, Any]) -> Any:
    """A copy of ``config`` with dotted ``key -> value`` overrides (values may be strings, as on the CLI)."""
    for key, value in overrides.items():
        config = _set(config, key.split("."), value, key)
    return config


def _set(config: Any, path: list[str], value: Any, key: str) -> Any:
    fields = {f.name: f for f in dataclasses.fields(config)}
    name = path[0]
    if name not in fields:
        raise ConfigError(f"--set {key}: unknown setting {name!r}; use one of {', '.join(fields)}")
    current = getattr(config, name)
    if len(path) > 1:
        if not dataclasses.is_dataclass(current):
            raise ConfigError(f"--set {key}: {name!r} has no sub-settings")
        new = _set(current, path[1:], value, key)
    else:
        hints = typing.get_type_hints(type(config))
        kind = hints[name]
        if isinstance(kind, types.UnionType) or typing.get_origin(kind) is typing.Literal \
                or dataclasses.is_dataclass(current):
            kind = type(current)  # a Literal's values are checked by the dataclass itself
        new = _convert(value, kind, key)
    try:
        return dataclasses.replace(config, **{name: new})
    except (ValueError, TypeError) as err:
        raise ConfigError(f"--set {key}: {err}") from None
