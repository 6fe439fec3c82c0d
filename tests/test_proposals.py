"""The mechanisms of SPEC §5.9 (beyond the authors' code): hgrail-authors switches every one off, each
switch is live on its own through the agent, and every system but hgrail-authors shares them."""

from __future__ import annotations

import dataclasses

import pytest

from hgrail.agent.goal_selector import GoalSelector, GoalSelectorConfig
from hgrail.agent.subgoal_selector import SubGoalSelector, SubGoalSelectorConfig
from hgrail.config import AUTHORS, SYSTEMS, AgentConfig, ExperimentConfig, apply_overrides, system_config
from hgrail.experiment.driver import run_experiment


def _get(config, key):
    for part in key.split("."):
        config = getattr(config, part)
    return config


def test_authors_preset_switches_every_mechanism_off_and_defaults_switch_them_on():
    authors, default = system_config("hgrail-authors"), AgentConfig()
    for key, value in AUTHORS.items():
        assert _get(authors, key) == value
        assert _get(default, key) != value, f"{key}: the default should be the §5.9 mechanism"
    # nothing else differs: hgrail-authors is hgrail without §5.9
    assert apply_overrides(default, AUTHORS) == authors


@pytest.mark.parametrize("system", [s for s in SYSTEMS if s not in ("hgrail-authors",)])
def test_every_other_system_shares_the_mechanisms(system):
    config = system_config(system)
    for key in AUTHORS:
        assert _get(config, key) == _get(AgentConfig(), key)


def _epochs(agent):
    config = ExperimentConfig(epochs=40, eval_every=20, eval_epochs=2, agent=agent)
    return run_experiment(config).epochs


@pytest.mark.parametrize("key", list(AUTHORS))
def test_each_mechanism_alone_changes_what_the_agent_does(key):
    """Switched on alone over hgrail-authors, through the whole agent: the run is different."""
    authors = system_config("hgrail-authors")
    alone = apply_overrides(authors, {key: _get(AgentConfig(), key)})
    assert _epochs(alone) != _epochs(authors)


def test_initial_goal_value():
    selector = GoalSelector(GoalSelectorConfig(initial_value=0.5))
    selector.add_goal()
    selector.update(0, 0.0)
    assert selector.values == [0.5 * 0.7]


def test_replay_carries_value_back_along_a_chain():
    """0 -> {0} -> {0, 1} -> goal 2: replaying the remembered transitions values the first step for
    top goal 2 although only its last trial was rewarded."""
    config = dataclasses.replace(SubGoalSelectorConfig(), replay=200)
    sel = SubGoalSelector(config)
    for _ in range(3):
        sel.add_goal()
    for state, sub, nxt in ((0, 0, 0b001), (0b001, 1, 0b011), (0b011, 2, 0b111)):
        sel.remember(2, state, sub, 1.0, nxt)
    import numpy as np

    sel.replay(np.random.default_rng(0))
    assert sel.row(2, 0b011)[2] > 0.5  # the rewarded step
    assert sel.row(2, 0)[0] > 0.05  # two steps back, reached only by replay
    assert sel.row(0, 0)[1] == 0.0  # top goal 0 never reached: nothing to learn
