"""``hgrail/UR5eTabletop-v0`` (issue 6): Gymnasium contract, determinism, snapshots, physics facts, parity
with the kinematic twin, and the message when the optional MuJoCo extra is missing.

The generic contract tests of tests/test_envs.py run on this env too (it is in ENV_IDS). One env is built
per module where tests allow it: a build costs about 1 s (mesh loading) and the first EGL context 3 s.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")  # before the first `import mujoco`, as the env does (headless)
pytest.importorskip("mujoco")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from hgrail.cli import main  # noqa: E402
from hgrail.envs.mujoco_scene import MissingExtraError, import_mujoco, robot_model_paths  # noqa: E402
from hgrail.envs.tabletop_v0 import TabletopEnv  # noqa: E402
from hgrail.envs.ur5e_tabletop_v0 import UR5eTabletopEnv  # noqa: E402
from hgrail.scenarios import load_scenario, parse_scenario  # noqa: E402
from hgrail.scenarios.generate import generate_scenario  # noqa: E402
from scripted import low_actions, tabletop_do  # noqa: E402


@pytest.fixture(scope="module")
def env() -> UR5eTabletopEnv:
    e = UR5eTabletopEnv()
    yield e
    e.close()


def rollout(env, actions):
    obs, infos = [], []
    for a in actions:
        o, r, term, trunc, info = env.step(a)
        assert r == 0.0 and not term and not trunc
        obs.append(o)
        infos.append((tuple(info["events"]), dict(info["flags"]), info["phase"]))
    return obs, infos


def assert_same(first, second) -> None:
    (obs_a, info_a), (obs_b, info_b) = first, second
    assert info_a == info_b
    for a, b in zip(obs_a, obs_b):
        np.testing.assert_array_equal(a["perception"], b["perception"])
        np.testing.assert_array_equal(a["image"], b["image"])


# --- contract -------------------------------------------------------------------------------------
def test_check_env(env):
    check_env(env, skip_render_check=True)


def test_same_layout_as_the_twin(env):
    twin = TabletopEnv()
    assert env.observation_space == twin.observation_space
    assert env.action_space == twin.action_space
    obs, info = env.reset(seed=0)
    twin_obs, twin_info = twin.reset(seed=0)
    assert set(info) == set(twin_info) and dict(info["flags"]) == dict(twin_info["flags"])
    # Presence and lit bits and the gripper bit agree; the image is a real top view of the same table.
    n = len(env.scenario.objects)
    np.testing.assert_array_equal(obs["perception"][3 * n:], twin_obs["perception"][3 * n:])
    assert obs["image"].shape == twin_obs["image"].shape == (64, 64, 3)


def test_perception_stays_in_its_box_when_the_fingertip_overshoots(env):
    """Physics carries the fingertip microns above the workspace's top (seed 1, 16 random steps): the
    contract clips, so the perception stays in the observation space."""
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    for _ in range(16):
        obs = env.step(rng.uniform(-1, 1, 3).astype(np.float32))[0]
    assert env.contract.clip and env.ee[2] > env.contract.high[2]
    assert env.observation_space.contains(obs)


def test_tabletop_and_mujoco_scenarios_both_run():
    from hgrail.envs import make_env

    assert isinstance(make_env("rldm2025-tabletop-mujoco").unwrapped, UR5eTabletopEnv)
    mujoco_text = load_scenario("rldm2025-tabletop-mujoco").text
    tabletop_text = load_scenario("rldm2025-tabletop").text
    strip = [line for line in mujoco_text.splitlines() if not line.startswith(("#", "name", "env", "description"))]
    assert strip == [line for line in tabletop_text.splitlines()
                     if not line.startswith(("#", "name", "env", "description"))]


@pytest.mark.slow
def test_same_seed_same_run():
    a, b = UR5eTabletopEnv(image_noise=3.0), UR5eTabletopEnv(image_noise=3.0)
    actions = low_actions(120, seed=1)
    a.reset(seed=4)
    b.reset(seed=4)
    assert_same(rollout(a, actions), rollout(b, actions))


# --- snapshots ------------------------------------------------------------------------------------
@pytest.mark.parametrize("through_json", [False, True])
def test_state_roundtrip_lit_and_held(env, through_json):
    env.reset(seed=5)
    assert tabletop_do(env, "green_button") == ["G2"]
    assert tabletop_do(env, "red_cylinder") == ["G4"]
    state = env.get_state()
    if through_json:
        state = json.loads(json.dumps(state))
    actions = low_actions(40, seed=3)
    first = rollout(env, actions)
    env.set_state(state)
    assert env.scene.flag_map["G2"] and env.scene.flag_map["G4"]
    assert_same(first, rollout(env, actions))


def test_state_roundtrip_replays_events(env):
    """Snapshot, grab and place; restore: the same events happen again, at the same steps."""
    env.reset(seed=2)
    for name in ("orange_button", "blue_button", "green_button"):
        tabletop_do(env, name)
    state = env.get_state()
    first = [tabletop_do(env, "red_cylinder"), tabletop_do(env, "square_box")]
    assert first == [["G4"], ["G5"]]
    env.set_state(state)
    assert not env.scene.flag_map["G4"] and env.scene.state.held is None
    assert [tabletop_do(env, "red_cylinder"), tabletop_do(env, "square_box")] == first


def test_state_roundtrip_restores_phase(env):
    env.reset(seed=0)
    env.set_phase(1)
    env.reset()
    tabletop_do(env, "green_button")
    state = env.get_state()
    env.set_phase(0)
    env.reset()
    env.set_state(state)
    assert env.scene.phase == 1 and "orange_button" in env.scene.absent
    actions = low_actions(30, seed=9)
    first = rollout(env, actions)
    env.set_state(state)
    assert_same(first, rollout(env, actions))
    env.set_phase(0)


# --- physical facts -------------------------------------------------------------------------------
def test_press_is_read_from_the_joint_and_the_light_latches(env):
    env.reset(seed=0)
    cap = env.sm.button_qpos["green_button"]
    geom = env.sm.cap_geom["green_button"]
    off = env.model.geom_rgba[geom].copy()
    assert tabletop_do(env, "green_button") == ["G2"]
    assert env.data.qpos[cap] < -0.01  # the cap is down, on its spring
    lit = env.model.geom_rgba[geom].copy()
    assert (lit[:3] > off[:3]).all()
    for _ in range(3):
        env.step(np.array([0, 0, 1], dtype=np.float32))
    assert env.data.qpos[cap] > -0.001  # the spring pushed it back up
    np.testing.assert_array_equal(env.model.geom_rgba[geom], lit)  # still lit
    env.reset(options={"partial": True})
    np.testing.assert_array_equal(env.model.geom_rgba[geom], lit)
    env.reset()
    np.testing.assert_array_equal(env.model.geom_rgba[geom], off)


def test_grasp_is_held_by_contacts_and_released_into_the_box(env):
    env.reset(seed=0)
    assert tabletop_do(env, "red_cylinder") == []  # G4 needs G2: the fingers stay open
    assert env.scene.state.held is None
    tabletop_do(env, "green_button")
    assert tabletop_do(env, "red_cylinder") == ["G4"]
    assert env._touching_pads("red_cylinder")
    assert env.data.eq_active[env.sm.clamp["red_cylinder"]] == 0  # no weld holds it: the fingers do
    body = env.sm.body["red_cylinder"]
    tabletop_do(env, "round_box", height=0.15)  # carried at height (the round box is absent: no release)
    assert env.data.xpos[body][2] > 0.1 and env.scene.state.held == "red_cylinder"
    # Partial reset: the arm moves to a new start and the cylinder comes along in the fingers.
    obs, _ = env.reset(options={"partial": True})
    assert obs["perception"][-1] == 1.0 and env._touching_pads("red_cylinder")
    assert tabletop_do(env, "square_box") == []  # G5 needs G3
    for name in ("orange_button", "blue_button"):
        tabletop_do(env, name)
    assert tabletop_do(env, "square_box") == ["G5"]
    box = env.scenario.object("square_box").position
    assert np.hypot(*(env.data.xpos[body][:2] - box)) < 0.05 and env.data.xpos[body][2] < 0.06


def test_round_box_appears_with_phase_one(env):
    env.reset(seed=0)
    frame0 = env.render_view("top", 64, 64)
    box = env.sm.body["round_box"]
    assert env.data.xpos[box][2] < -1.0  # parked under the table in phase 0
    env.set_phase(1)
    env.reset()
    assert env.data.xpos[box][2] == pytest.approx(0.0)
    assert env.data.xpos[env.model.body_parentid[env.sm.body["orange_button"]]][2] < -1.0
    assert not np.array_equal(env.render_view("top", 64, 64), frame0)
    assert env.render_view().shape == (480, 640, 3)
    env.set_phase(0)


def test_agent_camera_hides_the_robot(env):
    """Moving the arm around high above the table changes no pixel of the agent's frame."""
    obs, _ = env.reset(seed=3)
    for a in ([1, 0, 0], [0, 1, 0], [-1, -1, 0]):
        nxt = env.step(np.array(a, dtype=np.float32))[0]
        np.testing.assert_array_equal(nxt["image"], obs["image"])


# --- parity with the twin -------------------------------------------------------------------------
GENERATED = generate_scenario(6, 3, 2, seed=4, env="tabletop")


def plan(scenario) -> list[str]:
    """A visit order that first fails preconditions and then reaches every goal it can."""
    buttons = [o.name for o in scenario.objects if o.kind == "button"]
    cylinders = [o.name for o in scenario.objects if o.kind == "cylinder"]
    boxes = [o.name for o in scenario.objects if o.kind == "box"]
    # The boxes in both orders: exclusive boxes (G5 / G6) are each reached in some pass.
    return cylinders + boxes + buttons[::-1] + buttons + cylinders + boxes[::-1] + buttons + cylinders + boxes


def events_per_phase(env, scenario) -> list[list[list[str]]]:
    env.reset(seed=0)
    out = []
    for k in range(len(scenario.phases)):
        env.set_phase(k)
        env.reset()
        out.append([tabletop_do(env, name) for name in plan(scenario)])
    return out


@pytest.mark.slow
@pytest.mark.parametrize("text", [None, GENERATED], ids=["rldm2025-tabletop", "generated"])
def test_parity_with_the_twin(text):
    scenario = load_scenario("rldm2025-tabletop") if text is None else parse_scenario(text, "generated.toml")
    twin = events_per_phase(TabletopEnv(scenario=scenario), scenario)
    physics = UR5eTabletopEnv(scenario=scenario)
    assert events_per_phase(physics, scenario) == twin
    reached = {g for phase in twin for step in phase for g in step}
    assert reached == {g.name for g in scenario.goals}  # the plan is a real test: every goal happens
    physics.close()


# --- model path and the missing extra --------------------------------------------------------------
def test_model_dir_override(tmp_path, monkeypatch):
    ur5e, gripper = robot_model_paths()
    assert robot_model_paths(ur5e.parent.parent) == (ur5e, gripper)
    monkeypatch.setenv("HGRAIL_MENAGERIE", str(ur5e.parent.parent))
    assert robot_model_paths() == (ur5e, gripper)
    with pytest.raises(FileNotFoundError, match="Menagerie checkout"):
        robot_model_paths(tmp_path)


def test_missing_mujoco_is_one_line(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # `import mujoco` now raises ImportError
    with pytest.raises(MissingExtraError, match=r'pip install "hgrail\[mujoco\]"') as err:
        import_mujoco()
    assert "\n" not in str(err.value)
    with pytest.raises(MissingExtraError):
        UR5eTabletopEnv()
    for argv in (["render", "--scenario", "rldm2025-tabletop-mujoco", "--out", str(tmp_path / "x.png")],
                 ["run", "--scenario", "rldm2025-tabletop-mujoco", "--epochs", "1", "--out", str(tmp_path / "r")]):
        assert main(argv) == 2
        stderr = capsys.readouterr().err
        assert stderr.count("\n") == 1 and 'pip install "hgrail[mujoco]"' in stderr and "Traceback" not in stderr


def test_exact_model_needs_an_env_that_has_one(capsys, tmp_path):
    from hgrail.config import ConfigError, ExperimentConfig, apply_overrides, system_config
    from hgrail.experiment.driver import Run

    config = apply_overrides(ExperimentConfig(scenario="rldm2025-tabletop-mujoco", epochs=5,
                                              agent=system_config("hgrail")), {"agent.world_model": "exact"})
    with pytest.raises(ConfigError, match="no exact forward model"):
        Run(config)
    code = main(["run", "--scenario", "rldm2025-tabletop-mujoco", "--epochs", "5", "--set", "agent.world_model=exact",
                 "--out", str(tmp_path / "unused")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "agent.world_model=learned" in err


def test_render_clip_writes_gif_and_mp4(capsys, tmp_path):
    """Issue 14, item 6: the MP4 (ffmpeg shipped by imageio-ffmpeg) holds every frame of the scripted epoch."""
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    from PIL import Image

    assert main(["render", "--clip", "--out", str(tmp_path / "clip.gif")]) == 0
    out = capsys.readouterr().out
    steps = int(out.split(": ")[1].split()[0])
    assert f"{tmp_path / 'clip.gif'} and {tmp_path / 'clip.mp4'}" in out and steps > 20
    decoded = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-i", str(tmp_path / "clip.mp4"),
                              "-f", "rawvideo", "-pix_fmt", "rgb24", "-"], capture_output=True, check=True).stdout
    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-i", str(tmp_path / "clip.mp4")], capture_output=True,
                           text=True).stderr
    assert "Video: h264" in probe and "448x192" in probe, probe
    frames = np.frombuffer(decoded, np.uint8).reshape(-1, 192, 448, 3)
    assert len(frames) == steps
    with Image.open(tmp_path / "clip.gif") as gif:
        first = np.asarray(gif.convert("RGB"), dtype=np.int16)
    assert first.shape == frames[0].shape
    assert np.abs(first - frames[0]).mean() < 8  # the same picture, up to the GIF's palette and H.264's loss
    assert not list(tmp_path.glob("*.tmp*"))
