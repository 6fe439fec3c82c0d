"""The experiment driver (SPEC §7): phase schedule, training epochs, frozen evaluations, run records.

A :class:`Run` advances one epoch per :meth:`Run.step` and can be pickled between steps (the
checkpoint of :mod:`hgrail.experiment.checkpoint`), so a resumed run computes exactly what an
uninterrupted one does.

Evaluation every ``eval_every`` epochs (and at the end): with learning frozen, for every ground-truth
goal present in the current phase, ``eval_epochs`` test epochs with the agent goal mapped to it as top
goal; score = fraction of test epochs in which the ground-truth goal became true. An undiscovered goal
scores 0. The env state and the agent's generators are set aside around an evaluation, so evaluating
never changes what training does.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from ..agent.agent import EpochRecord, HGrailAgent
from ..agent.motivation_selector import COMPETENCE
from ..agent.subgoal_selector import greedy_chain
from ..config import AgentConfig, ConfigError, ExperimentConfig
from ..envs import label_horizon, make_env, world_model_kind
from ..scenarios import Scenario, load_scenario
from ..seeding import make_rngs
from .given import EnvForwardModel, given_goals
from .ground_truth import GroundTruthRecorder
from .oracle import OracleSkills

__all__ = ["RunResult", "Run", "run_experiment", "run_to_end", "RunObserver", "scaled_phase_starts"]


@dataclass
class RunResult:
    """Rows of the run's tables (one dict per row) and summary figures."""

    epochs: list[dict[str, Any]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    evaluation: list[dict[str, Any]] = field(default_factory=list)
    goal_map: dict[int, str] = field(default_factory=dict)  #: agent goal -> ground-truth goal
    wall_time: float = 0.0
    env_steps: int = 0  #: training steps
    eval_steps: int = 0  #: steps of the frozen test epochs
    world_model: str = ""  #: what the agent plans with: exact (the env's own model) or learned


def scaled_phase_starts(scenario: Scenario, epochs: int) -> list[int]:
    """Phase start epochs scaled to a run of ``epochs`` (the scenario's own length gives them unchanged)."""
    return [round(p.start_epoch * epochs / scenario.epochs) for p in scenario.phases]


class Run:
    """One system on one scenario with one seed, advanced epoch by epoch."""

    def __init__(self, config: ExperimentConfig, robot: str | None = None) -> None:
        self.config = config
        self.robot = robot  #: robot file: the run drives a real (or simulated) UR5e cell
        self.scenario = load_scenario(config.scenario)
        self.epochs = config.epochs or self.scenario.epochs
        self.starts = scaled_phase_starts(self.scenario, self.epochs)
        agent_seed, eval_seed = np.random.SeedSequence(config.seed).spawn(2)
        rngs = make_rngs(agent_seed)
        self.env = self._make_env()
        self.result = RunResult()
        skills = None
        if config.agent.skills == "oracle":  # the diagnostic upper bound: reads ground truth by design
            skills = OracleSkills(self.env.unwrapped, self.scenario, self.result.goal_map).make
        self.agent = HGrailAgent(self._agent_config(), self.env.observation_space, self.env.action_space, rngs,
                                 world_model=self._exact_model(), skills=skills, slots=self._slots())
        self._record_world_model()
        self.env.reset(seed=rngs.env)
        self.eval_rngs = make_rngs(eval_seed)
        self.eval_candidates = self.agent.candidate_pool()
        self.phase = -1
        self.epoch = 0  #: the next epoch to run
        if config.agent.goals == "given":
            self.agent.preload_goals(given_goals(self.env, self.scenario, config.agent.goal_discovery))
            for i, goal in enumerate(self.scenario.goals):
                self.result.goal_map[i] = goal.name
                self.result.events.append(_event(0, "discovery", goal=i, ground_truth=goal.name, detail="given"))

    def _agent_config(self) -> AgentConfig:
        """The agent's config, with the env's label horizon for ``experts.trace_length = 0``."""
        experts = self.config.agent.experts
        horizon = label_horizon(experts.trace_length, self.env.unwrapped)
        return replace(self.config.agent, experts=replace(experts, trace_length=horizon))

    def _record_world_model(self) -> None:
        self.result.world_model = "exact" if isinstance(self.agent.world_model, EnvForwardModel) else "learned"

    def _slots(self) -> np.ndarray | None:
        """The env's object slots (``experts.slot_dropout`` needs them)."""
        slots = getattr(self.env.unwrapped, "perception_slots", None)
        if slots is None and self.config.agent.experts.slot_dropout:
            raise ConfigError(f"agent.experts.slot_dropout needs objects in the perception; env "
                              f"{self.scenario.env!r} has no perception_slots: leave it at 0")
        return slots

    def _exact_model(self) -> EnvForwardModel | None:
        if world_model_kind(self.config.agent.world_model, self.env.unwrapped) != "exact":
            return None
        if not hasattr(self.env.unwrapped, "predict_perception"):
            raise ConfigError(f"agent.world_model=exact: env {self.scenario.env!r} has no exact forward model; "
                              "use agent.world_model=learned")
        return EnvForwardModel(self.env)

    @property
    def done(self) -> bool:
        return self.epoch > self.epochs

    def step(self) -> None:
        """Apply the schedule, evaluate when due, then train one epoch (the last step only evaluates)."""
        t0 = time.perf_counter()
        epoch = self.epoch
        phase = max(i for i, s in enumerate(self.starts) if s <= min(epoch, self.epochs - 1))
        if phase != self.phase:
            self.phase = phase
            self.env.set_phase(phase)
            self.result.events.append(_event(epoch, "scenario_change", phase=phase))
        if epoch % self.config.eval_every == 0 or epoch == self.epochs:
            self._evaluate(epoch)
        if epoch < self.epochs:
            record = self.agent.run_epoch(self.env, epoch)
            self._record_epoch(record)
        self.epoch += 1
        self.result.wall_time += time.perf_counter() - t0
        self.result.env_steps = self.env.steps

    def progress(self) -> dict[str, Any]:
        """Epoch, goals discovered, share of discovery epochs (last 50) and the latest competence."""
        recent = self.result.epochs[-50:]
        last = self.result.evaluation[-1]["epoch"] if self.result.evaluation else -1
        scores = [r["score"] for r in self.result.evaluation if r["epoch"] == last]
        share = sum(r["motivation"] != COMPETENCE for r in recent) / len(recent) if recent else 1.0
        return {"epoch": min(self.epoch, self.epochs), "epochs": self.epochs, "goals": len(self.agent.grm),
                "discovery_share": share, "competence": float(np.mean(scores)) if scores else 0.0}

    # --- records ------------------------------------------------------------------------------
    def _record_epoch(self, record: EpochRecord) -> None:
        result = self.result
        for d in record.discoveries:
            events = self.env.events_at.get(d.step, ())
            if events:
                result.goal_map[d.goal] = events[0]
            result.events.append(_event(record.epoch, "discovery", goal=d.goal,
                                        ground_truth=events[0] if events else ""))
        result.events.append(_event(record.epoch, "motivation", motivation=record.motivation))
        result.epochs.append({
            "epoch": record.epoch, "phase": self.phase, "motivation": record.motivation,
            "goal": -1 if record.goal is None else record.goal, "start_state": record.start_state,
            "trials": len(record.trials), "success": record.success, "steps": record.steps,
            "discovered": len(record.discoveries), "temperature": record.temperature,
        })

    def _evaluate(self, epoch: int) -> None:
        """Frozen test epochs for every ground-truth goal present in the current phase."""
        agent, env, result = self.agent, self.env, self.result
        saved_env, steps = env.get_state(), env.steps
        agent_goal = {gt: a for a, gt in sorted(result.goal_map.items(), reverse=True)}
        with agent.frozen(self.eval_rngs, self.eval_candidates):
            for goal in self.scenario.goals:
                if self.scenario.goal_present(goal, self.phase):
                    self._evaluate_goal(epoch, goal.name, agent_goal.get(goal.name))
        result.eval_steps += env.steps - steps
        # Forget the test epochs' steps: the agent's and the recorder's step counts stay aligned.
        env.set_state(saved_env)

    def _evaluate_goal(self, epoch: int, name: str, mine: int | None) -> None:
        """``eval_epochs`` test epochs with agent goal ``mine`` (None: undiscovered, scores 0) as top goal."""
        agent, env, result = self.agent, self.env, self.result
        successes = 0
        if mine is not None:
            for _ in range(self.config.eval_epochs):
                agent.run_epoch(env, epoch, top=mine)
                successes += name in env.achieved
            chain = ">".join(result.goal_map.get(k, f"#{k}") for k in greedy_chain(agent.subgoal_selector, mine))
            result.events.append(_event(epoch, "curriculum", goal=mine, ground_truth=name, phase=self.phase,
                                        detail=chain))
        result.evaluation.append({"epoch": epoch, "phase": self.phase, "goal": name,
                                  "agent_goal": -1 if mine is None else mine,
                                  "score": successes / self.config.eval_epochs})

    # --- checkpoints: the env is stored as its exact state, and rebuilt --------------------------
    def _make_env(self) -> GroundTruthRecorder:
        # The bare env: gymnasium.make's order-enforcing wrapper costs more per step than it protects here.
        env = make_env(self.scenario, robot=getattr(self, "robot", None), image_noise=self.config.image_noise)
        return GroundTruthRecorder(env.unwrapped)

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        env = state.pop("env")
        state["env_state"] = env.get_state()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        env_state = state.pop("env_state")
        self.__dict__.update(state)
        self.env = self._make_env()
        self.env.set_state(env_state)
        if isinstance(self.agent.world_model, EnvForwardModel):
            self.agent.world_model.bind(self.env)
        self._record_world_model()  # a checkpoint of a version before the field


def _event(epoch: int, kind: str, **fields: Any) -> dict[str, Any]:
    row = {"epoch": epoch, "kind": kind, "goal": -1, "ground_truth": "", "motivation": "", "phase": -1,
           "detail": ""}
    row.update(fields)
    return row


def run_experiment(config: ExperimentConfig, progress: Callable[[dict[str, Any]], None] | None = None) -> RunResult:
    """Run one system on one scenario to the end; return the rows of its tables."""
    return run_to_end(Run(config), progress)


class RunObserver(Protocol):
    """A side output of a run (the live file, TensorBoard): reads the run after each step, never changes it."""

    def observe(self, run: Run) -> None: ...

    def close(self, run: Run) -> None: ...


def run_to_end(run: Run, progress: Callable[[dict[str, Any]], None] | None = None,
               observers: Sequence[RunObserver] = ()) -> RunResult:
    """Advance ``run`` to its end, calling ``progress(run.progress())`` after every step but the last and
    every observer after every step; the observers are closed at the end, or when the run stops."""
    try:
        while not run.done:
            run.step()
            for observer in observers:
                observer.observe(run)
            if progress is not None and not run.done:
                progress(run.progress())
    finally:
        for observer in observers:
            observer.close(run)
    return run.result
