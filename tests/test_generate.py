"""Generated scenarios (SPEC §4.3): always valid, deterministic per seed, of the asked shape."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hgrail.agent.goal_discovery import GoalDiscoveryConfig
from hgrail.cli import main
from hgrail.envs import make_env
from hgrail.experiment.given import given_goals
from hgrail.scenarios.formula import names
from hgrail.scenarios.generate import generate_scenario
from hgrail.scenarios.schema import parse_scenario


def chain_depth(scenario, phase: int, goal: str, seen=frozenset()) -> int:
    deps = names(scenario.phases[phase].requires.get(goal, True)) - seen
    return 0 if not deps else 1 + max(chain_depth(scenario, phase, d, seen | {goal}) for d in deps)


@settings(max_examples=80, deadline=None)
@given(n=st.integers(1, 16), data=st.data(), k=st.integers(0, 3), seed=st.integers(0, 10_000),
       env=st.sampled_from(["tabletop", "reach2d"]))
def test_always_valid_and_deterministic(n, data, k, seed, env):
    d = data.draw(st.integers(0, min(4, n - 1)))
    text = generate_scenario(n, d, k, seed, env)
    assert text == generate_scenario(n, d, k, seed, env)
    scenario = parse_scenario(text, "generated")
    assert len(scenario.goals) == n and len(scenario.phases) == k + 1 and scenario.env == env
    present = [g.name for g in scenario.goals if scenario.goal_present(g, 0)]
    assert max(chain_depth(scenario, 0, g) for g in present) == d
    assert scenario.phases[0].start_epoch == 0


@pytest.mark.parametrize("env", ["tabletop", "reach2d"])
def test_every_goal_shows_in_the_frame_whatever_its_colour(env):
    # 12 goals use the whole palette: pink, white and grey once lit hardly differed from unlit on the plane,
    # so goal discovery never saw those goals and the icdl2022 preset could not be given them
    scenario = parse_scenario(generate_scenario(12, 2, 1, 3, env), "generated")
    assert len(given_goals(make_env(scenario), scenario, GoalDiscoveryConfig())) == 12


def test_other_seed_differs():
    assert generate_scenario(8, 3, 2, 0) != generate_scenario(8, 3, 2, 1)


def test_cli_generate_then_check(tmp_path, capsys):
    out = tmp_path / "g.toml"
    assert main(["scenario", "generate", "--goals", "12", "--depth", "4", "--changes", "2", "--seed", "3",
                 "--out", str(out)]) == 0
    assert main(["scenario", "check", str(out)]) == 0
    before = out.read_text()
    assert main(["scenario", "generate", "--goals", "5", "--depth", "1", "--out", str(out)]) == 2
    assert out.read_text() == before  # never overwritten without --overwrite
    capsys.readouterr()


@pytest.mark.parametrize("argv", [["--goals", "3", "--depth", "3"], ["--goals", "0", "--depth", "0"],
                                  ["--goals", "30", "--depth", "2"],
                                  ["--goals", "4", "--depth", "1", "--changes", "-1"]])
def test_cli_generate_bad_arguments(tmp_path, capsys, argv):
    code = main(["scenario", "generate", *argv, "--out", str(tmp_path / "x.toml")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and not (tmp_path / "x.toml").exists()
