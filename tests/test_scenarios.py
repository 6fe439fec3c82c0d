"""Scenario files (SPEC §4): formulas, loading, and every validation error of ``parse_scenario``."""

from __future__ import annotations

import math

import pytest

from hgrail.scenarios import Scenario, ScenarioError, builtin_names, load_scenario, parse_scenario
from hgrail.scenarios.formula import TRUE, FormulaError, evaluate, names, parse

SOURCE = "bad_scenario.toml"

BASE = """\
name = "mini"
description = "a minimal valid tabletop scenario"
env = "tabletop"
epochs = 10

[workspace]
x = [-0.40, 0.40]

[[object]]
name = "b1"
kind = "button"
color = "green"
position = [0.0, 0.4]

[[object]]
name = "holder"
kind = "holder"
position = [-0.2, 0.68]

[[object]]
name = "cyl"
kind = "cylinder"
color = "red"
position = [-0.2, 0.68]

[[object]]
name = "box"
kind = "box"
position = [0.2, 0.68]

[[goal]]
name = "G1"
description = "button pressed"
event = "press b1"

[[goal]]
name = "G2"
event = "grab cyl"

[[goal]]
name = "G3"
event = "place cyl box"

[[phase]]
start_epoch = 0
[phase.requires]
G2 = "G1"
G3 = "G2"
"""

SECOND_PHASE = """
[[phase]]
start_epoch = 5
absent = ["b1"]
exclusive = [["G1", "G3"]]
[phase.requires]
G3 = "true"
"""


def edit(old: str, new: str, text: str = BASE) -> str:
    """``text`` with the one occurrence of ``old`` replaced by ``new``."""
    assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times"
    return text.replace(old, new)


def two_phases(second: str = SECOND_PHASE) -> str:
    return BASE + second


def error_of(text: str, source: str = SOURCE) -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, source=source)
    return str(info.value)


# --- valid scenarios -----------------------------------------------------------------------------------
def test_minimal_scenario_is_valid():
    sc = parse_scenario(BASE, source="mini.toml")
    assert isinstance(sc, Scenario)
    assert sc.name == "mini" and sc.env == "tabletop" and sc.epochs == 10 and sc.source == "mini.toml"
    assert [o.name for o in sc.objects] == ["b1", "holder", "cyl", "box"]
    assert [g.name for g in sc.goals] == ["G1", "G2", "G3"]
    assert sc.goals[2].event == ("place", "cyl", "box")
    assert sc.object("box").shape == "square" and sc.object("b1").shape == "round"
    assert sc.workspace["z"] == (0.0, 0.30)
    assert len(sc.phases) == 1 and sc.phases[0].requires == {"G2": "G1", "G3": "G2"}


def test_two_phases_are_valid():
    sc = parse_scenario(two_phases(), source="mini.toml")
    assert [p.start_epoch for p in sc.phases] == [0, 5]
    assert sc.phases[1].absent == frozenset({"b1"})
    assert sc.phases[1].exclusive == (frozenset({"G1", "G3"}),)
    assert sc.phases[1].requires == {"G3": TRUE}
    assert [sc.phase_index(e) for e in (0, 4, 5, 9)] == [0, 0, 1, 1]
    assert sc.goal_present(sc.goals[0], 0) and not sc.goal_present(sc.goals[0], 1)


def test_cylinder_inside_holder_or_box_is_allowed():
    parse_scenario(BASE)  # the cylinder starts inside the holder
    in_box = edit('position = [-0.2, 0.68]\n\n[[object]]\nname = "box"',
                  'position = [0.2, 0.68]\n\n[[object]]\nname = "box"')
    parse_scenario(in_box)


def test_last_epoch_phase_is_allowed():
    parse_scenario(two_phases(edit("start_epoch = 5", "start_epoch = 9", SECOND_PHASE)))


# --- validation errors ----------------------------------------------------------------------------------
PHASE_HEAD = "[[phase]]\nstart_epoch = 0\n"

BAD = {
    # syntax and top level
    "invalid TOML": (edit("epochs = 10", "epochs = "), ["TOML", "line"]),
    "invalid TOML table": (edit("[[goal]]\nname = \"G2\"", "[[goal]\nname = \"G2\""), ["TOML", "line"]),
    "unknown top-level key": (edit("epochs = 10", "epochs = 10\nepoch_length = 3"), ["epoch_length", "unknown key"]),
    "unknown workspace key": (edit("x = [-0.40, 0.40]", "x = [-0.40, 0.40]\nw = [0, 1]"), ["workspace.w"]),
    "bad workspace bounds": (edit("x = [-0.40, 0.40]", "x = [0.40, -0.40]"), ["workspace.x"]),
    "missing name": (edit('name = "mini"\n', ""), ["name", "missing"]),
    "missing env": (edit('env = "tabletop"\n', ""), ["env", "missing"]),
    "unknown env": (edit('env = "tabletop"', 'env = "gazebo"'), ["env", "gazebo"]),  # mujoco is a known env (issue 6)
    "epochs not an int": (edit("epochs = 10", 'epochs = "ten"'), ["epochs", "ten"]),
    "epochs a bool": (edit("epochs = 10", "epochs = true"), ["epochs"]),
    "epochs zero": (edit("epochs = 10", "epochs = 0"), ["epochs", "positive"]),
    "epochs negative": (edit("epochs = 10", "epochs = -5"), ["epochs", "-5"]),
    # objects
    "no objects": (BASE[:BASE.index("[[object]]")] + BASE[BASE.index("[[goal]]"):], ["object"]),
    "unknown object key": (edit('color = "green"', 'color = "green"\nweight = 2'), ["object[0].weight"]),
    "unknown object kind": (edit('kind = "button"', 'kind = "ball"'), ["'b1'.kind", "ball"]),
    "object position not a pair": (edit("position = [0.0, 0.4]", "position = [0.0, 0.4, 0.1]"), ["'b1'.position"]),
    "object position outside x": (edit("position = [0.0, 0.4]", "position = [0.45, 0.4]"),
                                  ["'b1'.position", "outside the workspace"]),
    "object position outside y": (edit("position = [0.0, 0.4]", "position = [0.0, 0.1]"),
                                  ["'b1'.position", "outside the workspace"]),
    "object size zero": (edit("position = [0.0, 0.4]", "position = [0.0, 0.4]\nsize = 0"), ["'b1'.size"]),
    "object size negative": (edit("position = [0.0, 0.4]", "position = [0.0, 0.4]\nsize = -0.1"), ["'b1'.size"]),
    "object unknown shape": (edit('kind = "box"', 'kind = "box"\nshape = "oval"'), ["'box'.shape", "oval"]),
    "duplicate object": (edit('name = "holder"', 'name = "b1"'), ["'b1'", "duplicate"]),
    "overlapping objects": (edit("position = [0.2, 0.68]", "position = [0.02, 0.42]"),
                            ["'box'.position", "overlaps 'b1'"]),
    "cylinder overlapping a button": (edit("position = [0.0, 0.4]", "position = [-0.2, 0.66]"),
                                      ["position", "overlaps"]),
    "cylinder partly out of its holder": (edit('color = "red"\nposition = [-0.2, 0.68]',
                                               'color = "red"\nposition = [-0.2, 0.74]'),
                                          ["'cyl'.position", "overlaps 'holder'"]),
    # goals
    "no goals": (BASE[:BASE.index("[[goal]]")] + BASE[BASE.index("[[phase]]"):].replace(
        "G2 = \"G1\"\nG3 = \"G2\"\n", ""), ["goal"]),
    "unknown goal key": (edit('description = "button pressed"', 'description = "button pressed"\nreward = 1'),
                         ["goal[0].reward"]),
    "duplicate goal": (edit('name = "G2"', 'name = "G1"'), ["'G1'", "duplicate"]),
    "keyword goal name": (edit('name = "G1"', 'name = "and"').replace('"G1"', '"and"'), ["'and'"]),
    "unknown object in event": (edit('event = "press b1"', 'event = "press b9"'), ["'G1'.event", "b9"]),
    "event on the wrong kind": (edit('event = "grab cyl"', 'event = "grab b1"'), ["'G2'.event", "b1"]),
    "unknown event verb": (edit('event = "press b1"', 'event = "kick b1"'), ["'G1'.event", "kick"]),
    "event missing argument": (edit('event = "place cyl box"', 'event = "place cyl"'), ["'G3'.event"]),
    "same event twice": (edit('event = "grab cyl"', 'event = "press b1"'), ["'G2'.event"]),
    # phases
    "no phases": (BASE[:BASE.index("[[phase]]")], ["phase"]),
    "unknown phase key": (edit(PHASE_HEAD, PHASE_HEAD + "stop_epoch = 3\n"), ["phase[0].stop_epoch"]),
    "unknown goal in requires": (edit('G3 = "G2"', 'G3 = "G2"\nG9 = "G1"'), ["phase[0].requires.G9"]),
    "unknown goal in formula": (edit('G3 = "G2"', 'G3 = "G2 or G9"'), ["phase[0].requires.G3", "G9"]),
    "formula not a string": (edit('G3 = "G2"', "G3 = 3"), ["phase[0].requires.G3"]),
    "malformed formula: dangling and": (edit('G3 = "G2"', 'G3 = "G1 and"'), ["phase[0].requires.G3", "malformed"]),
    "malformed formula: missing paren": (edit('G3 = "G2"', 'G3 = "G1 (G2"'), ["phase[0].requires.G3", "malformed"]),
    "malformed formula: leading and": (edit('G3 = "G2"', 'G3 = "and G1"'), ["phase[0].requires.G3", "malformed"]),
    "malformed formula: empty": (edit('G3 = "G2"', 'G3 = ""'), ["phase[0].requires.G3", "malformed"]),
    "malformed formula: bad character": (edit('G3 = "G2"', 'G3 = "G1 & G2"'), ["phase[0].requires.G3", "&"]),
    "goals that require each other": (edit('G2 = "G1"', 'G1 = "G2"\nG2 = "G1"'), ["'G1'", "unreachable"]),
    "goal that requires its own negation chain": (edit('G3 = "G2"', 'G3 = "G2 and not G2"'),
                                                   ["'G3'", "unreachable"]),
    "object always absent": (edit(PHASE_HEAD, PHASE_HEAD + 'absent = ["box"]\n'), ["'G3'", "unreachable"]),
    "unknown absent object": (edit(PHASE_HEAD, PHASE_HEAD + 'absent = ["crate"]\n'), ["phase[0].absent", "crate"]),
    "absent not a list": (edit(PHASE_HEAD, PHASE_HEAD + 'absent = "box"\n'), ["phase[0].absent"]),
    "exclusive unknown goal": (edit(PHASE_HEAD, PHASE_HEAD + 'exclusive = [["G1", "G7"]]\n'),
                               ["phase[0].exclusive", "G7"]),
    "exclusive of one goal": (edit(PHASE_HEAD, PHASE_HEAD + 'exclusive = [["G1"]]\n'), ["phase[0].exclusive"]),
    "first phase not at 0": (edit("start_epoch = 0", "start_epoch = 1"), ["phase[0].start_epoch"]),
    "phases not increasing": (two_phases(edit("start_epoch = 5", "start_epoch = 0", SECOND_PHASE)),
                              ["phase[1].start_epoch"]),
    "phases decreasing": (two_phases(SECOND_PHASE + edit("start_epoch = 5", "start_epoch = 3", SECOND_PHASE)),
                          ["phase[2].start_epoch"]),
    "phase beyond epochs": (two_phases(edit("start_epoch = 5", "start_epoch = 10", SECOND_PHASE)),
                            ["phase[1].start_epoch", "epochs = 10"]),
    "phase start not an int": (two_phases(edit("start_epoch = 5", "start_epoch = 5.5", SECOND_PHASE)),
                               ["phase[1].start_epoch"]),
    "requires not a table": (edit("[phase.requires]\n", "requires = 5\n").replace('G2 = "G1"\nG3 = "G2"\n', ""),
                             ["phase[0].requires"]),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_validation_error(case):
    text, fragments = BAD[case]
    message = error_of(text)
    assert "\n" not in message, message
    assert message.startswith(f"{SOURCE}: "), message
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"
    # The message ends with the fix, after the problem.
    assert message.count(": ") >= 2 and ";" in message


def test_cycle_unreachable_in_every_phase_only():
    """A cycle is fine while another phase makes the goal reachable; both phases cyclic is an error."""
    cyclic = edit('G2 = "G1"', 'G1 = "G2"\nG2 = "G1"')
    parse_scenario(cyclic + SECOND_PHASE.replace('absent = ["b1"]\n', ""))
    both = cyclic + edit('G3 = "true"', 'G1 = "G2"\nG2 = "G1"', SECOND_PHASE.replace('absent = ["b1"]\n', ""))
    assert "unreachable" in error_of(both)


def test_reach2d_errors():
    reach = """\
name = "r"
env = "reach2d"
epochs = 5
[[object]]
name = "a"
kind = "ball"
position = [1000, 600]
[[object]]
name = "b"
kind = "ball"
position = [1500, 600]
[[goal]]
name = "A"
event = "touch a"
[[goal]]
name = "B"
event = "touch b"
[[phase]]
start_epoch = 0
[phase.requires]
B = "A"
"""
    parse_scenario(reach)
    as_button = edit('kind = "ball"\nposition = [1000, 600]', 'kind = "button"\nposition = [1000, 600]', reach)
    assert "'a'.kind" in error_of(as_button)
    assert "'A'.event" in error_of(edit('event = "touch a"', 'event = "press a"', reach))
    assert "'b'.position" in error_of(edit("position = [1500, 600]", "position = [1050, 600]", reach))
    assert "'b'.position" in error_of(edit("position = [1500, 600]", "position = [2500, 600]", reach))
    assert "workspace.z" in error_of(edit("epochs = 5", "epochs = 5\n[workspace]\nz = [0, 1]", reach))


def test_error_names_the_source():
    text = edit("epochs = 10", "epochs = 0")
    assert error_of(text, source="some/dir/my_world.toml").startswith("some/dir/my_world.toml: epochs: ")
    assert error_of(text, source="<stdin>").startswith("<stdin>: ")


def test_absent_with_a_nested_list():
    assert "phase[0].absent" in error_of(edit(PHASE_HEAD, PHASE_HEAD + 'absent = [["box"]]\n'))


def test_exclusive_with_a_nested_list():
    assert "phase[0].exclusive" in error_of(edit(PHASE_HEAD, PHASE_HEAD + 'exclusive = [[["G1"], "G2"]]\n'))


def test_unknown_key_with_a_newline_gives_one_line():
    message = error_of('"epoch\\nlength" = 3\n' + BASE)
    assert "\n" not in message


def test_nan_size_is_rejected_at_the_size_key():
    assert "'b1'.size" in error_of(edit("position = [0.0, 0.4]", "position = [0.0, 0.4]\nsize = nan"))


def test_infinite_workspace_is_rejected():
    assert "workspace.x" in error_of(edit("x = [-0.40, 0.40]", "x = [-0.40, inf]"))


# --- formulas ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("text", "tree"), [
    ("true", True),
    ("G1", "G1"),
    ("not G1", ("not", "G1")),
    ("G1 and G2", ("and", "G1", "G2")),
    ("G1 or G2", ("or", "G1", "G2")),
    ("G1 or G2 and G3", ("or", "G1", ("and", "G2", "G3"))),
    ("(G1 or G2) and G3", ("and", ("or", "G1", "G2"), "G3")),
    ("not G1 and G2", ("and", ("not", "G1"), "G2")),
    ("not (G1 and G2)", ("not", ("and", "G1", "G2"))),
    ("not not G1", ("not", ("not", "G1"))),
    ("G1 and G2 and G3", ("and", ("and", "G1", "G2"), "G3")),
    ("  G4 and not (G1 or G2)  ", ("and", "G4", ("not", ("or", "G1", "G2")))),
    ("cyl_in_square or cyl-in-round", ("or", "cyl_in_square", "cyl-in-round")),
    ("(((G1)))", "G1"),
    ("G1\nand\tG2", ("and", "G1", "G2")),
])
def test_formula_parse(text, tree):
    assert parse(text) == tree


@pytest.mark.parametrize("text", ["", "   ", "G1 and", "G1 (G2", "and G1", "G1 G2", "(G1", "G1)", "()", "not",
                                  "G1 or", "G1 and or G2", "G1 & G2", "G1 || G2", "true G1", ")"])
def test_formula_malformed(text):
    with pytest.raises(FormulaError) as info:
        parse(text)
    assert isinstance(info.value, ValueError)
    assert "\n" not in str(info.value)


def test_formula_evaluate_truth_tables():
    f = parse("G4 and not (G1 or G2)")
    assert evaluate(f, {"G4"}) is True
    assert evaluate(f, {"G4", "G2"}) is False
    assert evaluate(f, {"G4", "G1"}) is False
    assert evaluate(f, set()) is False
    assert evaluate(parse("true"), set()) is True
    assert evaluate(parse("not true"), {"G1"}) is False
    g = parse("G1 or G2 and G3")
    for holding in ({"G1"}, {"G2", "G3"}, {"G1", "G2"}):
        assert evaluate(g, holding)
    for holding in (set(), {"G2"}, {"G3"}):
        assert not evaluate(g, holding)
    # Exhaustively against Python's own operators.
    h = parse("not (A and B) or C and not A")
    for bits in range(8):
        a, b, c = bool(bits & 1), bool(bits & 2), bool(bits & 4)
        holding = {n for n, v in zip("ABC", (a, b, c)) if v}
        assert evaluate(h, holding) == ((not (a and b)) or (c and not a))


def test_formula_names():
    assert names(parse("true")) == set()
    assert names(parse("G4 and not (G1 or G2)")) == {"G1", "G2", "G4"}
    assert names(parse("G1 or G1")) == {"G1"}
    assert names(parse("not true or G3")) == {"G3"}


# --- loading -------------------------------------------------------------------------------------------------
def test_builtin_names():
    assert builtin_names() == ["icdl2022-reach", "rldm2025-tabletop", "rldm2025-tabletop-mujoco"]


@pytest.mark.parametrize("name", ["rldm2025-tabletop", "icdl2022-reach"])
def test_load_builtin(name):
    sc = load_scenario(name)
    assert sc.name == name and sc.source == name
    assert len(sc.goals) == 6 and [g.name for g in sc.goals] == [f"G{i}" for i in range(1, 7)]
    assert len(sc.phases) == 2


def test_builtin_tabletop_matches_spec():
    sc = load_scenario("rldm2025-tabletop")
    assert sc.env == "tabletop" and sc.epochs == 1500
    assert [p.start_epoch for p in sc.phases] == [0, 750]
    p0, p1 = sc.phases
    assert p0.requires_text == {"G3": "G1", "G4": "G2", "G5": "G4 and G3"}
    assert p0.absent == {"round_box"}
    assert p1.requires_text == {"G3": "G2", "G4": "G3", "G5": "G4", "G6": "G4"}
    assert p1.absent == {"orange_button"} and p1.exclusive == (frozenset({"G5", "G6"}),)
    positions = {o.name: o.position for o in sc.objects}
    assert positions == {"orange_button": (-0.25, 0.40), "green_button": (0.0, 0.40), "blue_button": (0.25, 0.40),
                         "holder": (-0.20, 0.68), "red_cylinder": (-0.20, 0.68), "square_box": (0.20, 0.68),
                         "round_box": (0.0, 0.72)}
    assert sc.workspace == {"x": (-0.40, 0.40), "y": (0.30, 0.80), "z": (0.0, 0.30)}


def test_builtin_reach_matches_spec():
    sc = load_scenario("icdl2022-reach")
    assert sc.env == "reach2d" and sc.epochs == 3000
    assert [p.start_epoch for p in sc.phases] == [0, 1001]
    assert [o.position for o in sc.objects] == [(300, 650), (700, 650), (1100, 700), (1500, 700), (1900, 650),
                                                (2300, 600)]
    assert all(o.size == 40 for o in sc.objects)
    assert sc.phases[0].requires_text == {"G4": "G2", "G5": "G3", "G6": "G5"}
    assert sc.phases[1].requires_text == {"G4": "not G2", "G5": "not G3", "G6": "G5 and G1"}
    assert sc.workspace == {"x": (100.0, 2400.0), "y": (50.0, 800.0)}


def test_load_from_path(tmp_path):
    path = tmp_path / "mini.toml"
    path.write_text(BASE, encoding="utf-8")
    for arg in (path, str(path)):
        sc = load_scenario(arg)
        assert sc.name == "mini" and sc.source == str(path)
    assert load_scenario(path) == parse_scenario(BASE, source=str(path))


def test_load_builtin_file_by_path(tmp_path):
    from importlib import resources

    text = (resources.files("hgrail.scenarios") / "builtin" / "rldm2025-tabletop.toml").read_text(encoding="utf-8")
    path = tmp_path / "copy.toml"
    path.write_text(text, encoding="utf-8")
    assert load_scenario(path).goals == load_scenario("rldm2025-tabletop").goals


def test_load_invalid_file_names_the_path(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text(edit("epochs = 10", "epochs = -1"), encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert message.startswith(f"{path}: epochs: ") and "\n" not in message


def test_load_missing_path(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(ScenarioError) as info:
        load_scenario(missing)
    message = str(info.value)
    assert str(missing) in message and "\n" not in message
    with pytest.raises(ScenarioError, match="no-such-builtin"):
        load_scenario("no-such-builtin")


def test_load_directory_and_non_utf8(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path)
    path = tmp_path / "latin1.toml"
    path.write_bytes(b'name = "caf\xe9"\n')
    with pytest.raises(ScenarioError, match="UTF-8"):
        load_scenario(path)


def test_scenario_world_rules_agree_with_phases():
    """The discrete rules the validator uses prove every built-in goal reachable in some phase."""
    for name in builtin_names():
        sc = load_scenario(name)
        rules = sc.world_rules()
        reached = set()
        for phase in sc.phases:
            reached |= rules.reachable_goals(sc.contacts(), phase.rules())
        assert reached == {g.name for g in sc.goals}
    tabletop = load_scenario("rldm2025-tabletop")
    rules = tabletop.world_rules()
    assert rules.reachable_goals(tabletop.contacts(), tabletop.phases[0].rules()) == {"G1", "G2", "G3", "G4", "G5"}
    assert rules.reachable_goals(tabletop.contacts(), tabletop.phases[1].rules()) == {"G2", "G3", "G4", "G5", "G6"}


def test_builtin_positions_are_finite():
    for name in builtin_names():
        assert all(math.isfinite(v) for o in load_scenario(name).objects for v in o.position)
