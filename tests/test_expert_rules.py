"""The experts' rules of SPEC §5.7, as the authors' code has them, tested through the agent's trial loop."""

from __future__ import annotations

import numpy as np
import pytest

from hgrail.agent.agent import HGrailAgent
from hgrail.config import apply_overrides, system_config
from hgrail.envs import make_env
from hgrail.experiment.given import given_goals
from hgrail.experiment.ground_truth import GroundTruthRecorder
from hgrail.seeding import make_rngs


def _agent(**overrides):
    env = GroundTruthRecorder(make_env("rldm2025-tabletop").unwrapped)
    config = apply_overrides(system_config("hgrail-authors"), overrides)
    rngs = make_rngs(3)
    agent = HGrailAgent(config, env.observation_space, env.action_space, rngs)
    env.reset(seed=rngs.env)
    agent.preload_goals(given_goals(env, env.unwrapped.scenario, config.goal_discovery))
    agent._observe(env.reset()[0], reset=True)
    return agent, env


def _constant_utility(agent, goal, traces, value=0.5):
    """Give goal ``goal`` a utility that is ``value`` everywhere, backed by ``traces`` success traces."""
    u = agent.utilities[goal]
    u.trained, u.n_traces = True, traces
    u.__class__ = type("Constant", (type(u),), {"__call__": lambda self, x: np.full(len(x), value)})
    return u


@pytest.mark.parametrize("traces, in_control", [(3, False), (4, True)])
def test_control_needs_min_traces(traces, in_control):
    agent, env = _agent(**{"experts.min_traces": 4})
    _constant_utility(agent, 2, traces)  # G3: blue button, unreachable from the reset (needs G1)
    record = agent.run_trial(env, 2, 2)
    if in_control:
        # A flat utility never grows: the anti-trace ends the trial after anti_trace_steps + 1 steps.
        assert record.steps == agent.config.experts.anti_trace_steps + 1
    else:
        assert record.steps == agent.config.max_trial_steps or record.end != record.start  # novelty search


@pytest.mark.parametrize("explore_on", [False, True])
def test_a_frozen_test_ends_at_the_anti_trace_unless_it_explores_on(explore_on):
    agent, env = _agent(**{"experts.explore_after_anti_trace": True,
                           "experts.frozen_explore_after_anti_trace": explore_on})
    _constant_utility(agent, 2, traces=10)  # G3 from the reset: the flat utility stalls at once
    agent.learning = False
    record = agent.run_trial(env, 2, 2)
    stalled_at = agent.config.experts.anti_trace_steps + agent.config.experts.anti_trace_patience
    assert (record.steps > stalled_at) == explore_on  # Brownian moves after the stall, until the timeout


def test_anti_trace_only_where_the_goal_was_reached_before():
    agent, env = _agent()
    u = _constant_utility(agent, 2, traces=10)
    agent.run_trial(env, 2, 2)
    assert u._n == 0  # never reached from the all-false state: no label 0 (the precondition may be missing)
    agent.competence.reached_from[2].add(agent.flags)
    agent.run_trial(env, 2, 2)
    assert u._n == 1 and u._y[0] == 0.0  # one anti-trace: the perception reached, labelled 0


def test_success_trace_excludes_the_post_success_state():
    agent, _ = _agent()
    trace = [np.full(agent.n_obs, float(k)) for k in range(20)]
    agent.flags = 0b1  # G1 became true at the last step
    agent._learn(0, 0, 0, 1.0, trace, [0.5] * 19, stall=None, action=np.zeros(3))
    u, length = agent.utilities[0], agent.config.experts.trace_length
    assert u.n_traces == 1 and u._n == length
    np.testing.assert_array_equal(u._x[:length, 0], np.arange(20 - 1 - length, 19))  # states 4..18, not 19
    np.testing.assert_allclose(u._y[:length], 1.0 - np.arange(length)[::-1] / length)  # steps, not speeds


def test_path_labels_count_full_speed_moves():
    """label_by_path: k is the path to the last pre-success state in full-speed moves."""
    agent, _ = _agent(**{"experts.label_by_path": True})
    trace = [np.full(agent.n_obs, float(k)) for k in range(20)]
    agent.flags = 0b1
    agent._learn(0, 0, 0, 1.0, trace, [0.5] * 19, stall=None, action=np.zeros(3))
    u, length = agent.utilities[0], agent.config.experts.trace_length
    np.testing.assert_allclose(u._y[:length], 1.0 - 0.5 * np.arange(length)[::-1] / length)


def test_last_move_labels_count_the_move_that_made_the_goal_happen():
    """label_last_move: the last state before the success is one move from it, not at it."""
    agent, _ = _agent(**{"experts.label_by_path": True, "experts.label_last_move": True})
    trace = [np.full(agent.n_obs, float(k)) for k in range(20)]
    agent.flags = 0b1
    agent._learn(0, 0, 0, 1.0, trace, [0.5] * 19, stall=None, action=np.zeros(3))
    u, length = agent.utilities[0], agent.config.experts.trace_length
    np.testing.assert_array_equal(u._x[:length, 0], np.arange(20 - 1 - length, 19))  # the same states
    np.testing.assert_allclose(u._y[:length], 1.0 - 0.5 * np.arange(1, length + 1)[::-1] / length)


def test_the_predicted_outcome_of_the_successful_move_joins_the_trace_at_1():
    """label_predicted_success: U_g also learns the perception the world model predicted for the last move
    (what the expert scores), not only the perception reached, which shows the goal's own effect."""
    agent, _ = _agent(**{"experts.label_predicted_success": True})
    rng = np.random.default_rng(0)
    for _ in range(agent.config.experts.world_model_refit):  # one refit: a model that is not the identity
        x = rng.uniform(-1, 1, agent.n_obs)
        agent.world_model.learn(x, rng.uniform(-1, 1, 3), x + rng.normal(0, 0.1, agent.n_obs))
    trace = [np.full(agent.n_obs, float(k)) for k in range(20)]
    agent.flags, action = 0b1, np.array([0.3, 0.0, -0.6])
    agent._learn(0, 0, 0, 1.0, trace, [0.5] * 19, stall=None, action=action)
    u, length = agent.utilities[0], agent.config.experts.trace_length
    assert u.n_traces == 1 and u._n == length + 1
    np.testing.assert_array_equal(u._x[length], agent.world_model.predict(trace[-2], action[None])[0])
    assert u._y[length] == 1.0 and not np.array_equal(u._x[length], trace[-1])


def test_timeout_stores_no_negative():
    agent, env = _agent(**{"max_trial_steps": 5})
    u = _constant_utility(agent, 2, traces=0)  # below the gate: explores, times out
    agent.competence.reached_from[2].add(agent.flags)
    record = agent.run_trial(env, 2, 2)
    assert record.steps == 5 and u._n == 0


def test_exploring_on_after_an_anti_trace_while_learning_only():
    """explore_after_anti_trace (SPEC §5.9): while learning, the trial goes on from the stall by novelty
    search and the stall is the one perception labelled 0; a frozen test still ends at the anti-trace."""
    agent, env = _agent(**{"experts.explore_after_anti_trace": True})
    u = _constant_utility(agent, 2, traces=10)  # G3 (blue) needs G1: unreachable from the reset
    agent.competence.reached_from[2].add(agent.flags)
    stall_step = agent.config.experts.anti_trace_steps + 1
    record = agent.run_trial(env, 2, 2)
    assert record.steps > stall_step and record.attempt == 0.0
    assert u._n == 1 and u._y[0] == 0.0
    agent._observe(env.reset()[0], reset=True)
    with agent.frozen(make_rngs(4), agent.candidates):
        assert agent.run_trial(env, 2, 2).steps == stall_step


@pytest.mark.parametrize("on", [False, True])
def test_other_goal_negative_only_when_the_expert_caused_it(on):
    """other_goal_negatives: the perception the last move was made from is a dead end of the sub-goal when
    the expert, in control, made another goal true instead; never when it was exploring, or when the goal
    holds."""
    agent, _ = _agent(**{"experts.other_goal_negatives": on})
    start, agent.flags = 0, 0b10  # another goal (G2) became true; the sub-goal G1 does not hold
    trace = [agent.x + 1.0, agent.x]  # the perception before the last move, and the one it reached
    caused = agent._dead_end(0, start, None, False, True, trace)
    assert (caused is trace[0]) if on else caused is None  # the state the wrong move was made from
    assert agent._dead_end(0, start, None, False, False, trace) is None  # exploration did it
    assert agent._dead_end(0, start, None, True, True, trace) is None
    stall = agent.x.copy()
    assert agent._dead_end(0, start, stall, False, False, trace) is stall  # the anti-trace's rule


@pytest.mark.parametrize("on", [False, True])
def test_explored_stall_is_a_dead_end_only_beyond_the_success_trace(on):
    """explored_stall_negatives: a stall the goal was reached after by exploring on is labelled 0 when it lies
    before the success trace's states, never when the trace covers it."""
    agent, _ = _agent(**{"experts.explored_stall_negatives": on})
    length = agent.config.experts.trace_length
    trace = [agent.x + float(k) for k in range(length + 5)]
    agent.flags = 0b1  # the sub-goal G1 was reached by exploring on from the stall
    far, near = trace[2], trace[-3]
    assert (agent._dead_end(0, 0, far, True, False, trace) is far) == on
    assert agent._dead_end(0, 0, near, True, False, trace) is None
    assert agent._dead_end(0, 0, far, False, False, trace) is far  # not reached: the anti-trace's rule


def test_other_goal_dead_end_only_where_the_goal_was_never_reached_from():
    """other_goal_dead_ends: the wrong goal's negative only when the sub-goal was never reached from the flags
    it left (the cylinder in the wrong box), not where it has been reached from before."""
    agent, _ = _agent(**{"experts.other_goal_dead_ends": True})
    start, agent.flags = 0, 0b10  # G2 came true instead of the sub-goal G1
    trace = [agent.x + 1.0, agent.x]
    assert agent._dead_end(0, start, None, False, True, trace) is trace[0]
    agent.competence.reached_from[0].add(0b10)  # G1 has been reached from there before
    assert agent._dead_end(0, start, None, False, True, trace) is None


def test_other_goal_negative_waits_for_the_epoch_and_goes_if_the_goal_comes_back():
    """other_goal_unrecovered: the wrong goal's negative is stored at the epoch's end, and only if the
    sub-goal was not reached after it in the same epoch."""
    agent, _ = _agent(**{"experts.other_goal_unrecovered": True})
    u = agent.utilities[0]
    agent.competence.reached_from[0].add(0)
    start, agent.flags = 0, 0b10  # G2 came true instead of the sub-goal G1
    trace = [agent.x + 1.0, agent.x]
    assert agent._judged_now(0, start, None, agent._dead_end(0, start, None, False, True, trace)) is None
    agent._store_unrecovered()
    assert u._n == 1 and u._y[0] == 0.0  # not reached again: the perception before the wrong move, at 0
    agent._judged_now(0, start, None, trace[0])
    agent.flags = 0b11  # then G1 came true in a later trial of the epoch
    agent._learn_experts(0b10, 0, 0b01, [agent.x] * 3, [1.0, 1.0], None, np.zeros(3))
    agent._store_unrecovered()
    assert u._n == 3 and (u._y[1:3] > 0).all()  # only the success trace (two states) was added
