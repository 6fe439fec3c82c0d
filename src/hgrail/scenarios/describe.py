"""A scenario as text (``hgrail scenario show``): its goals and each phase's dependency graph."""

from __future__ import annotations

from .schema import Scenario

__all__ = ["describe"]


def describe(scenario: Scenario) -> str:
    """Goals and, per phase, each goal's precondition: the dependency graph as text."""
    lines = [f"{scenario.name} (env {scenario.env}, {scenario.epochs} epochs)", "goals:"]
    lines += [f"  {g.name:<4} {g.description:<32} [{' '.join(g.event)}]" for g in scenario.goals]
    bounds = [p.start_epoch for p in scenario.phases] + [scenario.epochs]
    for k, phase in enumerate(scenario.phases):
        lines.append(f"phase {k}: epochs {bounds[k]}-{bounds[k + 1] - 1}"
                     + (f", absent: {', '.join(sorted(phase.absent))}" if phase.absent else ""))
        for goal in scenario.goals:
            if not scenario.goal_present(goal, k):
                lines.append(f"  {goal.name:<4} absent")
            else:
                lines.append(f"  {goal.name:<4} <- {phase.requires_text.get(goal.name, 'true')}")
        for group in phase.exclusive:
            lines.append(f"  exclusive: {' / '.join(sorted(group))}")
    return "\n".join(lines)
