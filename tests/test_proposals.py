"""The mechanisms of SPEC §5.9 (beyond the authors' code): hgrail-authors switches every one off, each
switch is live on its own through the agent, and every system but hgrail-authors shares them."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import numpy as np
import pytest

import hgrail.agent
from hgrail.agent.competence import Competence
from hgrail.agent.config import AgentConfig
from hgrail.agent.exploration import SeenRange, TrialMemory
from hgrail.agent.goal_selector import GoalSelector, GoalSelectorConfig
from hgrail.agent.subgoal_selector import SubGoalSelector, SubGoalSelectorConfig
from hgrail.config import AUTHORS, SYSTEMS, ExperimentConfig, apply_overrides, system_config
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


# Mechanisms that act only after a change of scene: tested over a run that reaches the phase change.
AFTER_CHANGE = ("motivation_selector.renew_on_scene_change", "experts.recent_share")


def _after_change(agent):
    return run_experiment(ExperimentConfig(epochs=120, eval_every=60, eval_epochs=1, agent=agent)).epochs


def _epochs(agent, epochs=40, scenario="rldm2025-tabletop"):
    config = ExperimentConfig(scenario=scenario, epochs=epochs, eval_every=20, eval_epochs=2, agent=agent)
    return run_experiment(config).epochs


# A mechanism that acts only on an env that declares something: tested on such an env.
ON_ENV = {"experts.trace_length": "icdl2022-reach"}  # the plane's label_horizon


# A mechanism that refines another one acts only with it.
REFINES = {"subgoal_selector.feasible_explore": "subgoal_selector.feasible_only"}


@pytest.mark.parametrize("key", list(AUTHORS))
def test_each_mechanism_alone_changes_what_the_agent_does(key):
    """Switched on alone over hgrail-authors (with the one it refines), through the whole agent: the run
    is different."""
    base = system_config("hgrail-authors")
    if key in REFINES:
        base = apply_overrides(base, {REFINES[key]: _get(AgentConfig(), REFINES[key])})
    alone = apply_overrides(base, {key: _get(AgentConfig(), key)})
    if key in AFTER_CHANGE:
        assert _after_change(alone) != _after_change(base)
        return
    epochs = 120 if key == "experts.relabel_radius" else 40  # needs negatives, then a success next to one
    scenario = ON_ENV.get(key, "rldm2025-tabletop")
    assert _epochs(alone, epochs, scenario) != _epochs(base, epochs, scenario)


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
    sel.replay(np.random.default_rng(0))
    assert sel.row(2, 0b011)[2] > 0.5  # the rewarded step
    assert sel.row(2, 0)[0] > 0.05  # two steps back, reached only by replay
    assert sel.row(0, 0)[1] == 0.0  # top goal 0 never reached: nothing to learn


def test_a_state_never_learned_in_borrows_the_values_of_its_largest_learned_subsets():
    """borrow_subset_values: top goal 3 values goal 2 in {0} and goal 0 in {}. In {0, 1} (nothing learned)
    the draw follows {0}, the larger subset; in {1}, {}; in {0, 2}, whose subsets value none of the goals
    available there, it stays uniform; a state with values of its own keeps them; off, {0, 1} is uniform.
    The bootstrap of a Q-update borrows alike."""
    def selector(borrow: bool) -> SubGoalSelector:
        sel = SubGoalSelector(dataclasses.replace(SubGoalSelectorConfig(), borrow_subset_values=borrow))
        for _ in range(4):
            sel.add_goal()
        sel.update(3, 0b001, 2, 1.0, 0b1101)  # from {0}, goal 2 came true with the top goal: Q 0.1
        for state, goal, value in ((0b000, 0, 0.5), (0b110, 3, 0.2)):  # as replay would leave them
            sel.row(3, state)[goal] = value
            sel.learned.setdefault(3, {})[state] = None
        return sel

    def draws(sel: SubGoalSelector, state: int) -> set[int]:
        rng = np.random.default_rng(0)
        return {sel.select(3, state, 1.0, rng) for _ in range(50)}  # competence 1: tau_min, near greedy

    on, off = selector(True), selector(False)
    assert list(on.learned[3]) == [0b001, 0b000, 0b110]
    assert draws(on, 0b011) == {2}
    assert draws(on, 0b010) == {0}
    assert draws(on, 0b101) == {1, 3}
    assert draws(on, 0b110) == {3}
    assert draws(off, 0b011) == {2, 3}
    for sel in (on, off):  # {} -goal 1-> {0, 1}, never learned in: its bootstrap borrows {0}'s 0.1 when on
        sel.update(3, 0b000, 1, 0.0, 0b011)
    assert on.row(3, 0b000)[1] == pytest.approx(0.1 * 0.6 * 0.1) and off.row(3, 0b000)[1] == 0.0


def test_relative_values_draw_the_next_step_of_a_deep_chain_as_sharply_as_a_shallow_one():
    """relative_values: values 0.6^4 (the next step of a chain five goals deep), 0.6^5 (a detour through a
    free button) and 0 are drawn, at the temperature of a goal not yet learned (tau_max 0.2), as values
    1, 0.6 and 0 would be; off, the three are drawn within a factor of two of each other."""
    def shares(relative: bool) -> np.ndarray:
        sel = SubGoalSelector(dataclasses.replace(SubGoalSelectorConfig(), relative_values=relative))
        for _ in range(3):
            sel.add_goal()
        sel.row(2, 0)[:] = 0.6 ** 4, 0.6 ** 5, 0.0
        rng = np.random.default_rng(0)
        return np.bincount([sel.select(2, 0, 0.0, rng) for _ in range(4000)], minlength=3) / 4000

    on, off = shares(True), shares(False)
    expected = np.exp(np.array([1.0, 0.6, 0.0]) / 0.2)
    assert on == pytest.approx(expected / expected.sum(), abs=0.03)  # 0.88, 0.12, 0.01
    assert off == pytest.approx([0.44, 0.34, 0.23], abs=0.03)  # the softmax of the values as they are


def test_failure_ends_chain_values_a_sub_goal_at_one_attempt_not_at_retrying_it():
    """failure_ends_chain: goal 1, tried from {} and reached once in four trials (three left the flags as
    they were), converges under replay to its success rate 1/4; off, each failure bootstraps from the
    state's best value, its own, and Q settles at p / (1 - gamma (1 - p)) = 0.45 (SPEC §5.6)."""
    def settled(ends: bool) -> float:
        sel = SubGoalSelector(dataclasses.replace(SubGoalSelectorConfig(), failure_ends_chain=ends))
        for _ in range(2):
            sel.add_goal()
        for _ in range(2000):
            for reached in (True, False, False, False):
                sel.update(1, 0b00, 1, float(reached), 0b10 if reached else 0b00)
        return sel.row(1, 0b00)[1]

    assert settled(True) == pytest.approx(0.25, abs=0.04)
    assert settled(False) == pytest.approx(0.25 / (1 - 0.6 * 0.75), abs=0.04)


def _agent_with_goals(overrides: dict, n_goals: int):
    """A tabletop agent with these overrides and ``n_goals`` goals known to competence and the Sub-Goal
    Selector, nothing learned."""
    from hgrail.agent.agent import HGrailAgent
    from hgrail.envs import make_env
    from hgrail.seeding import make_rngs

    env = make_env("rldm2025-tabletop")
    agent = HGrailAgent(apply_overrides(AgentConfig(), overrides), env.observation_space, env.action_space,
                        make_rngs(0), slots=env.unwrapped.perception_slots)
    for _ in range(n_goals):
        agent.competence.add_goal()
        agent.subgoal_selector.add_goal()
    return agent


def test_a_subgoal_that_failed_from_these_flags_is_not_drawn_again_from_them_in_the_epoch():
    """skip_failed_in_epoch: from {0}, goals 1 and 2 failed (the flags stayed); goal 3 is then the only
    draw from {0}, not from {} or {1}; once goal 3 fails too, the draw falls back to every goal; a new
    epoch forgets them. Off, all three are drawn."""
    from hgrail.agent.agent import TrialRecord

    def draws(agent, flags: int) -> set[int]:
        agent.flags = flags
        return {agent._select_subgoal(3) for _ in range(60)}

    overrides = {"subgoal_selector.feasible_only": False, "subgoal_selector.skip_failed_in_epoch": True}
    agent = _agent_with_goals(overrides, 4)
    for goal in (1, 2):
        agent._noted(TrialRecord(goal, 0b001, 0b001, 0.0, 70))
    agent._noted(TrialRecord(3, 0b000, 0b010, 0.0, 70))  # the flags changed: not a failure from {}
    assert draws(agent, 0b001) == {3}
    assert draws(agent, 0b000) == {0, 1, 2, 3} and draws(agent, 0b010) == {0, 2, 3}
    agent._noted(TrialRecord(3, 0b001, 0b001, 0.0, 70))
    assert draws(agent, 0b001) == {1, 2, 3}
    agent._failed_here = {}  # as run_epoch starts an epoch
    assert draws(agent, 0b001) == {1, 2, 3}
    off = _agent_with_goals({"subgoal_selector.feasible_only": False}, 4)
    off._noted(TrialRecord(1, 0b001, 0b001, 0.0, 70))
    assert draws(off, 0b001) == {1, 2, 3}


def test_an_untrusted_goal_is_practised_from_the_start_it_was_reached_from():
    """practice_from_start: goal 3, untrusted, was reached from {0, 1} and from {2}. From no goal its trials
    head for {2} (one goal away): goal 2, by goal 2's own choice (trying it directly); from {2}, goal 3
    itself. Once goal 3's expert is trusted, goal 3's Sub-Goal Selector chooses (mostly goal 0)."""
    from hgrail.agent.experts import UtilityModel

    agent = _agent_with_goals({"subgoal_selector.practice_from_start": True,
                               "subgoal_selector.feasible_explore": 0.0}, 4)
    agent.utilities = [UtilityModel(agent.n_obs, agent.config.experts, np.random.default_rng(0)) for _ in range(4)]
    agent.competence.reached_from[3].update({0b011, 0b100})
    agent.competence.reached_from[0].add(0)
    agent.competence.reached_from[2].add(0)
    agent.subgoal_selector.row(3, 0)[:] = [0.9, 0.0, 0.0, 0.0]
    agent.subgoal_selector.row(2, 0)[:] = [0.0, 0.0, 0.9, 0.0]

    def choices():
        return [agent._practice_subgoal(3) for _ in range(20)]

    assert choices().count(2) >= 15
    agent.flags = 0b100
    assert set(choices()) == {3}
    agent.flags, agent.utilities[3].n_traces = 0, agent.config.experts.min_traces
    assert choices().count(0) >= 15


def test_a_mirrored_trace_adds_each_state_before_the_success_reflected_through_it():
    """mirror_traces: the end effector 3 and 1 moves before the success point has mirror images 3 and 1
    moves past it, with the same labels; components the trace kept constant (a lit bit) stay. Through the
    agent: each state before the success gets its image, on an env with object slots only."""
    from hgrail.agent.experts import mirror_images

    states = np.array([[-3.0, 1.0], [-1.0, 1.0]])
    assert mirror_images(states, np.array([0.0, 1.0])).tolist() == [[3.0, 1.0], [1.0, 1.0]]
    agent = _agent_with_goals({"experts.mirror_traces": True}, 0)
    agent._add_goal(None)  # a goal to credit (its representation is not read here)
    trace = [np.full(agent.n_obs, float(k)) for k in range(4)]  # the last shows the goal's effect
    agent._learn_experts(0, 0, 0b1, trace, [1.0, 1.0, 1.0], None, np.zeros(3))
    u = agent.utilities[0]
    predicted = agent.world_model.predict(trace[-2], np.zeros((1, 3)))[0]
    stored = u._x[:u._n]
    assert len(stored) == 3 + 2 + 3  # three states before the success, the success and its prediction, mirrors
    assert np.allclose(stored[5:], 2.0 * predicted - stored[:3]) and (u._y[5:8] == u._y[:3]).all()
    agent.slots = None  # an env without object slots (the plane's distances): no images
    agent._learn_experts(0, 0, 0b1, trace, [1.0, 1.0, 1.0], None, np.zeros(3))
    assert u._n == 8 + 5


def test_three_failures_in_a_row_from_a_recorded_start_forget_the_goal():
    """forget_contradicted: three counted failures in a row of goal 1 from a start it was reached from take
    that start out of its record and zero its Q-values as a sub-goal there (a success resets the count)."""
    agent = _agent_with_goals({"subgoal_selector.forget_contradicted": 3}, 3)
    agent.competence.reached_from[1].update({0b001, 0b100})
    agent.subgoal_selector.row(2, 0b001)[:] = [0.2, 0.9, 0.5]
    agent.subgoal_selector.row(0, 0b100)[:] = [0.0, 0.7, 0.0]  # another start: kept
    agent.subgoal_selector.remember(2, 0b001, 1, 1.0, 0b011)
    for attempt in (0.0, 0.0, 1.0, 0.0, 0.0):  # the success starts the count again
        agent._check_contradiction(1, 0b001, attempt)
    assert 0b001 in agent.competence.reached_from[1] and agent.subgoal_selector.row(2, 0b001)[1] == 0.9
    agent._check_contradiction(1, 0b001, 0.0)
    assert agent.competence.reached_from[1] == {0b100}
    assert list(agent.subgoal_selector.row(2, 0b001)) == [0.2, 0.0, 0.5] and agent.subgoal_selector.memory == []
    assert agent.subgoal_selector.row(0, 0b100)[1] == 0.7
    agent._check_contradiction(1, 0b010, 0.0)  # never reached from there: nothing to contradict
    assert agent._failures_in_a_row == {}


def test_a_streak_contradicts_a_record_of_many_successes_sooner_than_one_success():
    """forget_surprise: the failures in a row must also be unlikely under the record from that start: a
    Beta(s + 1, f + 1) posterior of the success rate gives n failures 2 / ((n + 1)(n + 2)) after one
    success, so at 0.01 the start is kept until 13; after ten successes three would do (the count is 5)."""
    agent = _agent_with_goals({"subgoal_selector.forget_surprise": 0.01}, 2)
    agent.competence.reached_from[1].update({0b01, 0b10})
    agent._record[1, 0b01], agent._record[1, 0b10] = [1, 0], [10, 0]
    agent._record[0, 0b01] = [1, 1]  # the record holds the streak's failures
    assert agent._surprise((0, 0b01), 1) == pytest.approx(1 / 3)

    def fail(start, times):
        for _ in range(times):
            agent._record[1, start][1] += 1  # as _learn records a counted failure before the check
            agent._check_contradiction(1, start, 0.0)

    fail(0b10, 4)
    assert 0b10 in agent.competence.reached_from[1]  # below the count
    fail(0b10, 1)
    assert agent.competence.reached_from[1] == {0b01} and (1, 0b10) not in agent._record
    fail(0b01, 12)
    assert 0b01 in agent.competence.reached_from[1]  # 2 / (13 * 14) > 0.01
    fail(0b01, 1)
    assert agent.competence.reached_from[1] == set()


def test_a_component_that_never_varied_has_no_say_until_it_does():
    """unseen_inputs_silent: an object absent from every trace (its slot constant) gets zero weight and
    no gradient; once it varies it starts from zero (U continuous) and learns."""
    from hgrail.agent.experts import ExpertConfig, UtilityModel

    rng = np.random.default_rng(0)
    u = UtilityModel(3, ExpertConfig(unseen_inputs_silent=True), np.random.default_rng(1))
    x = np.column_stack([rng.uniform(-1, 1, 64), rng.uniform(-1, 1, 64), np.zeros(64)])  # slot 2: absent
    u.add(x, (x[:, 0] > 0).astype(float))
    u.train(rng)
    assert not u.w1[2].any()
    probe = x[:4].copy()
    before = u(probe).copy()
    probe[:, 2] = 0.7  # the object appears: U does not move through untrained weights
    assert np.array_equal(u(probe), before)
    x2 = x.copy()
    x2[:, 2] = rng.uniform(-1, 1, 64)
    u.add(x2, (x2[:, 2] > 0).astype(float))
    u.train(rng)
    assert u.w1[2].any()  # now it varies, it learns


def test_two_step_predictions_match_one_step_predictions_from_each_state():
    from hgrail.agent.world_model import WorldModel

    rng = np.random.default_rng(0)
    for interactions in (False, True):
        model = WorldModel(5, 3, 1e-3, 8, interactions)
        for _ in range(64):
            x, a = rng.normal(size=5), rng.normal(size=3)
            model.learn(x, a, x + 0.1 * a.sum() * x + rng.normal(size=5))
        xs, actions = rng.normal(size=(4, 5)), rng.normal(size=(6, 3))
        each = model.predict_each(xs, actions)
        for i in range(4):
            np.testing.assert_allclose(each[i], model.predict(xs[i], actions), atol=1e-12)


def test_negatives_live_in_their_own_ring():
    """negative_memory: anti-trace negatives never take the place of success traces, the newest are
    kept, and training sees them (U falls at a perception labelled 0 often enough)."""
    from hgrail.agent.experts import ExpertConfig, UtilityModel

    u = UtilityModel(2, ExpertConfig(negative_memory=4), np.random.default_rng(1))
    u.add(np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([1.0, 1.0]))
    for k in range(6):
        u.add_negative(np.array([0.5, float(k)]))
    assert u._n == 2 and u._n_negatives == 6
    assert sorted(u._negatives[:, 1]) == [2.0, 3.0, 4.0, 5.0]  # the four newest
    rng = np.random.default_rng(0)
    for _ in range(20):
        u.train(rng)
    assert u(np.array([[0.5, 4.0]]))[0] < 0.5 < u(np.array([[1.0, 1.0]]))[0]


# SPEC §5.9 candidates that were measured and left off (docs/results/dev/README.md), at their "on" values.
CANDIDATES = {"experts.lookahead": True, "experts.unseen_inputs_silent": True,
              "experts.negative_memory": 64, "state_selector.skip_failed_returns": True,
              "experts.anti_trace_negatives": False,
              "experts.anti_trace_min_gain": 0.02, "experts.slot_dropout": 0.2, "experts.recent_share": 0.5,
              "experts.input_gain": 3.0, "experts.other_goal_negatives": True,
              "goal_selector.uncounted_no_gain": True, "subgoal_selector.learn_uncounted": True,
              "subgoal_selector.feasible_keeps_top": True,
              "state_selector.failed_return_decay": 0.5, "experts.explored_stall_negatives": True,
              "experts.other_goal_dead_ends": True, "experts.other_goal_unrecovered": True,
              "experts.frozen_explore_after_anti_trace": True, "subgoal_selector.feasible_from_common": True,
              "experts.novelty_across_trials": True, "experts.novelty_in_seen_range": True,
              "subgoal_selector.feasible_shaping": 0.5, "subgoal_selector.feasible_slack": 1,
              "subgoal_selector.forget_surprise": 0.01, "subgoal_selector.practice_from_start": True,
              "experts.mirror_traces": True, "subgoal_selector.borrow_subset_values": True,
              "subgoal_selector.relative_values": True, "subgoal_selector.skip_failed_in_epoch": True,
              "subgoal_selector.failure_ends_chain": True, "experts.label_last_move": True}


def _documented_5_9_settings() -> set[str]:
    """``group.field`` of every component setting whose docstring cites SPEC §5.9 (read from the source)."""
    groups = {f.type: f.name for f in dataclasses.fields(AgentConfig) if f.type.endswith("Config")}
    found = set()
    for path in Path(hgrail.agent.__file__).parent.glob("*.py"):
        for cls in ast.walk(ast.parse(path.read_text())):
            if not isinstance(cls, ast.ClassDef) or cls.name not in groups:
                continue
            for field, doc in zip(cls.body, cls.body[1:]):
                if isinstance(field, ast.AnnAssign) and isinstance(doc, ast.Expr) and "§5.9" in str(doc.value.value):
                    found.add(f"{groups[cls.name]}.{field.target.id}")
    return found


def test_every_5_9_setting_is_tested_alone():
    """Every setting documented as a SPEC §5.9 mechanism or candidate is switched alone through the agent
    by one of the two parametrized tests (the adopted ones over hgrail-authors, the others over hgrail)."""
    documented = _documented_5_9_settings()
    assert len(documented) >= 15  # the parse found the settings
    assert documented == set(AUTHORS) | set(CANDIDATES)


# Rules of the dead-end choice that wait for events a short run does not meet (none in the 40 epochs of the test
# below; the first three none in 200): their own tests in test_expert_rules.py drive HGrailAgent._dead_end directly.
DEAD_END_RULES = {"experts.explored_stall_negatives", "experts.other_goal_dead_ends", "experts.other_goal_unrecovered",
                  "experts.other_goal_negatives"}


# Candidates that act later than 40 epochs: one needs a top goal out of reach, one a goal reached from two
# starts that differ (with forget_contradicted on, the 100-epoch runs are still the same), one a flag state
# never learned in with a learned subset (from epoch 64), one a value that changes a draw (from epoch 127: early
# on the feasible goals decide most draws).
LATE = {"goal_selector.uncounted_no_gain": 120, "subgoal_selector.feasible_from_common": 200,
        "subgoal_selector.borrow_subset_values": 100, "subgoal_selector.failure_ends_chain": 140}


@pytest.mark.parametrize("key", [k for k in CANDIDATES if k not in DEAD_END_RULES])
def test_each_candidate_left_off_is_live_when_switched_on(key):
    assert _get(AgentConfig(), key) != CANDIDATES[key]
    on = apply_overrides(AgentConfig(), {key: CANDIDATES[key]})
    if key in AFTER_CHANGE:
        assert _after_change(on) != _after_change(AgentConfig())
        return
    if key == "experts.frozen_explore_after_anti_trace":  # acts in frozen tests only
        def tests(agent):
            return run_experiment(ExperimentConfig(epochs=40, eval_every=20, eval_epochs=2, agent=agent)).evaluation
        assert tests(on) != tests(AgentConfig())
        return
    epochs = LATE.get(key, 40)
    assert _epochs(on, epochs) != _epochs(AgentConfig(), epochs)


def test_an_epoch_that_counts_no_attempt_of_its_goal_shows_no_gain():
    """uncounted_no_gain: the stale ir_g of a buffer the epoch left unchanged is not what q_g learns."""
    from hgrail.agent.goal_selector import GoalSelector, GoalSelectorConfig

    off = GoalSelector(GoalSelectorConfig(beta=0.5))
    on = GoalSelector(GoalSelectorConfig(beta=0.5, uncounted_no_gain=True))
    for selector in (off, on):
        selector.add_goal()
        selector.update(0, 0.3, counted=False)
    assert off.values == [0.15] and on.values == [0.0]
    on.update(0, 0.3)  # an epoch that counted an attempt: q_g learns ir_g as before
    assert on.values == [0.15]


def test_a_push_past_the_perceptions_seen_predicts_the_edge_of_what_was_seen():
    """novelty_in_seen_range: a prediction past the range seen is clipped to it, component by component,
    so it scores the novelty of the edge, not of a place no move has reached."""
    seen = SeenRange(2)
    for x in ([0.0, 0.5], [1.0, -0.5]):
        seen.add(np.array(x))
    predicted = np.array([[1.4, 0.2], [-0.3, -2.0]])
    assert seen.clip(predicted).tolist() == [[1.0, 0.2], [0.0, -0.5]]
    visited = TrialMemory(4, 2)
    visited.add(np.array([0.0, 0.0]))
    raw, clipped = visited.novelty(predicted), visited.novelty(seen.clip(predicted))
    assert (clipped < raw).all()


@pytest.mark.parametrize("shared", [False, True])
def test_novelty_across_trials_hands_one_memory_to_every_exploration_trial_of_an_epoch(shared, monkeypatch):
    """novelty_across_trials: the exploration trials of a discovery epoch go on from one novelty memory,
    which then holds the states of the trials before; off, each exploration trial starts a new one."""
    from hgrail.agent.agent import HGrailAgent
    from hgrail.experiment.driver import Run

    run = Run(ExperimentConfig(epochs=5, agent=apply_overrides(AgentConfig(), {
        "experts.novelty_across_trials": shared})))
    memories = []
    original = HGrailAgent.run_trial

    def spy(self, env, subgoal, top, visited=None):
        if subgoal is None:
            memories.append((visited, visited._n))
        return original(self, env, subgoal, top, visited)

    monkeypatch.setattr(HGrailAgent, "run_trial", spy)
    run.agent.run_epoch(run.env, 0)  # no goal known yet: a discovery epoch of exploration trials only
    assert len(memories) == run.agent.config.max_trials_per_epoch
    if shared:
        assert len({id(m) for m, _ in memories}) == 1 and memories[-1][1] > 0  # the last went on from the rest
    else:
        assert len({id(m) for m, _ in memories}) == len(memories) and all(n == 0 for _, n in memories)


def test_nearest_neighbour_novelty_only_in_discovery_exploration_trials(monkeypatch):
    """novelty_neighbours: a discovery epoch's exploration trials score novelty against the 5 nearest states;
    a sub-goal's trial (an expert before its trace gate, or after an anti-trace) against all of them."""
    from hgrail.agent.agent import HGrailAgent
    from hgrail.experiment.driver import Run

    run = Run(ExperimentConfig(epochs=30))
    kinds = set()
    original = HGrailAgent._novelty_memory

    def spy(self, subgoal):
        memory = original(self, subgoal)
        kinds.add((subgoal is None, memory.neighbours))
        return memory

    monkeypatch.setattr(HGrailAgent, "_novelty_memory", spy)
    while run.epoch < 30:
        run.step()
    assert kinds == {(True, 5), (False, 0)}


def test_feasible_only_chooses_among_goals_reached_from_a_subset_of_the_flags():
    """feasible_only: goal 2, reached only once goals 0 and 1 held, is not tried while goal 1 is false."""
    from hgrail.agent.competence import Competence
    from hgrail.agent.subgoal_selector import SubGoalSelector

    competence, selector = Competence(), SubGoalSelector()  # feasible_only acts in the agent's call
    for _ in range(3):
        competence.add_goal()
        selector.add_goal()
    competence.update(0, 0b000, 1.0)
    competence.update(1, 0b000, 1.0)
    competence.update(2, 0b011, 1.0)
    assert competence.feasible(0b001) == 0b011 and competence.feasible(0b011) == 0b111
    rng = np.random.default_rng(0)
    assert {selector.select(2, 0b001, 0.0, rng, competence.feasible(0b001)) for _ in range(50)} == {1}
    assert {selector.select(2, 0b001, 0.0, rng) for _ in range(50)} == {1, 2}


def test_feasible_from_common_asks_only_for_the_flags_every_start_shared():
    """feasible_from_common: goal 2, reached once from {0, 1, 3} and once from {0, 1, 4}, is feasible wherever
    0 and 1 hold; without it, only from a superset of one of the two starts."""
    from hgrail.agent.competence import Competence

    competence = Competence()
    for _ in range(5):
        competence.add_goal()
    competence.update(2, 0b01011, 1.0)
    assert competence.feasible(0b00011) == 0 and competence.feasible(0b00011, common=True) == 0
    competence.update(2, 0b10011, 1.0)
    assert competence.feasible(0b00011) == 0 and competence.feasible(0b00011, common=True) == 0b00100
    assert competence.feasible(0b00001, common=True) == 0


def test_feasible_shaping_rewards_the_step_that_makes_the_top_goal_feasible():
    """feasible_shaping: gamma phi(s') - phi(s) joins the reward, phi = c where the top goal is feasible and
    0 once it holds (alpha 0.1, gamma 0.6, c 0.5)."""
    from hgrail.agent.subgoal_selector import SubGoalSelector, SubGoalSelectorConfig

    selector = SubGoalSelector(SubGoalSelectorConfig(feasible_shaping=0.5))
    for _ in range(3):
        selector.add_goal()
    feasible = lambda flags: 0b100 if flags & 0b010 else 0  # noqa: E731  (goal 2 needs goal 1)
    selector.update(2, 0b000, 1, 1.0, 0b010, feasible)  # into feasibility: 0.6 * 0.5 - 0
    assert selector.row(2, 0b000)[1] == pytest.approx(0.1 * 0.3)
    selector.update(2, 0b010, 0, 1.0, 0b011, feasible)  # feasible to feasible: 0.6 * 0.5 - 0.5
    assert selector.row(2, 0b010)[0] == pytest.approx(0.1 * -0.2)
    selector.update(2, 0b011, 2, 1.0, 0b111, feasible)  # reached: 1 + 0 - 0.5, no bootstrap
    assert selector.row(2, 0b011)[2] == pytest.approx(0.1 * 0.5)
    selector.update(2, 0b000, 0, 1.0, 0b001)  # no feasibility given: the plain update
    assert selector.row(2, 0b000)[0] == 0.0


def test_feasible_explore_draws_past_the_mask_at_its_rate():
    """feasible_explore: at 0 the agent never tries goal 2 before goal 1 holds; at 1 it ignores the mask."""
    import gymnasium as gym

    from hgrail.agent.agent import HGrailAgent
    from hgrail.agent.subgoal_selector import SubGoalSelectorConfig
    from hgrail.seeding import make_rngs

    spaces = gym.spaces.Dict({"perception": gym.spaces.Box(-1, 1, (3,)),
                              "image": gym.spaces.Box(0, 255, (4, 4, 3), np.uint8)})
    choices = {}
    for rate in (0.0, 1.0):
        config = AgentConfig(subgoal_selector=SubGoalSelectorConfig(feasible_explore=rate))
        agent = HGrailAgent(config, spaces, gym.spaces.Box(-1, 1, (2,)), make_rngs(0))
        for _ in range(3):
            agent.competence.add_goal()
            agent.subgoal_selector.add_goal()
        for goal, start in ((0, 0b000), (1, 0b000), (2, 0b011)):
            agent.competence.update(goal, start, 1.0)
        agent.flags = 0b001
        choices[rate] = {agent._select_subgoal(2) for _ in range(50)}
    assert choices == {0.0: {1}, 1.0: {1, 2}}


def test_a_negative_next_to_a_later_success_takes_its_label():
    """relabel_radius: the goal was reached from there after all; far negatives stay 0."""
    from hgrail.agent.experts import ExpertConfig, UtilityModel

    u = UtilityModel(2, ExpertConfig(relabel_radius=0.1), np.random.default_rng(0))
    u.add(np.array([[0.0, 0.0], [1.0, 1.0]]), np.zeros(2))
    u.add_trace(np.array([[0.05, 0.0], [0.5, 0.5]]), np.array([0.9, 1.0]))
    assert u._y[:4].tolist() == [0.9, 0.0, 0.9, 1.0]


def test_slot_dropout_makes_objects_read_absent_in_training_only():
    """slot_dropout: each object's slot (rows of the env's perception_slots) reads the sentinel 0 in a
    share of the minibatch rows close to the setting; the stored perceptions are untouched."""
    from hgrail.agent.experts import ExpertConfig, UtilityModel
    from hgrail.envs import make_env

    env = make_env("rldm2025-tabletop")
    slots = env.unwrapped.perception_slots
    n = len(slots)
    assert slots.shape == (n, 4 * n + 3 + 1) and (slots.sum(axis=1) == 4).all() and (slots.sum(axis=0) <= 1).all()
    u = UtilityModel(slots.shape[1], ExpertConfig(slot_dropout=0.25), np.random.default_rng(0), slots)
    x = np.ones((4000, slots.shape[1]))
    kept = x.copy()
    u._drop_slots(x, np.random.default_rng(1))
    absent = (x @ slots.T) == 0  # rows x objects that read absent
    assert 0.23 < absent.mean() < 0.27 and ((x == 0) | (x == 1)).all()
    assert np.array_equal(x[:, slots.sum(axis=0) == 0], kept[:, slots.sum(axis=0) == 0])  # lights, force
    assert UtilityModel(slots.shape[1], ExpertConfig(), np.random.default_rng(0), slots).slots is None


def test_recent_share_draws_from_what_came_after_the_change():
    """recent_share: uniform before any change; with share 1, every minibatch row comes from the
    perceptions stored after the agent saw the scene change."""
    from hgrail.agent.experts import ExpertConfig, UtilityModel

    u = UtilityModel(1, ExpertConfig(recent_share=1.0, buffer_size=200), np.random.default_rng(0))
    seen: list = []
    u._sgd_step = lambda x, y: seen.append(x[:, 0].copy()) or np.full(len(y), 0.5)
    u.add(np.arange(250.0)[:, None], np.ones(250))  # the ring holds 50..249
    u.train(np.random.default_rng(1))
    assert np.concatenate(seen).min() < 100
    u.scene_changed()
    u.add(np.arange(250.0, 300.0)[:, None], np.ones(50))
    seen.clear()
    u.train(np.random.default_rng(1))
    assert np.concatenate(seen).min() >= 250 and np.concatenate(seen).max() == 299


def test_slot_dropout_needs_an_env_with_object_slots():
    """On an env without objects in its perception, slot_dropout is an error, not a silent no-op."""
    from hgrail.config import ConfigError

    on = apply_overrides(AgentConfig(), {"experts.slot_dropout": 0.2})
    with pytest.raises(ConfigError, match="perception_slots"):
        run_experiment(ExperimentConfig(scenario="icdl2022-reach", epochs=2, agent=on))


def test_feasible_slack_allows_a_goal_where_one_goal_of_its_start_is_missing():
    competence = Competence()
    competence.add_goal()
    assert competence.update(0, 0b1110, 1.0)  # goal 0 reached where goals 1, 2 and 3 held
    assert competence.feasible(0b1110) == competence.feasible(0b1111) == 1
    assert competence.feasible(0b0110) == 0  # goal 3 is missing
    assert competence.feasible(0b0110, slack=1) == competence.feasible(0b0111, slack=1) == 1
    assert competence.feasible(0b0100, slack=1) == 0  # two are missing
    assert competence.feasible(0b0100, common=True, slack=2) == 1
