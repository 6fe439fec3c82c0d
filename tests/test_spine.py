"""The spine calls the components in paper order (SPEC §2, §5), the agent freezes itself for an
evaluation, and the ground-truth recorder sets its own state aside."""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest

from hgrail.agent.agent import HGrailAgent
from hgrail.agent.config import AgentConfig
from hgrail.agent.goal_matching import holds, lowest_goal
from hgrail.agent.motivation_selector import COMPETENCE, DISCOVERY
from hgrail.envs import make_env
from hgrail.experiment.ground_truth import GroundTruthRecorder
from hgrail.seeding import make_rngs

N_OBS, FRAME = 3, (4, 4, 3)


class Fake:
    """Stands in for a component: every method call is logged as ``name.method`` and returns its script."""

    def __init__(self, name: str, log: list[str], **script) -> None:
        self._name, self._log, self._script = name, log, script

    def __getattr__(self, method: str):
        def call(*args, **kwargs):
            self._log.append(f"{self._name}.{method}")
            value = self._script.get(method)
            return value(*args) if callable(value) else value
        return call


class FakeEnv:
    """A still world: the same observation after every reset and step."""

    def __init__(self, log: list[str]) -> None:
        self.log = log
        self.obs = {"perception": np.zeros(N_OBS), "image": np.zeros(FRAME, np.uint8)}

    def reset(self, options=None):
        self.log.append("env.reset")
        return self.obs, {}

    def step(self, action):
        self.log.append("env.step")
        return self.obs, 0.0, False, False, {}


def spine(motivation: str) -> tuple[HGrailAgent, list[str]]:
    """An agent of one trial of one step per epoch whose every component is a logging fake."""
    log: list[str] = []
    spaces = gym.spaces.Dict({"perception": gym.spaces.Box(-1, 1, (N_OBS,)),
                              "image": gym.spaces.Box(0, 255, FRAME, np.uint8)})
    agent = HGrailAgent(AgentConfig(max_trial_steps=1, max_trials_per_epoch=1), spaces,
                        gym.spaces.Box(-1, 1, (2,)), make_rngs(0))
    agent.motivation_selector = Fake("motivation", log, select=motivation)
    agent.goal_selector = Fake("goal", log, select=0)
    agent.subgoal_selector = Fake("subgoal", log, select=0, tau=0.1)
    agent.competence = Fake("competence", log, competence=0.0, improvement=0.0, update=True, feasible=0)
    agent.state_selector = Fake("state", log, select=0)
    agent.candidates = Fake("candidates", log, draw=np.zeros((5, 2)))
    agent.world_model = Fake("world_model", log, predict=lambda x, a: np.zeros((len(a), N_OBS)))
    agent.utilities = [SimpleNamespace(trusted=False)]  # untrusted: the trial explores by novelty
    return agent, log


def test_a_competence_epoch_calls_the_components_in_paper_order():
    agent, log = spine(COMPETENCE)
    agent.run_epoch(FakeEnv(log), 0)
    assert log == [
        "env.reset",
        "motivation.select",  # 1. discovery or competence
        "goal.select",  # 2. the top goal
        "competence.competence", "subgoal.tau",  # its temperature, recorded
        "competence.feasible", "competence.competence", "subgoal.select",  # 3. the sub-goal from here
        "candidates.draw", "world_model.predict", "env.step", "world_model.learn",  # 4. its expert acts
        "competence.update", "subgoal.learn", "competence.improvement", "goal.update",  # the trial's outcome
        "competence.counts",  # a failure from where it was reached before: forget_contradicted counts it
        "subgoal.replay", "state.add",
        "competence.improvement", "goal.update",  # the epoch's top goal
    ]


def test_a_discovery_epoch_returns_explores_and_credits_its_start_state():
    agent, log = spine(DISCOVERY)
    agent.run_epoch(FakeEnv(log), 0)
    assert log == [
        "env.reset", "motivation.select",
        "state.select",  # where to start (start 0: nothing to return to)
        "candidates.draw", "world_model.predict", "env.step", "world_model.learn",  # novelty exploration
        "subgoal.replay", "state.add",  # no sub-goal attempted: nothing credited
        "motivation.update", "state.update",  # the value of discovery, the start state's discoveries
    ]


def test_a_frozen_agent_learns_nothing_and_gets_its_own_state_back():
    agent, log = spine(COMPETENCE)
    training_rngs, training_pool = agent.rngs, agent.candidates
    eval_rngs, eval_pool = make_rngs(1), Fake("eval_candidates", log, draw=np.zeros((5, 2)))
    with agent.frozen(eval_rngs, eval_pool):
        assert not agent.learning and agent.rngs is eval_rngs and agent.candidates is eval_pool
        agent.run_epoch(FakeEnv(log), 0, top=0)
    assert "eval_candidates.draw" in log and "candidates.draw" not in log
    assert not {"world_model.learn", "competence.update", "goal.update", "state.add"} & set(log)
    assert agent.learning and agent.rngs is training_rngs and agent.candidates is training_pool
    assert agent.steps == 0  # the frozen epoch's step is forgotten


def test_a_frozen_agent_is_restored_when_the_evaluation_fails():
    agent, _ = spine(COMPETENCE)
    with pytest.raises(RuntimeError), agent.frozen(make_rngs(1), agent.candidate_pool()):
        agent.steps = 7
        raise RuntimeError
    assert agent.learning and agent.steps == 0


def test_the_recorder_sets_its_state_aside():
    recorder = GroundTruthRecorder(make_env("rldm2025-tabletop").unwrapped)
    recorder.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (6, 3)).astype(np.float32)
    for a in actions[:5]:
        recorder.step(a)
    saved = recorder.get_state()
    first = recorder.step(actions[5])[0]
    recorder.events_at[99] = ("G1",)  # what later steps record ...
    recorder.achieved.add("G1")
    for a in actions:
        recorder.step(a)
    recorder.set_state(saved)  # ... is forgotten, and the world is where it was
    assert recorder.steps == 5 and 99 not in recorder.events_at and "G1" not in recorder.achieved
    again = recorder.step(actions[5])[0]
    assert np.array_equal(again["perception"], first["perception"]) and np.array_equal(again["image"], first["image"])


def test_flag_helpers_read_and_isolate_bits():
    assert [holds(0b1010, g) for g in range(4)] == [False, True, False, True]
    assert [lowest_goal(m) for m in (0b1, 0b1010, 0b1000, 1 << 40)] == [0, 1, 3, 40]
