"""Where ``subgoal_selector.forget_contradicted`` acts in one run, and what a goal's tests do with and without it.

Usage: python benchmarks/forget_probe.py --scenario S.toml --seed 6 --goals G7 G8 G9

Runs the scenario twice (the rule at its default and off) and prints, for each run, every retraction
(goal, epoch) the rule made, each named goal's discovery epoch and its test scores at every evaluation.
A diagnostic: it wraps ``Competence.retract`` and ``HGrailAgent.run_epoch`` to see when the rule fires.
"""

from __future__ import annotations

import argparse
from collections import defaultdict

from hgrail.agent.agent import HGrailAgent
from hgrail.agent.competence import Competence
from hgrail.config import ExperimentConfig, apply_overrides, system_config
from hgrail.experiment.driver import run_experiment

KEY = "subgoal_selector.forget_contradicted"


def run(scenario: str, seed: int, k: int | None) -> tuple[dict, list[tuple[int, int]]]:
    """One run (``k`` None: the default); the retractions (goal index, epoch) it made."""
    retractions: list[tuple[int, int]] = []
    epoch = [0]
    retract, run_epoch = Competence.retract, HGrailAgent.run_epoch

    def counting_retract(self, goal, start):
        retractions.append((goal, epoch[0]))
        retract(self, goal, start)

    def noting_run_epoch(self, env, at, *args, **kwargs):
        epoch[0] = at
        return run_epoch(self, env, at, *args, **kwargs)

    agent = system_config("hgrail") if k is None else apply_overrides(system_config("hgrail"), {KEY: k})
    Competence.retract, HGrailAgent.run_epoch = counting_retract, noting_run_epoch
    try:
        result = run_experiment(ExperimentConfig(scenario=scenario, seed=seed, agent=agent))
    finally:
        Competence.retract, HGrailAgent.run_epoch = retract, run_epoch
    return result, retractions


def report(label: str, result, retractions: list[tuple[int, int]], goals: list[str]) -> None:
    names = {e["goal"]: e["ground_truth"] for e in result.events if e["kind"] == "discovery"}
    found = {e["ground_truth"]: e["epoch"] for e in reversed(result.events) if e["kind"] == "discovery"}
    by_goal: dict[str, list[int]] = defaultdict(list)
    for goal, epoch in retractions:
        by_goal[names.get(goal, f"#{goal}")].append(epoch)
    print(f"\n{label}: {len(retractions)} retractions")
    for name, epochs in sorted(by_goal.items()):
        print(f"  {name}: at epochs {', '.join(map(str, epochs))}")
    for name in goals:
        scores = " ".join(f"{r['epoch']}:{r['score']:.1f}" for r in result.evaluation if r["goal"] == name)
        print(f"  {name} discovered at {found.get(name, 'never')}; tests {scores}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", required=True)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--goals", nargs="*", default=[])
    args = parser.parse_args()
    default = system_config("hgrail").subgoal_selector.forget_contradicted
    for label, k in ((f"{KEY} = {default} (the default)", None), (f"{KEY} = 0 (off)", 0)):
        report(label, *run(args.scenario, args.seed, k), args.goals)


if __name__ == "__main__":
    main()
