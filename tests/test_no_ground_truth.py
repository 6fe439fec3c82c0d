"""The agent never reads ground truth (SPEC §3): a static check of its code and a run behind a strict wrapper."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import pytest

import hgrail.agent
from hgrail.agent.agent import HGrailAgent
from hgrail.config import system_config
from hgrail.envs import make_env
from hgrail.experiment.ground_truth import GroundTruthRecorder
from hgrail.scenarios import load_scenario
from hgrail.seeding import make_rngs

AGENT_DIR = Path(hgrail.agent.__file__).parent
AGENT_FILES = sorted(AGENT_DIR.glob("*.py"))
GROUND_TRUTH_KEYS = {"events", "flags", "phase"}
FORBIDDEN_MODULES = ("hgrail.envs", "hgrail.scenarios", "hgrail.experiment", "hgrail.config")
FORBIDDEN_RELATIVE = {"envs", "scenarios", "experiment", "config"}  # as ``from ..X``: the layers above


def test_agent_files_found():
    names = {p.name for p in AGENT_FILES}
    assert {"agent.py", "goal_discovery.py", "goal_matching.py", "experts.py"} <= names


@pytest.mark.parametrize("path", AGENT_FILES, ids=lambda p: p.name)
def test_agent_code_does_not_read_info(path):
    text = path.read_text()
    assert "info[" not in text
    assert ".get(\"events\"" not in text and ".get('events'" not in text
    tree = ast.parse(text)
    for node in ast.walk(tree):
        # no subscript with a ground-truth key: x["events"], x["flags"], x["phase"]
        if isinstance(node, ast.Subscript):
            key = node.slice
            if isinstance(key, ast.Constant) and isinstance(key.value, str):
                assert key.value not in GROUND_TRUTH_KEYS, f"{path.name}:{node.lineno} reads [{key.value!r}]"
        # no .get("events") / .get("flags") / .get("phase")
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "get":
            for arg in node.args[:1]:
                if isinstance(arg, ast.Constant):
                    assert arg.value not in GROUND_TRUTH_KEYS, f"{path.name}:{node.lineno} .get({arg.value!r})"
        # no variable called info at all
        if isinstance(node, ast.Name):
            assert node.id != "info", f"{path.name}:{node.lineno} uses a name 'info'"


@pytest.mark.parametrize("path", AGENT_FILES, ids=lambda p: p.name)
def test_agent_code_does_not_import_envs_scenarios_or_the_experiment_config(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                assert not alias.name.startswith(FORBIDDEN_MODULES), f"{path.name} imports {alias.name}"
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level == 0:
                assert not module.startswith(FORBIDDEN_MODULES), f"{path.name} imports {module}"
            else:
                # relative: from .. import envs / from ..envs import x / from ..scenarios import y
                top = module.split(".")[0] if module else ""
                names = {a.name for a in node.names}
                if node.level >= 2:
                    assert top not in FORBIDDEN_RELATIVE, f"{path.name} imports ..{module}"
                    if not module:
                        assert not names & FORBIDDEN_RELATIVE, f"{path.name} imports {names}"


def test_the_agent_imports_without_the_experiment_layer():
    """In a fresh interpreter the agent loads without ``hgrail.config`` or ``hgrail.experiment``: the
    agent package stands alone (its configuration lives in ``hgrail.agent.config``)."""
    code = ("import sys, hgrail.agent.agent; "
            "print(sorted(m for m in sys.modules if m == 'hgrail.config' or m.startswith('hgrail.experiment')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_the_experiment_config_reexports_the_agents():
    import hgrail.agent.config
    import hgrail.config

    assert hgrail.config.AgentConfig is hgrail.agent.config.AgentConfig
    assert hgrail.config.ConfigError is hgrail.agent.config.ConfigError


class StrictInfo(gym.Wrapper):
    """Fails the test if the agent is ever handed a non-empty ``info``; counts the calls."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.checked = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        assert info == {}, f"reset leaked info {info!r}"
        self.checked += 1
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        assert info == {}, f"step leaked info {info!r}"
        assert set(obs) == {"perception", "image"}
        self.checked += 1
        return obs, reward, terminated, truncated, info


def test_strict_wrapper_catches_a_leak():
    env = StrictInfo(make_env("rldm2025-tabletop"))  # no recorder: the raw info would reach the agent
    with pytest.raises(AssertionError, match="leaked"):
        env.reset(seed=0)


def test_agent_discovers_goals_from_pixels_alone():
    recorder = GroundTruthRecorder(make_env("rldm2025-tabletop"))
    env = StrictInfo(recorder)
    rngs = make_rngs(0)
    agent = HGrailAgent(system_config("hgrail"), env.observation_space, env.action_space, rngs)
    env.reset(seed=rngs.env)
    discoveries = []
    for epoch in range(40):
        record = agent.run_epoch(env, epoch)
        discoveries.extend(record.discoveries)
    assert env.checked > 100
    assert agent.steps == recorder.steps  # the agent's step count names the recorder's steps
    assert len(agent.grm) >= 1
    assert len(discoveries) == len(agent.grm)
    assert [d.goal for d in discoveries] == list(range(len(agent.grm)))
    names = {g.name for g in load_scenario("rldm2025-tabletop").goals}
    for d in discoveries:
        events = recorder.events_at.get(d.step)
        assert events, f"discovery of goal {d.goal} at step {d.step} matches no ground-truth event"
        assert set(events) <= names
    # distinct agent goals are distinct ground-truth goals
    first = [recorder.events_at[d.step][0] for d in discoveries]
    assert len(set(first)) == len(first)
