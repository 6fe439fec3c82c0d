"""Camera frames (SPEC §3): they show objects only, so they change exactly when the scene changes."""

from __future__ import annotations

import numpy as np
import pytest

from hgrail.envs.reach2d_v0 import Reach2DEnv
from hgrail.envs.rendering import COLORS
from hgrail.envs.tabletop_v0 import TabletopEnv
from scripted import reach_ball, tabletop_do

RED = np.array(COLORS["red"], dtype=np.uint8)


def changed(a: np.ndarray, b: np.ndarray) -> bool:
    return not np.array_equal(a, b)


def check_frames_follow_events(first_obs: dict, record: list) -> int:
    """Consecutive frames differ exactly at the steps with events; return the number of such steps."""
    previous = first_obs["image"]
    n_events = 0
    for step, (obs, info) in enumerate(record):
        frame = obs["image"]
        assert changed(frame, previous) == bool(info["events"]), f"step {step}: events {info['events']}"
        n_events += bool(info["events"])
        previous = frame
    return n_events


def random_low_moves(env, record: list, n: int, rng: np.random.Generator) -> None:
    for _ in range(n):
        a = rng.uniform(-1.0, 1.0, size=3)
        a[2] = rng.uniform(-1.0, 0.4)
        obs, _, _, _, info = env.step(a.astype(np.float32))
        record.append((obs, info))


def object_mask(env, name: str, at: str | None = None) -> np.ndarray:
    """Pixels of object ``name``'s footprint, drawn at object ``at`` (default: its own position)."""
    obj = env.scenario.object(name)
    x, y = env.scenario.object(at or name).position
    return env.scene.renderer.camera.disk(x, y, obj.size)


# --- frames change exactly with events ------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_tabletop_frames_change_exactly_at_events(seed):
    rng = np.random.default_rng(seed)
    env = TabletopEnv()
    first, _ = env.reset(seed=seed)
    record: list = []
    random_low_moves(env, record, 100, rng)
    for name in ("blue_button", "red_cylinder", "orange_button", "blue_button", "green_button", "red_cylinder",
                 "round_box", "square_box"):
        tabletop_do(env, name, record=record)
        random_low_moves(env, record, 20, rng)
    assert check_frames_follow_events(first, record) >= 3  # at least G2 and G4 and G5 in these runs
    assert env.scene.flag_map["G5"]

    # Phase 1, within one epoch (after the full reset that starts it).
    env.set_phase(1)
    first, _ = env.reset()
    record = []
    for name in ("orange_button", "green_button", "blue_button", "red_cylinder", "round_box", "square_box"):
        tabletop_do(env, name, record=record)
        random_low_moves(env, record, 20, rng)
    assert check_frames_follow_events(first, record) >= 4
    assert env.scene.flag_map["G6"] or env.scene.flag_map["G5"]


def test_tabletop_frame_constant_while_the_arm_moves():
    rng = np.random.default_rng(5)
    env = TabletopEnv()
    first, _ = env.reset(seed=5)
    for _ in range(300):
        # High moves: the arm sweeps the whole table above every contact height.
        a = rng.uniform(-1.0, 1.0, size=3)
        obs, _, _, _, info = env.step(a.astype(np.float32))
        if env.ee[2] > 0.10:
            assert info["events"] == ()
        if not info["events"]:
            np.testing.assert_array_equal(obs["image"], first["image"])
        first = obs


@pytest.mark.parametrize("seed", [0, 3])
def test_reach2d_frames_change_exactly_at_events(seed):
    rng = np.random.default_rng(seed)
    env = Reach2DEnv()
    first, _ = env.reset(seed=seed)
    record: list = []
    for name in ("ball_4", "ball_2", "ball_4", "ball_6", "ball_3", "ball_5", "ball_6", "ball_1"):
        reach_ball(env, name, record=record)
        for _ in range(30):
            obs, _, _, _, info = env.step(rng.uniform(-1.0, 1.0, size=1).astype(np.float32))
            record.append((obs, info))
    assert check_frames_follow_events(first, record) >= 6
    assert all(env.scene.flags)


# --- what the frame shows -----------------------------------------------------------------------------------
def test_pressed_button_changes_only_its_own_pixels():
    env = TabletopEnv()
    env.reset(seed=0)
    before = env.scene.clean_frame.copy()
    assert tabletop_do(env, "green_button") == ["G2"]
    diff = (env.scene.clean_frame != before).any(axis=-1)
    mask = object_mask(env, "green_button")
    assert diff.any()
    assert not (diff & ~mask).any()
    assert diff[mask].mean() > 0.9


def test_grasped_cylinder_disappears_and_placed_cylinder_shows_in_box():
    env = TabletopEnv()
    obs, _ = env.reset(seed=0)
    cyl_home = object_mask(env, "red_cylinder")
    cyl_in_box = object_mask(env, "red_cylinder", at="square_box")
    box = object_mask(env, "square_box") | env.scene.renderer.camera.square(
        *env.scenario.object("square_box").position, env.scenario.object("square_box").size)
    # At the start the cylinder is drawn in its holder and the box is empty.
    assert (obs["image"][cyl_home] == RED).all()
    assert not (obs["image"][cyl_in_box] == RED).all(axis=-1).any()

    for name in ("orange_button", "blue_button", "green_button"):
        tabletop_do(env, name)
    before_grab = env.scene.clean_frame.copy()
    assert tabletop_do(env, "red_cylinder") == ["G4"]
    held = env.step(np.zeros(3, dtype=np.float32))[0]["image"]
    # Held: hidden by the arm, the empty holder shows again, nowhere is red.
    assert not (held == RED).all(axis=-1).any()
    assert (held[cyl_home] != RED).any(axis=-1).all()
    diff = (held != before_grab).any(axis=-1)
    assert diff.any() and not (diff & ~cyl_home).any()

    assert tabletop_do(env, "square_box") == ["G5"]
    placed = env.step(np.zeros(3, dtype=np.float32))[0]["image"]
    assert (placed[cyl_in_box] == RED).all()
    red = (placed == RED).all(axis=-1)
    assert not (red & ~box).any()  # every red pixel is inside the box
    assert not (red & cyl_home).any()
    diff = (placed != held).any(axis=-1)
    assert diff.any() and not (diff & ~box).any()


def test_round_box_appears_in_phase1():
    env = TabletopEnv()
    phase0, _ = env.reset(seed=0)
    env.set_phase(1)
    phase1, _ = env.reset()
    round_box = object_mask(env, "round_box")
    background = np.array(env.scene.renderer.background, dtype=np.uint8)
    assert (phase0["image"][round_box] == background).all()
    assert not (phase1["image"][round_box] == background).all(axis=-1).any()


def test_reach2d_lit_ball_changes_only_its_pixels():
    env = Reach2DEnv()
    env.reset(seed=0)
    before = env.scene.clean_frame.copy()
    assert reach_ball(env, "ball_3") == ["G3"]
    diff = (env.scene.clean_frame != before).any(axis=-1)
    obj = env.scenario.object("ball_3")
    mask = env.scene.renderer.camera.disk(*obj.position, obj.size)
    assert diff.any() and not (diff & ~mask).any()


def test_observed_frame_is_a_fresh_copy():
    env = TabletopEnv()
    obs, _ = env.reset(seed=0)
    obs["image"][:] = 0
    again = env.step(np.zeros(3, dtype=np.float32))[0]["image"]
    assert again.any()
    assert not env.scene.clean_frame.flags.writeable


# --- noise ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("cls", [TabletopEnv, Reach2DEnv])
@pytest.mark.parametrize("sigma", [2.0, 5.0])
def test_noisy_frames(cls, sigma):
    env = cls(image_noise=sigma)
    env.reset(seed=0)
    still = np.zeros(env.action_space.shape, dtype=np.float32)
    if cls is Reach2DEnv:
        env.ee, env.heading = (100.0, 50.0), 180.0  # pushes against the bound: the arm does not move
    frames = [env.step(still)[0]["image"] for _ in range(4)]
    clean = env.scene.clean_frame.astype(np.int64)
    assert changed(frames[0], frames[1])  # same state, different noise
    diffs = np.stack([f.astype(np.int64) - clean for f in frames])
    assert np.abs(diffs).max() <= 6 * sigma + 1
    assert diffs.std() == pytest.approx(sigma, rel=0.2)
    assert abs(diffs.mean()) < 0.2 * sigma
    # Noise sits on top of the clean frame: the mean of many frames comes back to it.
    mean = np.mean([env.step(still)[0]["image"].astype(np.float64) for _ in range(200)], axis=0)
    assert np.abs(mean - clean).mean() < 0.15 * sigma + 0.1


def test_noiseless_frames_are_identical():
    env = TabletopEnv(image_noise=0.0)
    env.reset(seed=0)
    a = env.step(np.zeros(3, dtype=np.float32))[0]["image"]
    b = env.step(np.zeros(3, dtype=np.float32))[0]["image"]
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, env.scene.clean_frame)
