"""Environment contract (SPEC §3): Gymnasium API, determinism, snapshots, resets and input checks."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hgrail
from hgrail.envs import ENV_IDS
from hgrail.envs.contract import TabletopContract
from hgrail.envs.reach2d_v0 import Reach2DEnv
from hgrail.envs.scene import Scene
from hgrail.envs.tabletop_v0 import TabletopEnv
from hgrail.scenarios import ScenarioError, load_scenario
from hgrail.scenarios.world import START
from scripted import low_actions, reach_ball, tabletop_do

IDS = sorted(env_id for env_id, _entry, _default in ENV_IDS.values())


def random_actions(env: gym.Env, n: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    shape = env.action_space.shape
    return [rng.uniform(-1.0, 1.0, size=shape).astype(np.float32) for _ in range(n)]


def assert_obs_equal(a: dict, b: dict) -> None:
    assert set(a) == set(b) == {"perception", "image"}
    np.testing.assert_array_equal(a["perception"], b["perception"])
    np.testing.assert_array_equal(a["image"], b["image"])


def obs_equal(a: dict, b: dict) -> bool:
    return np.array_equal(a["perception"], b["perception"]) and np.array_equal(a["image"], b["image"])


def plain_info(info: dict) -> dict:
    return {"events": tuple(info["events"]), "flags": dict(info["flags"]), "phase": info["phase"]}


def rollout(env: gym.Env, actions: list[np.ndarray]) -> tuple[list[dict], list[dict]]:
    observations, infos = [], []
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        assert reward == 0.0 and not terminated and not truncated
        observations.append(obs)
        infos.append(plain_info(info))
    return observations, infos


# --- registration and the Gymnasium checker --------------------------------------------------------
def test_registered_ids():
    assert set(IDS) == {"hgrail/Tabletop-v0", "hgrail/Reach2D-v0", "hgrail/UR5eTabletop-v0"}
    for env_id in IDS:
        assert env_id.startswith("hgrail/")
        assert env_id in gym.registry
    assert hgrail.envs is not None


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("noise", [0.0, 3.0])
def test_check_env(env_id, noise):
    env = gym.make(env_id, image_noise=noise)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_spaces(env_id):
    env = gym.make(env_id)
    obs, info = env.reset(seed=0)
    assert isinstance(env.observation_space, gym.spaces.Dict)
    assert env.observation_space["image"].shape == (64, 64, 3)
    assert env.observation_space["image"].dtype == np.uint8
    assert obs["image"].dtype == np.uint8 and obs["image"].shape == (64, 64, 3)
    assert obs["perception"].ndim == 1
    assert env.observation_space.contains(obs)
    assert set(info) >= {"events", "flags"}
    assert info["events"] == ()
    assert not any(info["flags"].values())
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_render_rgb_array(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (64, 64, 3)
    np.testing.assert_array_equal(frame, obs["image"])
    env.close()


def test_tabletop_contract_clips_only_where_asked():
    """Objects seen from above the workspace's top: outside [-1, 1] unclipped (the twin, whose end effector
    never gets there), at -1 clipped (MuJoCo, whose fingertip overshoots by microns)."""
    scenario = load_scenario("rldm2025-tabletop")
    pos = np.array([[*o.position, 0.0] for o in scenario.objects])
    ee = (0.0, 0.55, 0.33)  # 3 cm above the top
    for clip in (False, True):
        contract = TabletopContract(scenario, 64, clip=clip)
        present, scale = contract.scales(START._replace(held="red_cylinder"), frozenset({"round_box"}))
        tail = contract.tail(present, START._replace(held="red_cylinder"))
        p = contract.perception(pos, ee, scale, tail)
        z = p[2:3 * len(pos):3]
        assert z.min() == (-1.0 if clip else pytest.approx(-1.1))
        held, absent = contract.names.index("red_cylinder"), contract.names.index("round_box")
        assert not p[3 * held:3 * held + 3].any() and not p[3 * absent:3 * absent + 3].any()  # the sentinels
        np.testing.assert_array_equal(contract.perceptions(pos, np.array([ee, ee]), scale, tail), [p, p])
    assert not TabletopEnv().contract.clip


def test_tabletop_contract_moves_at_most_max_move_inside_the_workspace():
    contract = TabletopContract(load_scenario("rldm2025-tabletop"), 64, clip=False)
    a = np.array([2.0, 0.0, 0.0])
    assert contract.target((0.0, 0.5, 0.1), a, 2.0, 0.05) == pytest.approx((0.05, 0.5, 0.1))
    assert contract.target((0.39, 0.5, 0.1), a, 2.0, 0.05) == (0.40, 0.5, 0.1)  # the wall
    floor = contract.low + (0.0, 0.0, 0.004)
    assert contract.target((0.0, 0.5, 0.001), np.zeros(3), 0.0, 0.05, floor) == (0.0, 0.5, 0.004)


def test_scene_without_a_renderer_takes_the_envs_frames():
    scene = Scene(load_scenario("rldm2025-tabletop"))
    assert scene.clean_frame is None and scene.renderer is None
    scene.clean_frame = np.full((8, 8, 3), 7, np.uint8)
    scene.touch([("press", "green_button")])  # no drawing: the env's frame stays
    assert (scene.frame(0.0, np.random.default_rng(0)) == 7).all()


# --- determinism ------------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("noise", [0.0, 4.0])
def test_same_seed_same_observations(env_id, noise):
    env_a, env_b = gym.make(env_id, image_noise=noise), gym.make(env_id, image_noise=noise)
    obs_a, _ = env_a.reset(seed=123)
    obs_b, _ = env_b.reset(seed=123)
    assert_obs_equal(obs_a, obs_b)
    actions = random_actions(env_a, 200, seed=7)
    seq_a, info_a = rollout(env_a, actions)
    seq_b, info_b = rollout(env_b, actions)
    for a, b in zip(seq_a, seq_b):
        assert_obs_equal(a, b)
    assert info_a == info_b


@pytest.mark.parametrize("env_id", IDS)
def test_different_seed_different_observations(env_id):
    env_a, env_b = gym.make(env_id), gym.make(env_id)
    obs_a, _ = env_a.reset(seed=1)
    obs_b, _ = env_b.reset(seed=2)
    assert not np.array_equal(obs_a["perception"], obs_b["perception"])
    actions = random_actions(env_a, 200, seed=7)
    seq_a, _ = rollout(env_a, actions)
    seq_b, _ = rollout(env_b, actions)
    differs = [not np.array_equal(a["perception"], b["perception"]) for a, b in zip(seq_a, seq_b)]
    # Same actions from different starts: the arms only meet again where the walls clip both.
    assert all(differs[:10]) and sum(differs) > 20


def test_different_seed_different_noise():
    env_a, env_b = TabletopEnv(image_noise=4.0), TabletopEnv(image_noise=4.0)
    obs_a, _ = env_a.reset(seed=1)
    obs_b, _ = env_b.reset(seed=2)
    assert not np.array_equal(obs_a["image"], obs_b["image"])


# --- snapshots ----------------------------------------------------------------------------------------
def tabletop_with_lit_button_and_held_cylinder(noise: float = 0.0) -> TabletopEnv:
    env = TabletopEnv(image_noise=noise)
    env.reset(seed=5)
    assert tabletop_do(env, "green_button") == ["G2"]
    assert tabletop_do(env, "red_cylinder") == ["G4"]
    return env


def check_roundtrip(env: gym.Env, actions: list[np.ndarray], through_json: bool = False) -> None:
    state = env.get_state()
    if through_json:
        state = json.loads(json.dumps(state))
    first_obs, first_infos = rollout(env, actions)
    env.set_state(state)
    second_obs, second_infos = rollout(env, actions)
    for a, b in zip(first_obs, second_obs):
        assert_obs_equal(a, b)
    assert first_infos == second_infos


@pytest.mark.parametrize("noise", [0.0, 3.0])
@pytest.mark.parametrize("through_json", [False, True])
def test_tabletop_state_roundtrip_lit_and_held(noise, through_json):
    env = tabletop_with_lit_button_and_held_cylinder(noise)
    state = env.get_state()
    assert "green_button" in state["scene"]["lit"]
    assert state["scene"]["held"] == "red_cylinder"
    check_roundtrip(env, low_actions(50, seed=3), through_json)
    # The snapshot holds what it held when it was taken.
    env.set_state(state)
    assert env.scene.flag_map["G2"] and env.scene.flag_map["G4"]
    assert tuple(env.ee) == tuple(state["ee"])


def test_tabletop_state_roundtrip_mid_random_run():
    env = TabletopEnv()
    env.reset(seed=11)
    rollout(env, low_actions(60, seed=4))
    check_roundtrip(env, low_actions(50, seed=5))


def test_tabletop_state_roundtrip_with_events_after_snapshot():
    """The replayed steps fire the same events: the restored world is really the old one."""
    env = TabletopEnv()
    env.reset(seed=2)
    tabletop_do(env, "orange_button")
    tabletop_do(env, "blue_button")
    tabletop_do(env, "green_button")
    state = env.get_state()
    first = [tabletop_do(env, "red_cylinder"), tabletop_do(env, "square_box")]
    assert first == [["G4"], ["G5"]]
    env.set_state(state)
    assert not env.scene.flag_map["G4"] and not env.scene.flag_map["G5"]
    assert [tabletop_do(env, "red_cylinder"), tabletop_do(env, "square_box")] == first


def test_tabletop_state_roundtrip_restores_phase():
    env = TabletopEnv()
    env.reset(seed=0)
    env.set_phase(1)
    env.reset()
    tabletop_do(env, "green_button")
    state = env.get_state()
    env.set_phase(0)
    env.reset()
    env.set_state(state)
    assert env.scene.phase == 1
    assert "orange_button" in env.scene.absent
    assert env.scene.flag_map["G2"]
    check_roundtrip(env, low_actions(50, seed=9))


@pytest.mark.parametrize("through_json", [False, True])
def test_reach2d_state_roundtrip(through_json):
    env = Reach2DEnv(image_noise=2.0)
    env.reset(seed=3)
    assert reach_ball(env, "ball_2") == ["G2"]
    state = env.get_state()
    assert "ball_2" in state["scene"]["lit"]
    check_roundtrip(env, random_actions(env, 50, seed=1), through_json)
    env.set_state(state)
    assert env.heading == state["heading"]


# --- resets -----------------------------------------------------------------------------------------
def test_tabletop_partial_reset_keeps_object_states():
    env = tabletop_with_lit_button_and_held_cylinder()
    frame_before = env.scene.clean_frame.copy()
    for _ in range(3):
        obs, info = env.reset(options={"partial": True})
        assert info["events"] == ()
        assert dict(info["flags"]) == {"G1": False, "G2": True, "G3": False, "G4": True, "G5": False, "G6": False}
        assert obs["perception"][-1] == 1.0  # gripper force: still holding
        np.testing.assert_array_equal(obs["image"], frame_before)
        x, y, z = env.ee
        assert -0.40 <= x <= 0.40 and 0.30 <= y <= 0.80 and z == pytest.approx(0.20)
    # The held cylinder can still be released into the square box once blue is pressed (G1 -> G3).
    tabletop_do(env, "orange_button")
    tabletop_do(env, "blue_button")
    assert tabletop_do(env, "square_box") == ["G5"]


def test_tabletop_full_reset_clears_object_states():
    env = tabletop_with_lit_button_and_held_cylinder()
    clean_start = TabletopEnv().reset(seed=0)[0]["image"]
    obs, info = env.reset()
    assert not any(info["flags"].values())
    assert obs["perception"][-1] == 0.0
    np.testing.assert_array_equal(obs["image"], clean_start)
    assert env.ee[2] == pytest.approx(0.20)
    # The cylinder is back in its holder and green has to be pressed again before grabbing.
    assert tabletop_do(env, "red_cylinder") == []
    env.reset(options={"partial": False})
    assert not any(env.scene.flags)


def test_reach2d_partial_reset_keeps_balls_and_heading():
    env = Reach2DEnv()
    env.reset(seed=4)
    assert reach_ball(env, "ball_1") == ["G1"]
    heading = env.heading
    for _ in range(5):
        obs, info = env.reset(options={"partial": True})
        assert info["flags"]["G1"] and sum(info["flags"].values()) == 1
        assert env.heading == heading
        x, y = env.ee
        assert 100 <= x < 2400 and 50 <= y < 200
        assert obs["perception"][6] == 1.0  # lit bit of ball 1
    obs, info = env.reset()
    assert not any(info["flags"].values())
    assert not obs["perception"][6:].any()
    x, y = env.ee
    assert 100 <= x < 2400 and 50 <= y < 300


@pytest.mark.parametrize("env_id", IDS)
def test_unknown_reset_option(env_id):
    env = gym.make(env_id).unwrapped
    with pytest.raises(ValueError, match="partal"):
        env.reset(seed=0, options={"partal": True})


# --- invalid input ------------------------------------------------------------------------------------
@pytest.mark.parametrize("action", [
    np.zeros(2), np.zeros(4), np.zeros((1, 3)), np.zeros(()), [0.0, 0.0],
    [math.nan, 0.0, 0.0], [0.0, math.inf, 0.0], [0.0, 0.0, -math.inf], np.full(3, np.nan, dtype=np.float32),
])
def test_tabletop_invalid_action(action):
    env = TabletopEnv()
    env.reset(seed=0)
    ee = env.ee
    with pytest.raises(ValueError):
        env.step(action)
    assert env.ee == ee


@pytest.mark.parametrize("action", [np.zeros(2), np.zeros(3), [math.nan], [math.inf], np.array([np.nan], np.float32)])
def test_reach2d_invalid_action(action):
    env = Reach2DEnv()
    env.reset(seed=0)
    ee, heading = env.ee, env.heading
    with pytest.raises(ValueError):
        env.step(action)
    assert env.ee == ee and env.heading == heading


def test_wrong_env_kind_is_refused():
    with pytest.raises(ScenarioError, match="reach2d"):
        TabletopEnv(scenario="icdl2022-reach")
    with pytest.raises(ScenarioError, match="tabletop"):
        Reach2DEnv(scenario="rldm2025-tabletop")
    with pytest.raises(ScenarioError):
        gym.make("hgrail/Tabletop-v0", scenario="icdl2022-reach")


@pytest.mark.parametrize("cls", [TabletopEnv, Reach2DEnv])
def test_set_phase_out_of_range(cls):
    env = cls()
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.set_phase(2)
    with pytest.raises(ValueError):
        env.set_phase(-1)


@pytest.mark.parametrize("kwargs", [{"image_size": 4}, {"image_noise": -1.0}])
@pytest.mark.parametrize("cls", [TabletopEnv, Reach2DEnv])
def test_bad_constructor_arguments(cls, kwargs):
    with pytest.raises(ValueError):
        cls(**kwargs)


def test_make_env_picks_the_scenario_env():
    from hgrail.envs import make_env

    assert isinstance(make_env("rldm2025-tabletop").unwrapped, TabletopEnv)
    assert isinstance(make_env("icdl2022-reach").unwrapped, Reach2DEnv)


# --- custom workspaces (valid scenarios the built-ins do not exercise) -----------------------------------
REACH_MINI = """\
name = "reach-mini"
env = "reach2d"
epochs = 5
[workspace]
x = [100, 2400]
y = [50, 800]
[[object]]
name = "a"
kind = "ball"
position = [1000, 600]
[[goal]]
name = "A"
event = "touch a"
[[phase]]
start_epoch = 0
"""


def test_tabletop_custom_workspace_in_space():
    from importlib import resources

    from hgrail.scenarios import parse_scenario

    text = (resources.files("hgrail.scenarios") / "builtin" / "rldm2025-tabletop.toml").read_text(encoding="utf-8")
    wide = parse_scenario(text.replace('epochs = 1500', 'epochs = 1500\n[workspace]\nx = [-0.5, 0.5]\n'
                                       'y = [0.2, 0.9]\nz = [0.0, 0.4]'), "wide.toml")
    env = TabletopEnv(scenario=wide)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    for action in random_actions(env, 100, seed=0):
        obs = env.step(action)[0]
        assert env.observation_space.contains(obs)


def test_tabletop_low_workspace_reset_inside_workspace():
    from hgrail.scenarios import parse_scenario

    text = """\
name = "low"
env = "tabletop"
epochs = 5
[workspace]
z = [0.0, 0.15]
[[object]]
name = "b"
kind = "button"
position = [0.0, 0.5]
[[goal]]
name = "B"
event = "press b"
[[phase]]
start_epoch = 0
"""
    env = TabletopEnv(scenario=parse_scenario(text, "low.toml"))
    obs, _ = env.reset(seed=0)
    assert env.ee[2] <= 0.15
    assert env.observation_space.contains(obs)


def test_reach2d_reset_with_high_workspace():
    from hgrail.scenarios import parse_scenario

    sc = parse_scenario(REACH_MINI.replace("y = [50, 800]", "y = [400, 800]"), "high.toml")
    env = Reach2DEnv(scenario=sc)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    obs, _ = env.reset(options={"partial": True})
    assert env.observation_space.contains(obs)


def test_reach2d_wide_workspace_in_space():
    from hgrail.scenarios import parse_scenario

    sc = parse_scenario(REACH_MINI.replace("x = [100, 2400]", "x = [0, 6000]").replace("[1000, 600]", "[5900, 600]"),
                        "wide.toml")
    env = Reach2DEnv(scenario=sc)
    env.reset(seed=0)
    inside = True
    for action in [1.0, 1.0] + [0.0] * 150:  # turn to heading 180, then run left to the bound
        obs = env.step(np.array([action], dtype=np.float32))[0]
        inside &= bool(env.observation_space.contains(obs))
    assert env.ee[0] < 3400
    assert inside
