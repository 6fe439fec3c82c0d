"""Scenario files (SPEC §4): the TOML schema, its loader and its validation.

Every problem is reported as a :class:`ScenarioError` whose message is one line naming the file,
the key and the fix. Loading validates everything, so a :class:`Scenario` in memory is always valid.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .formula import Formula, FormulaError, names, parse
from .world import Contact, PhaseRules, WorldRules

__all__ = ["ObjectSpec", "GoalSpec", "PhaseSpec", "Scenario", "ScenarioError", "parse_scenario"]


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file, the key and the fix."""


ENV_KINDS = {
    "tabletop": {"button", "cylinder", "holder", "box"},
    "mujoco": {"button", "cylinder", "holder", "box"},  # the same tabletop, simulated in MuJoCo (issue 6)
    "reach2d": {"ball"},
}
# Footprint radius (half side for a square box) when an object gives no ``size``: our choice (metres
# on the tabletop; plane units for the ICDL-2022 balls, whose radius 40 is the authors').
DEFAULT_SIZE = {"button": 0.035, "cylinder": 0.025, "holder": 0.045, "box": 0.07, "ball": 40.0}
DEFAULT_WORKSPACE = {
    "tabletop": {"x": (-0.40, 0.40), "y": (0.30, 0.80), "z": (0.00, 0.30)},
    "mujoco": {"x": (-0.40, 0.40), "y": (0.30, 0.80), "z": (0.00, 0.30)},
    "reach2d": {"x": (100.0, 2400.0), "y": (50.0, 800.0)},
}
# verb -> kinds of its arguments
EVENT_ARGS = {"press": ("button",), "grab": ("cylinder",), "place": ("cylinder", "box"), "touch": ("ball",)}

_TOP_KEYS = {"name", "env", "epochs", "description", "workspace", "object", "goal", "phase"}
_OBJECT_KEYS = {"name", "kind", "color", "shape", "position", "size"}
_GOAL_KEYS = {"name", "description", "event"}
_PHASE_KEYS = {"start_epoch", "absent", "exclusive", "requires"}


@dataclass(frozen=True)
class ObjectSpec:
    """One object on the table (or ball on the plane)."""

    name: str
    kind: str
    position: tuple[float, float]
    size: float
    color: str = ""
    shape: str = ""


@dataclass(frozen=True)
class GoalSpec:
    """One ground-truth goal: the event that makes it true."""

    name: str
    description: str
    event: tuple[str, ...]


@dataclass(frozen=True)
class PhaseSpec:
    """One phase of the schedule, from ``start_epoch`` until the next phase starts."""

    start_epoch: int
    absent: frozenset[str]
    exclusive: tuple[frozenset[str], ...]
    requires: dict[str, Formula]
    requires_text: dict[str, str] = field(default_factory=dict)

    def rules(self) -> PhaseRules:
        """The phase as world rules."""
        return PhaseRules(self.absent, self.requires, self.exclusive)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario."""

    name: str
    env: str
    epochs: int
    objects: tuple[ObjectSpec, ...]
    goals: tuple[GoalSpec, ...]
    phases: tuple[PhaseSpec, ...]
    workspace: dict[str, tuple[float, float]]
    description: str = ""
    source: str = "<string>"
    text: str = field(default="", repr=False)  #: the TOML it was parsed from (kept in run folders)

    def phase_index(self, epoch: int) -> int:
        """Index of the phase that holds at ``epoch``."""
        return max(i for i, p in enumerate(self.phases) if p.start_epoch <= epoch)

    def object(self, name: str) -> ObjectSpec:
        """The object called ``name``."""
        return next(o for o in self.objects if o.name == name)

    def goal_present(self, goal: GoalSpec, phase: int) -> bool:
        """Whether every object of a goal is on the table in ``phase``."""
        return not set(goal.event[1:]) & self.phases[phase].absent

    def world_rules(self) -> WorldRules:
        """The discrete transition rules of this scenario."""
        return WorldRules([(g.name, g.event) for g in self.goals])

    def contacts(self) -> list[Contact]:
        """Every contact the geometry could report in this scenario."""
        out: list[Contact] = []
        cylinders = [o.name for o in self.objects if o.kind == "cylinder"]
        boxes = [o.name for o in self.objects if o.kind == "box"]
        for obj in self.objects:
            if obj.kind in ("button", "ball"):
                out.append(("press" if obj.kind == "button" else "touch", obj.name))
        for cyl in cylinders:
            out.append(("grab", cyl))
            out.extend(("place", cyl, box) for box in boxes)
        return out


class _Checker:
    """Collects the context (file name) for one-line error messages."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, problem: str, fix: str) -> ScenarioError:
        return ScenarioError(f"{self.source}: {key}: {problem}; {fix}")

    def keys(self, table: Any, allowed: set[str], where: str) -> dict[str, Any]:
        if not isinstance(table, dict):
            raise self.fail(where, "expected a table", "see docs/scenarios.md for the schema")
        unknown = sorted(set(table) - allowed)
        if unknown:
            key = unknown[0] if unknown[0].isprintable() else repr(unknown[0])  # keep the message one line
            raise self.fail(f"{where}.{key}" if where else key, "unknown key",
                            f"use one of {', '.join(sorted(allowed))}")
        return table

    def require(self, table: dict[str, Any], key: str, kind: type | tuple[type, ...], where: str) -> Any:
        if key not in table:
            raise self.fail(f"{where}.{key}" if where else key, "missing", "add it (see docs/scenarios.md)")
        value = table[key]
        if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
            names_ = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
            raise self.fail(f"{where}.{key}" if where else key, f"expected {names_}, got {value!r}",
                            "fix its value")
        return value


def parse_scenario(text: str, source: str = "<string>") -> Scenario:
    """Parse and validate scenario TOML ``text``; ``source`` names the file in error messages."""
    check = _Checker(source)
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise check.fail("TOML", f"invalid TOML ({err})", "fix the syntax at that line") from None
    check.keys(raw, _TOP_KEYS, "")
    name = check.require(raw, "name", str, "")
    env = check.require(raw, "env", str, "")
    if env not in ENV_KINDS:
        raise check.fail("env", f"unknown env {env!r}", f"use one of {', '.join(sorted(ENV_KINDS))}")
    epochs = check.require(raw, "epochs", int, "")
    if epochs <= 0:
        raise check.fail("epochs", f"must be positive, got {epochs}", "give the run length in epochs (e.g. 1500)")
    workspace = _parse_workspace(check, raw.get("workspace", {}), env)
    objects = _parse_objects(check, raw.get("object", []), env, workspace)
    goals = _parse_goals(check, raw.get("goal", []), objects)
    phases = _parse_phases(check, raw.get("phase", []), epochs, objects, goals)
    scenario = Scenario(name, env, epochs, objects, goals, phases, workspace,
                        str(raw.get("description", "")), source, text)
    _check_reachable(check, scenario)
    return scenario


def _parse_workspace(check: _Checker, raw: Any, env: str) -> dict[str, tuple[float, float]]:
    defaults = DEFAULT_WORKSPACE[env]
    check.keys(raw, set(defaults), "workspace")
    out = dict(defaults)
    for axis, value in raw.items():
        ok = isinstance(value, list) and len(value) == 2 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
        if not ok or value[0] >= value[1]:
            raise check.fail(f"workspace.{axis}", f"expected finite [low, high] with low < high, got {value!r}",
                             "fix the bounds")
        out[axis] = (float(value[0]), float(value[1]))
    return out


def _parse_objects(check: _Checker, raw: Any, env: str, workspace: dict) -> tuple[ObjectSpec, ...]:
    if not isinstance(raw, list) or not raw:
        raise check.fail("object", "no [[object]] entries", "declare the objects of the scene")
    objects: list[ObjectSpec] = []
    for i, table in enumerate(raw):
        where = f"object[{i}]"
        check.keys(table, _OBJECT_KEYS, where)
        name = check.require(table, "name", str, where)
        where = f"object {name!r}"
        if any(o.name == name for o in objects):
            raise check.fail(where, "duplicate object name", "give each object its own name")
        kind = check.require(table, "kind", str, where)
        if kind not in ENV_KINDS[env]:
            raise check.fail(f"{where}.kind", f"kind {kind!r} does not exist in env {env!r}",
                             f"use one of {', '.join(sorted(ENV_KINDS[env]))}")
        pos = check.require(table, "position", list, where)
        if len(pos) != 2 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in pos):
            raise check.fail(f"{where}.position", f"expected [x, y], got {pos!r}", "give two numbers")
        (x0, x1), (y0, y1) = workspace["x"], workspace["y"]
        if not (x0 <= pos[0] <= x1 and y0 <= pos[1] <= y1):
            raise check.fail(f"{where}.position", f"{pos} is outside the workspace x {list(workspace['x'])}, "
                             f"y {list(workspace['y'])}", "move the object inside the workspace")
        size = table.get("size", DEFAULT_SIZE[kind])
        if not isinstance(size, (int, float)) or isinstance(size, bool) or not 0 < size < math.inf:
            raise check.fail(f"{where}.size", f"must be a positive number, got {size!r}", "fix its value")
        shape = str(table.get("shape", "square" if kind == "box" else "round"))
        if shape not in ("square", "round"):
            raise check.fail(f"{where}.shape", f"unknown shape {shape!r}", "use 'square' or 'round'")
        objects.append(ObjectSpec(name, kind, (float(pos[0]), float(pos[1])), float(size),
                                  str(table.get("color", "")), shape))
    _check_overlaps(check, objects)
    return tuple(objects)


def _check_overlaps(check: _Checker, objects: list[ObjectSpec]) -> None:
    for i, a in enumerate(objects):
        for b in objects[i + 1:]:
            gap = math.dist(a.position, b.position)
            if gap >= a.size + b.size:
                continue
            # A cylinder may start inside a holder or a box.
            pair = {a.kind, b.kind}
            outer = b if a.kind == "cylinder" else a
            if "cylinder" in pair and outer.kind in ("holder", "box") and gap <= outer.size:
                continue
            raise check.fail(f"object {b.name!r}.position", f"overlaps {a.name!r} (centres {gap:.3g} apart, "
                             f"footprints need {a.size + b.size:.3g})", "move one of them")


def _parse_goals(check: _Checker, raw: Any, objects: tuple[ObjectSpec, ...]) -> tuple[GoalSpec, ...]:
    if not isinstance(raw, list) or not raw:
        raise check.fail("goal", "no [[goal]] entries", "declare the ground-truth goals")
    kinds = {o.name: o.kind for o in objects}
    goals: list[GoalSpec] = []
    for i, table in enumerate(raw):
        check.keys(table, _GOAL_KEYS, f"goal[{i}]")
        name = check.require(table, "name", str, f"goal[{i}]")
        where = f"goal {name!r}"
        if name in {"and", "or", "not", "true"} or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_\-]*", name):
            raise check.fail(where, "not a valid goal name", "start with a letter or '_', then letters, digits, "
                             "'_' or '-'; not a keyword")
        if any(g.name == name for g in goals):
            raise check.fail(where, "duplicate goal name", "give each goal its own name")
        event = tuple(check.require(table, "event", str, where).split())
        arity = EVENT_ARGS.get(event[0] if event else "")
        if arity is None or len(event) != len(arity) + 1:
            raise check.fail(f"{where}.event", f"malformed event {' '.join(event)!r}", "write 'press <button>', "
                             "'grab <object>', 'place <object> <box>' or 'touch <ball>'")
        for arg, kind in zip(event[1:], arity):
            if kinds.get(arg) != kind:
                found = f"a {kinds[arg]}" if arg in kinds else "not an object"
                raise check.fail(f"{where}.event", f"{arg!r} is {found}, '{event[0]}' needs a {kind}",
                                 "name an object declared in [[object]]")
        if any(g.event == event for g in goals):
            raise check.fail(f"{where}.event", "another goal has the same event", "remove one of them")
        goals.append(GoalSpec(name, str(table.get("description", "")), event))
    return tuple(goals)


def _parse_phases(check: _Checker, raw: Any, epochs: int, objects: tuple[ObjectSpec, ...],
                  goals: tuple[GoalSpec, ...]) -> tuple[PhaseSpec, ...]:
    if not isinstance(raw, list) or not raw:
        raise check.fail("phase", "no [[phase]] entries", "add at least one phase with start_epoch = 0")
    goal_names, object_names = {g.name for g in goals}, {o.name for o in objects}
    phases: list[PhaseSpec] = []
    for i, table in enumerate(raw):
        where = f"phase[{i}]"
        check.keys(table, _PHASE_KEYS, where)
        start = check.require(table, "start_epoch", int, where)
        previous = phases[-1].start_epoch if phases else -1
        if (i == 0 and start != 0) or start <= previous or start >= epochs:
            raise check.fail(f"{where}.start_epoch", f"{start} is out of order or range",
                             f"phases start at 0 and increase strictly, below epochs = {epochs}")
        absent = table.get("absent", [])
        names_ok = isinstance(absent, list) and all(isinstance(a, str) for a in absent)
        if not names_ok or not set(absent) <= object_names:
            raise check.fail(f"{where}.absent", f"unknown object in {absent!r}", "name objects from [[object]]")
        exclusive = _parse_exclusive(check, table.get("exclusive", []), goal_names, where)
        requires_text = check.keys(table.get("requires", {}), goal_names, f"{where}.requires")
        requires: dict[str, Formula] = {}
        for goal, text in requires_text.items():
            key = f"{where}.requires.{goal}"
            if not isinstance(text, str):
                raise check.fail(key, f"expected a formula string, got {text!r}", 'write e.g. "G1 and not G2"')
            try:
                requires[goal] = parse(text)
            except FormulaError as err:
                raise check.fail(key, f"malformed formula ({err})", "use goal names, and, or, not, (), true") from None
            unknown = names(requires[goal]) - goal_names
            if unknown:
                raise check.fail(key, f"unknown goal {sorted(unknown)[0]!r}", "use goal names from [[goal]]")
        phases.append(PhaseSpec(start, frozenset(absent), exclusive, requires, dict(requires_text)))
    return tuple(phases)


def _parse_exclusive(check: _Checker, raw: Any, goal_names: set[str], where: str) -> tuple[frozenset[str], ...]:
    ok = isinstance(raw, list) and all(
        isinstance(g, list) and len(g) >= 2 and all(isinstance(n, str) for n in g) for g in raw)
    if not ok:
        raise check.fail(f"{where}.exclusive", f"expected lists of two or more goals, got {raw!r}",
                         'write e.g. [["G5", "G6"]]')
    for group in raw:
        unknown = set(group) - goal_names
        if unknown:
            raise check.fail(f"{where}.exclusive", f"unknown goal {sorted(unknown)[0]!r}",
                             "use goal names from [[goal]]")
    return tuple(frozenset(g) for g in raw)


def _check_reachable(check: _Checker, scenario: Scenario) -> None:
    rules, contacts = scenario.world_rules(), scenario.contacts()
    reached: set[str] = set()
    for phase in scenario.phases:
        reached |= rules.reachable_goals(contacts, phase.rules())
    for goal in scenario.goals:
        if goal.name not in reached:
            raise check.fail(f"goal {goal.name!r}", "unreachable in every phase (its precondition can never "
                             "hold, or its objects are always absent)", "fix the [phase.requires] formulas")


def load_text(path: Path) -> str:
    """Read a scenario file, turning I/O problems into one-line errors."""
    try:
        return path.read_text(encoding="utf-8")
    except OSError as err:
        raise ScenarioError(f"{path}: cannot read ({err.strerror}); check the path") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: not UTF-8 text; save the scenario as UTF-8 TOML") from None
