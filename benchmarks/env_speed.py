"""Environment steps per second with the camera frame, one process (issue: foundation, target >= 50,000).

Usage: python benchmarks/env_speed.py [--steps N] [--repeats R]

Each env is stepped with pre-drawn random actions, with a partial reset every 70 steps and a full reset
every 8 trials (the agent's time scales). Reported: the best of R repeats (least disturbed by other load),
for the raw env and for the ``gymnasium.make`` wrapped env, with noise off and on; beside it the steps per
CPU second of that repeat and the share of CPU time the hypervisor stole during the R repeats.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
from reproduce_speed import cpu_counters, steal_share  # this folder's helpers (run as a script)

import hgrail  # noqa: F401  (registers the envs)


def steps_per_second(env: gym.Env, steps: int, seed: int = 0) -> tuple[float, float]:
    """Steps per wall second and per CPU second of this process."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps, *env.action_space.shape)).astype(np.float32)
    env.reset(seed=seed)
    start, cpu = time.perf_counter(), time.process_time()
    for i in range(steps):
        env.step(actions[i])
        if i % 70 == 69:
            env.reset(options=None if i % 560 == 559 else {"partial": True})
    return steps / (time.perf_counter() - start), steps / (time.process_time() - cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"{'env':<22}{'variant':<28}{'steps/s':>10}{'per CPU s':>11}{'stolen':>8}")
    for env_id in ("hgrail/Tabletop-v0", "hgrail/Reach2D-v0"):
        for variant, kwargs, raw in (("raw, clean frames", {}, True), ("gymnasium.make wrappers", {}, False),
                                     ("raw, image_noise=5", {"image_noise": 5.0}, True)):
            env = gym.make(env_id, disable_env_checker=True, **kwargs)
            target = env.unwrapped if raw else env
            counters = cpu_counters()
            wall, cpu = max(steps_per_second(target, args.steps) for _ in range(args.repeats))
            print(f"{env_id:<22}{variant:<28}{wall:>10,.0f}{cpu:>11,.0f}{steal_share(counters, cpu_counters()):>8}")


if __name__ == "__main__":
    main()
