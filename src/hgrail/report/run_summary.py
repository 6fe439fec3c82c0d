"""One finished run in a few lines (printed at the end of ``hgrail run``): needs no plotting extra."""

from __future__ import annotations

from ..config import ExperimentConfig
from ..experiment.driver import RunResult

__all__ = ["summary"]


def summary(config: ExperimentConfig, result: RunResult) -> str:
    """A finished run in a few lines: per ground-truth goal, its discovery epoch and its test score at
    the last evaluation of each phase; then the mean competence over the discoverable goals."""
    found: dict[str, int] = {}
    for e in result.events:
        if e["kind"] == "discovery" and e["ground_truth"]:
            found.setdefault(e["ground_truth"], e["epoch"])
    last_of_phase: dict[int, int] = {}
    for r in result.evaluation:
        last_of_phase[r["phase"]] = max(last_of_phase.get(r["phase"], -1), r["epoch"])
    score = {(r["epoch"], r["goal"]): r["score"] for r in result.evaluation}
    goals = sorted({r["goal"] for r in result.evaluation})
    width = max([4, *map(len, goals)]) + 1  # goal names of generated or user scenarios can be long
    header = f"{'goal':<{width}} {'discovered':<10}" + "".join(f" score@{ep:<5}" for ep in last_of_phase.values())
    lines = [f"{config.system} on {config.scenario}, seed {config.seed}: {len(result.epochs)} epochs, "
             f"{result.env_steps:,} training + {result.eval_steps:,} test steps in {result.wall_time:.1f} s",
             header]
    for g in goals:
        cells = "".join(f" {score[(ep, g)]:<11.1f}" if (ep, g) in score else f" {'absent':<11}"
                        for ep in last_of_phase.values())
        lines.append(f"{g:<{width}} {str(found.get(g, 'never')):<10}{cells}")
    means = [sum(v) / len(v) for ep in last_of_phase.values()
             if (v := [r["score"] for r in result.evaluation if r["epoch"] == ep])]
    lines.append(f"{'mean':<{width}} " + " " * 10 + "".join(f" {m:<11.2f}" for m in means))
    return "\n".join(lines)
