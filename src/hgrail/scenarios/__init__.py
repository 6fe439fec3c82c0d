"""Scenarios (SPEC §4): built-in TOML files and user files, loaded and validated."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from .schema import GoalSpec, ObjectSpec, PhaseSpec, Scenario, ScenarioError, load_text, parse_scenario

__all__ = ["GoalSpec", "ObjectSpec", "PhaseSpec", "Scenario", "ScenarioError", "builtin_names",
           "load_scenario"]


def builtin_names() -> list[str]:
    """Names of the scenarios that ship with the package."""
    folder = resources.files(__package__) / "builtin"
    return sorted(p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario by name, or a scenario file by path, and validate it."""
    text_name = str(name_or_path)
    if text_name in builtin_names():
        resource = resources.files(__package__) / "builtin" / f"{text_name}.toml"
        return parse_scenario(resource.read_text(encoding="utf-8"), source=text_name)
    path = Path(name_or_path)
    if not path.exists():
        raise ScenarioError(f"{text_name}: no such scenario file or built-in name; "
                            f"use a path or one of {', '.join(builtin_names())}")
    return parse_scenario(load_text(path), source=str(path))
