"""The experiment driver (SPEC §7): phase schedule, training epochs, frozen evaluations, run records.

Evaluation every ``eval_every`` epochs (and at the end): with learning frozen, for every ground-truth
goal present in the current phase, ``eval_epochs`` test epochs with the agent goal mapped to it as top
goal; score = fraction of test epochs in which the ground-truth goal became true. An undiscovered goal
scores 0. The env state and the agent's generators are set aside around an evaluation, so evaluating
never changes what training does.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..agent.agent import EpochRecord, HGrailAgent
from ..config import ExperimentConfig
from ..envs import make_env
from ..scenarios import Scenario, load_scenario
from ..seeding import make_rngs
from .ground_truth import GroundTruthRecorder

__all__ = ["RunResult", "run_experiment", "scaled_phase_starts"]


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


def scaled_phase_starts(scenario: Scenario, epochs: int) -> list[int]:
    """Phase start epochs scaled to a run of ``epochs`` (the scenario's own length gives them unchanged)."""
    return [round(p.start_epoch * epochs / scenario.epochs) for p in scenario.phases]


def run_experiment(config: ExperimentConfig, progress: Callable[[dict[str, Any]], None] | None = None) -> RunResult:
    """Run one system on one scenario; return the rows of ``epochs``, ``events`` and ``evaluation``."""
    scenario = load_scenario(config.scenario)
    epochs = config.epochs or scenario.epochs
    starts = scaled_phase_starts(scenario, epochs)
    root = np.random.SeedSequence(config.seed)
    agent_seed, eval_seed = root.spawn(2)
    rngs = make_rngs(agent_seed)
    env = GroundTruthRecorder(make_env(scenario, image_noise=config.image_noise))
    agent = HGrailAgent(config.agent, env.observation_space, env.action_space, rngs)
    env.reset(seed=rngs.env)
    result, phase, t0 = RunResult(), -1, time.perf_counter()
    eval_rngs = make_rngs(eval_seed)
    for epoch in range(epochs + 1):
        now = max(i for i, s in enumerate(starts) if s <= min(epoch, epochs - 1))
        if now != phase:
            phase = now
            env.unwrapped.set_phase(phase)
            result.events.append(_event(epoch, "scenario_change", phase=phase))
        if epoch % config.eval_every == 0 or epoch == epochs:
            _evaluate(agent, env, scenario, phase, epoch, config, eval_rngs, result)
        if epoch == epochs:
            break
        record = agent.run_epoch(env, epoch)
        _record_epoch(record, env, phase, result)
        if progress is not None:
            progress(_progress(epoch, epochs, agent, result))
    result.wall_time = time.perf_counter() - t0
    result.env_steps = env.steps
    return result


def _record_epoch(record: EpochRecord, env: GroundTruthRecorder, phase: int, result: RunResult) -> None:
    for d in record.discoveries:
        events = env.events_at.get(d.step, ())
        if events:
            result.goal_map[d.goal] = events[0]
        result.events.append(_event(record.epoch, "discovery", goal=d.goal, ground_truth=events[0] if events else ""))
    result.events.append(_event(record.epoch, "motivation", motivation=record.motivation))
    result.epochs.append({
        "epoch": record.epoch, "phase": phase, "motivation": record.motivation,
        "goal": -1 if record.goal is None else record.goal, "start_state": record.start_state,
        "trials": len(record.trials), "success": record.success, "steps": record.steps,
        "discovered": len(record.discoveries),
    })


def _event(epoch: int, kind: str, **fields: Any) -> dict[str, Any]:
    row = {"epoch": epoch, "kind": kind, "goal": -1, "ground_truth": "", "motivation": "", "phase": -1}
    row.update(fields)
    return row


def _evaluate(agent: HGrailAgent, env: GroundTruthRecorder, scenario: Scenario, phase: int, epoch: int,
              config: ExperimentConfig, eval_rngs, result: RunResult) -> None:
    """Frozen test epochs for every ground-truth goal present in ``phase``."""
    saved_env, saved_rngs, saved_steps = env.unwrapped.get_state(), agent.rngs, agent.steps
    agent.learning, agent.rngs = False, eval_rngs
    agent_goal = {gt: a for a, gt in sorted(result.goal_map.items(), reverse=True)}
    for goal in scenario.goals:
        if not scenario.goal_present(goal, phase):
            continue
        mine = agent_goal.get(goal.name)
        successes = 0
        if mine is not None:
            for _ in range(config.eval_epochs):
                agent.run_epoch(env, epoch, top=mine)
                successes += goal.name in env.achieved
        result.evaluation.append({"epoch": epoch, "phase": phase, "goal": goal.name,
                                  "agent_goal": -1 if mine is None else mine,
                                  "score": successes / config.eval_epochs})
    env.unwrapped.set_state(saved_env)
    agent.learning, agent.rngs, agent.steps = True, saved_rngs, saved_steps
    result.eval_steps += env.steps - saved_steps
    # Forget the test epochs' steps: the agent's and the recorder's step counts stay aligned.
    env.steps = saved_steps
    env.events_at = {k: v for k, v in env.events_at.items() if k <= saved_steps}


def _progress(epoch: int, epochs: int, agent: HGrailAgent, result: RunResult) -> dict[str, Any]:
    recent = result.epochs[-50:]
    scores = [r["score"] for r in result.evaluation if r["epoch"] == result.evaluation[-1]["epoch"]]
    return {"epoch": epoch + 1, "epochs": epochs, "goals": len(agent.grm),
            "discovery_share": sum(r["motivation"] == "discovery" for r in recent) / len(recent),
            "competence": float(np.mean(scores)) if scores else 0.0}
