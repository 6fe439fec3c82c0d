"""The discrete side of a scenario: what can light, be held or be placed, and when (SPEC §3, §4).

The environments decide *where* the end effector touches something (geometry); this module decides
*what then happens* (a button lights, the cylinder is grasped or released into a box) given the
phase's preconditions and exclusions. The scenario validator uses the same rules to prove that every
goal is reachable, so the check and the simulation can never disagree.

Our choices, where SPEC.md is silent: buttons (and balls) latch until a full reset; a cylinder placed
in a box stays there until a full reset (it sits below the rim, out of the gripper's reach); a button
with no goal attached lights without a precondition.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

from .formula import Formula, evaluate

__all__ = ["WorldState", "Contact", "PhaseRules", "WorldRules", "START"]


class WorldState(NamedTuple):
    """Discrete state of the scene; arm position excluded."""

    lit: frozenset[str] = frozenset()  #: buttons and balls that are lit
    held: str | None = None  #: the cylinder in the gripper, if any
    placed: frozenset[tuple[str, str]] = frozenset()  #: (cylinder, box) pairs


START = WorldState()

# A contact is what the geometry reports: ("press", button), ("touch", ball), ("grab", cylinder)
# or ("place", cylinder, box).
Contact = tuple[str, ...]


@dataclass(frozen=True)
class PhaseRules:
    """Preconditions, exclusions and absent objects of one phase."""

    absent: frozenset[str]
    requires: dict[str, Formula]
    exclusive: tuple[frozenset[str], ...]


class WorldRules:
    """Transition rules of the discrete scene for a list of goals.

    Parameters
    ----------
    goals
        ``(name, event)`` pairs in scenario order; an event is a tuple such as ``("press", "orange_button")``.
    """

    def __init__(self, goals: list[tuple[str, tuple[str, ...]]]) -> None:
        self.goal_names = [name for name, _ in goals]
        self.events = [event for _, event in goals]
        self._goal_of_event = {event: name for name, event in goals}

    def holds(self, event: tuple[str, ...], state: WorldState) -> bool:
        """Whether an event's effect holds in ``state``."""
        verb = event[0]
        if verb in ("press", "touch"):
            return event[1] in state.lit
        if verb == "grab":
            return state.held == event[1]
        return (event[1], event[2]) in state.placed

    def flags(self, state: WorldState) -> tuple[bool, ...]:
        """Ground-truth goal flags, in goal order."""
        return tuple(self.holds(event, state) for event in self.events)

    def holding(self, state: WorldState) -> set[str]:
        """Names of the goals that hold in ``state``."""
        return {n for n, e in zip(self.goal_names, self.events) if self.holds(e, state)}

    def allowed(self, goal: str, state: WorldState, rules: PhaseRules) -> bool:
        """Whether ``goal`` may become true now: its precondition holds and no exclusive partner does."""
        holding = self.holding(state)
        if not evaluate(rules.requires.get(goal, True), holding):
            return False
        return not any(goal in group and (group - {goal}) & holding for group in rules.exclusive)

    def apply(self, state: WorldState, contact: Contact, rules: PhaseRules) -> WorldState | None:
        """The state after ``contact``, or None when nothing happens."""
        if any(name in rules.absent for name in contact[1:]):
            return None
        nxt = self._effect(state, contact)
        if nxt is None:
            return None
        goal = self._goal_of_event.get(contact)
        if goal is not None and not self.allowed(goal, state, rules):
            return None
        return nxt

    @staticmethod
    def _effect(state: WorldState, contact: Contact) -> WorldState | None:
        verb, obj = contact[0], contact[1]
        if verb in ("press", "touch"):
            return None if obj in state.lit else state._replace(lit=state.lit | {obj})
        if verb == "grab":
            in_box = any(cyl == obj for cyl, _ in state.placed)
            return None if state.held is not None or in_box else state._replace(held=obj)
        if state.held != obj:
            return None
        return state._replace(held=None, placed=state.placed | {(obj, contact[2])})

    def reachable_goals(self, contacts: list[Contact], rules: PhaseRules) -> set[str]:
        """Goals that hold in some state reachable from :data:`START` (breadth-first search).

        When no formula uses ``not`` and nothing is exclusive, lighting more buttons never blocks a goal,
        so every state is first closed under the presses it allows: the search then visits a handful of
        states instead of every subset of buttons (exact, and fast for scenarios with many buttons).
        """
        monotone = not rules.exclusive and all("not" not in _ops(f) for f in rules.requires.values())
        presses = [c for c in contacts if c[0] in ("press", "touch")]
        close = (lambda st: self._closure(st, presses, rules)) if monotone else (lambda st: st)
        start = close(START)
        seen, queue, reached = {start}, deque([start]), set()
        while queue:
            state = queue.popleft()
            reached |= self.holding(state)
            for contact in contacts:
                nxt = self.apply(state, contact, rules)
                if nxt is not None:
                    nxt = close(nxt)
                    if nxt not in seen:
                        seen.add(nxt)
                        queue.append(nxt)
        return reached

    def _closure(self, state: WorldState, presses: list[Contact], rules: PhaseRules) -> WorldState:
        changed = True
        while changed:
            changed = False
            for contact in presses:
                nxt = self.apply(state, contact, rules)
                if nxt is not None:
                    state, changed = nxt, True
        return state


def _ops(formula: Formula) -> set[str]:
    """The operators a formula uses."""
    if not isinstance(formula, tuple):
        return set()
    return {formula[0]}.union(*(_ops(part) for part in formula[1:]))
