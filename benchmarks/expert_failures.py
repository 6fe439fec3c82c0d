"""Why test epochs fail: at every evaluation, how each expert's test trials ended, and its data.

For every ground-truth goal scoring below 0.8 at an evaluation, prints the expert's success traces,
its buffer (positive and zero labels), its competence, and how its frozen test trials ended since the
previous evaluation: reached, anti-trace, timeout, or another goal's flag changed, each split by whether
the expert was trusted (``min_traces``). This is the diagnostic behind docs/results/dev/README.md.
It reads the goal map (ground truth) to name the goals, so it is a diagnostic, not part of the agent.

    python benchmarks/expert_failures.py --scenario docs/results/dev/dev-102.toml --seed 10 --epochs 400
    python benchmarks/expert_failures.py --seed 10 --set agent.world_model=exact
"""

from __future__ import annotations

import argparse
import collections

from hgrail.agent.agent import HGrailAgent
from hgrail.agent.goal_matching import holds
from hgrail.config import ExperimentConfig, apply_overrides, system_config
from hgrail.experiment.driver import Run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="rldm2025-tabletop")
    parser.add_argument("--system", default="hgrail")
    parser.add_argument("--seed", type=int, default=10)
    parser.add_argument("--epochs", type=int, default=0)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    config = ExperimentConfig(scenario=args.scenario, system=args.system, seed=args.seed, epochs=args.epochs,
                              agent=system_config(args.system))
    run = Run(apply_overrides(config, dict(kv.split("=", 1) for kv in args.set)))
    endings: collections.Counter = collections.Counter()
    original = HGrailAgent.run_trial

    def run_trial(agent, env, subgoal, top, visited=None):  # count how frozen test trials end
        record = original(agent, env, subgoal, top, visited)
        if not agent.learning and subgoal is not None:
            if holds(record.end, subgoal):
                why = "reached"
            elif record.end != record.start:
                why = "other flag"
            else:
                why = "timeout" if record.steps >= agent.config.max_trial_steps else "anti-trace"
            endings[(subgoal, why, agent.utilities[subgoal].trusted)] += 1
        return record

    HGrailAgent.run_trial = run_trial
    while not run.done:
        epoch = run.epoch
        run.step()
        if epoch % run.config.eval_every and epoch != run.epochs:
            continue
        scores = {r["goal"]: r["score"] for r in run.result.evaluation if r["epoch"] == epoch}
        print(epoch, " ".join(f"{g}:{s:.1f}" for g, s in scores.items()))
        mine = {gt: a for a, gt in sorted(run.result.goal_map.items(), reverse=True)}
        for goal, score in scores.items():
            if goal not in mine or score >= 0.8:
                continue
            a = mine[goal]
            u = run.agent.utilities[a]
            n = min(u._n, u.config.buffer_size)
            ends = {why + ("" if trusted else " (untrusted)"): k for (g, why, trusted), k in endings.items()
                    if g == a}
            print(f"   {goal}: traces {u.n_traces}, buffer {n} ({int((u._y[:n] > 0).sum())} positive, "
                  f"{int((u._y[:n] == 0).sum())} zero), competence {run.agent.competence.competence(a):.2f}, "
                  f"test trials: {ends}")
        endings.clear()


if __name__ == "__main__":
    main()
