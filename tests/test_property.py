"""Property tests: arbitrary action sequences never break the environments (SPEC §3)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hgrail.envs.reach2d_v0 import Reach2DEnv
from hgrail.envs.tabletop_v0 import TabletopEnv

SETTINGS = settings(max_examples=50, deadline=None)


def floats() -> st.SearchStrategy[float]:
    return st.one_of(st.just(0.0), st.just(-1.0), st.just(1.0), st.just(2.0), st.just(-2.0),
                     st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False))


RESET = st.sampled_from(["partial", "full"])


def program(width: int) -> st.SearchStrategy[list]:
    """Actions of ``width`` floats in [-2, 2], with occasional partial or full resets."""
    action = st.lists(floats(), min_size=width, max_size=width)
    step = st.one_of(action, action, action, action, action, action, action, action, action, RESET)
    return st.lists(step, min_size=1, max_size=120)


def run(env, steps: list, seed: int, phase: int) -> None:
    env.set_phase(phase)
    obs, info = env.reset(seed=seed)
    assert env.observation_space.contains(obs)
    for item in steps:
        if item == "partial":
            obs, info = env.reset(options={"partial": True})
            assert info["events"] == ()
        elif item == "full":
            obs, info = env.reset()
            assert not any(info["flags"].values())
        else:
            obs, reward, terminated, truncated, info = env.step(np.array(item, dtype=np.float32))
            assert reward == 0.0 and not terminated and not truncated
        assert env.observation_space.contains(obs), (item, obs["perception"])
        assert set(info["events"]) <= {g for g, v in info["flags"].items() if v}
        assert info["phase"] == phase


@SETTINGS
@given(steps=program(3), seed=st.integers(0, 2**31 - 1), phase=st.sampled_from([0, 1]),
       noise=st.sampled_from([0.0, 8.0]))
def test_tabletop_random_programs(steps, seed, phase, noise):
    env = TabletopEnv(image_noise=noise)
    run(env, steps, seed, phase)
    ws = env.scenario.workspace
    assert all(ws[axis][0] <= v <= ws[axis][1] for axis, v in zip("xyz", env.ee))


@SETTINGS
@given(steps=program(1), seed=st.integers(0, 2**31 - 1), phase=st.sampled_from([0, 1]),
       noise=st.sampled_from([0.0, 8.0]))
def test_reach2d_random_programs(steps, seed, phase, noise):
    env = Reach2DEnv(image_noise=noise)
    run(env, steps, seed, phase)
    (x0, x1), (y0, y1) = env.scenario.workspace["x"], env.scenario.workspace["y"]
    assert x0 <= env.ee[0] <= x1 and y0 <= env.ee[1] <= y1


@SETTINGS
@given(steps=st.lists(st.lists(floats(), min_size=3, max_size=3), min_size=1, max_size=60),
       seed=st.integers(0, 2**31 - 1))
def test_tabletop_step_is_at_most_max_move(steps, seed):
    env = TabletopEnv()
    env.reset(seed=seed)
    for item in steps:
        before = np.array(env.ee)
        env.step(np.array(item, dtype=np.float32))
        assert np.linalg.norm(np.array(env.ee) - before) <= env.max_move + 1e-9
