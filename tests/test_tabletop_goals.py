"""Ground-truth goals of the built-in scenarios (SPEC §4.1, §4.2), driven by the scripted policies.

Each goal must become true exactly when its precondition holds in the current phase, and never otherwise;
``info["flags"]`` must match the expected ground truth after every step.
"""

from __future__ import annotations

import numpy as np
import pytest

from hgrail.envs.reach2d_v0 import Reach2DEnv
from hgrail.envs.tabletop_v0 import TabletopEnv
from hgrail.scenarios import parse_scenario
from scripted import reach_ball, tabletop_do

GOALS = ("G1", "G2", "G3", "G4", "G5", "G6")


def flags(*true: str) -> dict[str, bool]:
    return {g: g in true for g in GOALS}


class Driver:
    """Acts with a scripted policy and checks events and flags after every action."""

    def __init__(self, env, do) -> None:
        self.env, self.do = env, do

    def __call__(self, name: str, events: list[str], *true: str) -> None:
        record: list = []
        got = self.do(self.env, name, record=record)
        assert got == events, f"acting on {name}: events {got}, expected {events}"
        assert record, "the scripted policy took no step"
        # Flags in info after every step are consistent with the events seen so far, and end as expected.
        for (_obs, info), (_prev_obs, prev) in zip(record[1:], record[:-1]):
            changed = {g for g in info["flags"] if info["flags"][g] and not prev["flags"][g]}
            assert changed == set(info["events"])
        assert dict(record[-1][1]["flags"]) == flags(*true), f"after {name}"
        assert dict(self.env.scene.flag_map) == flags(*true)


@pytest.fixture
def table() -> Driver:
    env = TabletopEnv()
    env.reset(seed=0)
    return Driver(env, tabletop_do)


@pytest.fixture
def table1() -> Driver:
    """The tabletop in phase 1 (epochs 750-1499), after a full reset."""
    env = TabletopEnv()
    env.reset(seed=0)
    env.set_phase(1)
    env.reset()
    return Driver(env, tabletop_do)


# --- rldm2025-tabletop, phase 0 ---------------------------------------------------------------------------
def test_phase0_blue_needs_orange(table):
    table("blue_button", [])
    table("orange_button", ["G1"], "G1")
    table("blue_button", ["G3"], "G1", "G3")
    table("blue_button", [], "G1", "G3")  # already lit: no new event
    table("orange_button", [], "G1", "G3")


def test_phase0_buttons_without_preconditions(table):
    table("green_button", ["G2"], "G2")
    table("orange_button", ["G1"], "G1", "G2")


def test_phase0_grab_needs_green(table):
    table("red_cylinder", [])
    table("orange_button", ["G1"], "G1")
    table("blue_button", ["G3"], "G1", "G3")
    table("red_cylinder", [], "G1", "G3")  # G3 does not help: G4 needs G2
    table("green_button", ["G2"], "G1", "G2", "G3")
    table("red_cylinder", ["G4"], "G1", "G2", "G3", "G4")


def test_phase0_square_box_needs_blue(table):
    table("green_button", ["G2"], "G2")
    table("red_cylinder", ["G4"], "G2", "G4")
    table("square_box", [], "G2", "G4")  # no G3: the cylinder stays in the gripper
    assert table.env.scene.state.held == "red_cylinder"
    table("orange_button", ["G1"], "G1", "G2", "G4")
    table("square_box", [], "G1", "G2", "G4")  # G1 is not G3
    table("blue_button", ["G3"], "G1", "G2", "G3", "G4")
    table("square_box", ["G5"], "G1", "G2", "G3", "G5")  # G4 is no longer true: released
    assert table.env.scene.state.held is None
    # In the box the cylinder stays: it cannot be grabbed again, from its home or from the box.
    table("red_cylinder", [], "G1", "G2", "G3", "G5")
    table("square_box", [], "G1", "G2", "G3", "G5")
    table("holder", [], "G1", "G2", "G3", "G5")


def test_phase0_round_box_absent(table):
    assert "round_box" in table.env.scene.absent
    for name in ("orange_button", "blue_button", "green_button"):
        table.do(table.env, name)
    table("red_cylinder", ["G4"], "G1", "G2", "G3", "G4")
    table("round_box", [], "G1", "G2", "G3", "G4")
    table("round_box", [], "G1", "G2", "G3", "G4")
    assert table.env.scene.state.held == "red_cylinder"
    table("square_box", ["G5"], "G1", "G2", "G3", "G5")


def test_phase0_hovering_high_does_nothing(table):
    """Above the contact heights nothing is pressed, grasped or released."""
    for name in ("orange_button", "green_button", "blue_button", "red_cylinder", "square_box", "round_box"):
        assert tabletop_do(table.env, name, height=0.11) == []
    assert not any(table.env.scene.flags)
    table("green_button", ["G2"], "G2")
    table("orange_button", ["G1"], "G1", "G2")
    table("blue_button", ["G3"], "G1", "G2", "G3")
    table("red_cylinder", ["G4"], "G1", "G2", "G3", "G4")
    assert tabletop_do(table.env, "square_box", height=0.105) == []  # release needs z <= 0.10
    table("square_box", ["G5"], "G1", "G2", "G3", "G5")


def test_phase0_press_and_grasp_heights():
    env = TabletopEnv()
    env.reset(seed=1)
    assert tabletop_do(env, "green_button", height=0.025) == []  # press needs z <= 0.02
    assert tabletop_do(env, "green_button", height=0.0195) == ["G2"]
    assert tabletop_do(env, "red_cylinder", height=0.035) == []  # grasp needs z <= 0.03
    assert tabletop_do(env, "red_cylinder", height=0.0295) == ["G4"]


def test_phase0_full_chain_then_reset(table):
    table("orange_button", ["G1"], "G1")
    table("blue_button", ["G3"], "G1", "G3")
    table("green_button", ["G2"], "G1", "G2", "G3")
    table("red_cylinder", ["G4"], "G1", "G2", "G3", "G4")
    table("square_box", ["G5"], "G1", "G2", "G3", "G5")
    _, info = table.env.reset()
    assert dict(info["flags"]) == flags()
    table("blue_button", [])
    table("red_cylinder", [])


# --- rldm2025-tabletop, phase 1 ---------------------------------------------------------------------------
def test_phase1_orange_button_gone(table1):
    env = table1.env
    assert env.scene.phase == 1
    assert "orange_button" in env.scene.absent and "round_box" not in env.scene.absent
    table1("orange_button", [])
    # Its pixels are gone: the table shows where the button was.
    obj = env.scenario.object("orange_button")
    mask = env.scene.renderer.camera.disk(*obj.position, obj.size)
    assert mask.sum() > 0
    frame = env.scene.clean_frame
    assert (frame[mask] == np.array(env.scene.renderer.background, dtype=np.uint8)).all()
    # ... while in phase 0 it was drawn there.
    phase0 = TabletopEnv().reset(seed=0)[0]["image"]
    assert not (phase0[mask] == np.array(env.scene.renderer.background, dtype=np.uint8)).all(axis=-1).any()
    # The orange button's perception slot holds the sentinel and a zero presence bit.
    obs = env.step(np.zeros(3, dtype=np.float32))[0]
    n = len(env.scenario.objects)
    i = [o.name for o in env.scenario.objects].index("orange_button")
    assert (obs["perception"][3 * i:3 * i + 3] == 0.0).all()
    assert obs["perception"][3 * n + i] == 0.0


def test_phase1_blue_needs_green(table1):
    table1("blue_button", [])
    table1("green_button", ["G2"], "G2")
    table1("blue_button", ["G3"], "G2", "G3")


def test_phase1_grab_needs_blue(table1):
    table1("green_button", ["G2"], "G2")
    table1("red_cylinder", [], "G2")  # green was enough in phase 0, not any more
    table1("blue_button", ["G3"], "G2", "G3")
    table1("red_cylinder", ["G4"], "G2", "G3", "G4")


def test_phase1_round_box_receives_cylinder(table1):
    table1("green_button", ["G2"], "G2")
    table1("blue_button", ["G3"], "G2", "G3")
    table1("red_cylinder", ["G4"], "G2", "G3", "G4")
    table1("round_box", ["G6"], "G2", "G3", "G6")
    # G5 and G6 are exclusive: the cylinder in the round box cannot go to the square box.
    table1("red_cylinder", [], "G2", "G3", "G6")
    table1("square_box", [], "G2", "G3", "G6")
    table1("round_box", [], "G2", "G3", "G6")


def test_phase1_square_box_relaxed_and_exclusive(table1):
    table1("green_button", ["G2"], "G2")
    table1("blue_button", ["G3"], "G2", "G3")
    table1("red_cylinder", ["G4"], "G2", "G3", "G4")
    table1("square_box", ["G5"], "G2", "G3", "G5")
    table1("red_cylinder", [], "G2", "G3", "G5")
    table1("round_box", [], "G2", "G3", "G5")


def test_phase_switch_without_reset_drops_absent_objects():
    env = TabletopEnv()
    env.reset(seed=0)
    tabletop_do(env, "orange_button")
    tabletop_do(env, "green_button")
    env.set_phase(1)
    # The orange button left the table: G1 no longer holds, the rest is unchanged.
    assert dict(env.scene.flag_map) == flags("G2")
    env.set_phase(0)
    assert dict(env.scene.flag_map) == flags("G2")
    assert tabletop_do(env, "orange_button") == ["G1"]


EXCLUSIVE_TWO_CYLINDERS = """
name = "two-cylinders"
env = "tabletop"
epochs = 10

[[object]]
name = "holder_a"
kind = "holder"
position = [-0.25, 0.68]

[[object]]
name = "holder_b"
kind = "holder"
position = [-0.05, 0.68]

[[object]]
name = "cyl_a"
kind = "cylinder"
color = "red"
position = [-0.25, 0.68]

[[object]]
name = "cyl_b"
kind = "cylinder"
color = "blue"
position = [-0.05, 0.68]

[[object]]
name = "square_box"
kind = "box"
position = [0.25, 0.68]

[[object]]
name = "round_box"
kind = "box"
shape = "round"
position = [0.15, 0.40]

[[goal]]
name = "A_in_square"
event = "place cyl_a square_box"

[[goal]]
name = "B_in_round"
event = "place cyl_b round_box"

[[phase]]
start_epoch = 0
exclusive = [["A_in_square", "B_in_round"]]
"""


def test_exclusive_goals_block_each_other():
    """With two cylinders the exclusion itself (not the one cylinder) keeps the goals apart."""
    env = TabletopEnv(scenario=parse_scenario(EXCLUSIVE_TWO_CYLINDERS, "two.toml"))
    env.reset(seed=0)
    assert tabletop_do(env, "cyl_a") == []  # no goal on grabbing: it just happens
    assert env.scene.state.held == "cyl_a"
    assert tabletop_do(env, "round_box") == []  # no goal for (cyl_a, round_box): allowed, silent
    env.reset()
    tabletop_do(env, "cyl_a")
    assert tabletop_do(env, "square_box") == ["A_in_square"]
    tabletop_do(env, "cyl_b")
    assert env.scene.state.held == "cyl_b"
    assert tabletop_do(env, "round_box") == []  # excluded by A_in_square
    assert env.scene.state.held == "cyl_b"
    env.reset()
    tabletop_do(env, "cyl_b")
    assert tabletop_do(env, "round_box") == ["B_in_round"]
    tabletop_do(env, "cyl_a")
    assert tabletop_do(env, "square_box") == []


# --- icdl2022-reach -------------------------------------------------------------------------------------
@pytest.fixture
def reach() -> Driver:
    env = Reach2DEnv()
    env.reset(seed=0)
    return Driver(env, reach_ball)


@pytest.fixture
def reach1() -> Driver:
    env = Reach2DEnv()
    env.reset(seed=0)
    env.set_phase(1)
    env.reset()
    return Driver(env, reach_ball)


def test_reach_phase0_free_balls(reach):
    reach("ball_1", ["G1"], "G1")
    reach("ball_3", ["G3"], "G1", "G3")
    reach("ball_2", ["G2"], "G1", "G2", "G3")


def test_reach_phase0_g4_needs_g2(reach):
    reach("ball_4", [])
    reach("ball_2", ["G2"], "G2")
    reach("ball_4", ["G4"], "G2", "G4")


def test_reach_phase0_chain_g3_g5_g6(reach):
    reach("ball_6", [])
    reach("ball_5", [])
    reach("ball_3", ["G3"], "G3")
    reach("ball_6", [], "G3")
    reach("ball_5", ["G5"], "G3", "G5")
    reach("ball_6", ["G6"], "G3", "G5", "G6")


def test_reach_phase1_g4_needs_not_g2(reach1):
    assert reach1.env.scene.phase == 1
    reach1("ball_2", ["G2"], "G2")
    reach1("ball_4", [], "G2")
    reach1.env.reset()
    reach1("ball_4", ["G4"], "G4")
    reach1("ball_2", ["G2"], "G2", "G4")  # G4 stays on once lit


def test_reach_phase1_g6_needs_g5_and_g1(reach1):
    reach1("ball_6", [])
    reach1("ball_5", ["G5"], "G5")  # G5 needs not G3
    reach1("ball_6", [], "G5")  # G1 missing
    reach1("ball_1", ["G1"], "G1", "G5")
    reach1("ball_6", ["G6"], "G1", "G5", "G6")


def test_reach_phase1_g6_without_g5(reach1):
    reach1("ball_1", ["G1"], "G1")
    reach1("ball_3", ["G3"], "G1", "G3")
    reach1("ball_5", [], "G1", "G3")  # G5 needs not G3
    reach1("ball_6", [], "G1", "G3")


def test_reach_one_ball_per_step():
    """At most one ball turns on per step, in scenario order: two balls under the end effector light one
    after the other."""
    text = """
name = "close"
env = "reach2d"
epochs = 5
[[object]]
name = "a"
kind = "ball"
position = [1000, 780]
size = 20
[[object]]
name = "b"
kind = "ball"
position = [1045, 780]
size = 20
[[goal]]
name = "A"
event = "touch a"
[[goal]]
name = "B"
event = "touch b"
[[phase]]
start_epoch = 0
"""
    env = Reach2DEnv(scenario=parse_scenario(text, "close.toml"))
    env.reset(seed=0)
    # Heading up against the top bound: every move is refused and the end effector stays between the balls.
    env.ee, env.heading = (1022.5, 780.0), 90.0
    still = np.array([0.0], dtype=np.float32)
    assert env.step(still)[4]["events"] == ("A",)
    assert env.ee == (1022.5, 780.0)
    assert env.step(still)[4]["events"] == ("B",)
    assert env.step(still)[4]["events"] == ()
