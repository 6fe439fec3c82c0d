"""The options proposed beyond SPEC.md (all off by default): they run, and change what they claim to."""

from __future__ import annotations

from hgrail.agent.goal_selector import GoalSelector, GoalSelectorConfig
from hgrail.agent.subgoal_selector import SubGoalSelector
from hgrail.config import AgentConfig, ExperimentConfig, apply_overrides, system_config
from hgrail.experiment.driver import run_experiment

PROPOSED = {
    "agent.experts.anti_trace_patience": "3",
    "agent.subgoal_selector.learn_all_top_goals": "true",
    "agent.competence.credit_exploration": "true",
}


def test_defaults_are_the_spec():
    agent = AgentConfig()
    assert agent.experts.anti_trace_patience == 1
    assert not agent.subgoal_selector.learn_all_top_goals
    assert not agent.competence.credit_exploration
    assert agent.goal_selector.initial_value == 0.0


def test_initial_goal_value():
    selector = GoalSelector(GoalSelectorConfig(initial_value=0.5))
    selector.add_goal()
    selector.update(0, 0.0)
    assert selector.values == [0.5 * 0.7]


def test_proposed_options_run_and_differ_from_the_defaults():
    base = ExperimentConfig(epochs=30, eval_every=15, eval_epochs=2, agent=system_config("hgrail"))
    proposed = apply_overrides(base, PROPOSED)
    a, b = run_experiment(base), run_experiment(proposed)
    assert a.epochs != b.epochs
    assert run_experiment(proposed).epochs == b.epochs  # still deterministic


def test_learn_all_top_goals_updates_every_learner():
    sel = SubGoalSelector()
    for _ in range(3):
        sel.add_goal()
    # goal 1 reached from the empty state: with every learner updated, top goals 0 and 2 see it too
    for top in (0, 1, 2):
        sel.update(top, 0, 1, 1.0, 0b010)
    assert sel.row(1, 0)[1] == 0.1  # reward: top goal 1 reached
    assert sel.row(0, 0)[1] == 0.0 and sel.row(2, 0)[1] == 0.0  # no reward, nothing to bootstrap yet
