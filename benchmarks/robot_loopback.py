"""Steps per second of hgrail/UR5eReal-v0 through `hgrail robot simulate` (ur_rtde over TCP), beside the twin's.

Usage: python benchmarks/robot_loopback.py [--steps N]   (starts and stops its own simulator)

Random actions, a partial reset every 70 steps (an epoch of the default protocol). Printed: wall time,
steps/s, CPU time of this process and of the simulator, and the hypervisor's steal share meanwhile.
The simulator completes a move at once: the figure is the cost of the path (ur_rtde, TCP, the fake
controller), not of an arm; a real UR5e at 0.25 m/s manages about 5 steps/s (docs/real-robot.md).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from reproduce_speed import cpu_counters, steal_share

from hgrail.envs.tabletop_v0 import TabletopEnv


def rate(env, actions) -> tuple[float, float, str]:
    """Wall seconds, CPU seconds of this process, steal share."""
    env.reset(seed=0)
    counters, wall, cpu = cpu_counters(), time.perf_counter(), time.process_time()
    for i, a in enumerate(actions):
        env.step(a)
        if i % 70 == 69:
            env.reset(options={"partial": True})
    return time.perf_counter() - wall, time.process_time() - cpu, steal_share(counters, cpu_counters())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (args.steps, 3)).astype(np.float32)
    with tempfile.TemporaryDirectory() as tmp:
        robot = Path(tmp) / "robot.toml"
        subprocess.run([sys.executable, "-m", "hgrail.cli", "robot", "init", "--host", "127.0.0.1", "--out",
                        str(robot)], check=True, capture_output=True)
        sim = subprocess.Popen([sys.executable, "-m", "hgrail.cli", "robot", "simulate"], stdout=subprocess.PIPE,
                               text=True)
        try:
            sim.stdout.readline()
            from hgrail.envs.ur5e_real_v0 import UR5eRealEnv

            real = UR5eRealEnv("rldm2025-tabletop", robot=str(robot))
            loop = rate(real, actions)
            real.close()
        finally:
            sim.terminate()
            sim.wait()
            sim.stdout.close()
    sim_cpu = os.times().children_user + os.times().children_system
    twin = rate(TabletopEnv("rldm2025-tabletop"), actions)
    print(f"{args.steps} steps, random actions")
    print(f"{'env':<42}{'wall s':>8}{'steps/s':>10}{'cpu s':>8}{'steal':>7}")
    for name, (wall, cpu, stolen) in (("UR5eReal-v0 via simulate (ur_rtde, TCP)", loop),
                                      ("Tabletop-v0 (the twin)", twin)):
        print(f"{name:<42}{wall:>8.2f}{args.steps / wall:>10,.0f}{cpu:>8.2f}{stolen:>7}")
    print(f"simulator process CPU (whole life, incl. start-up): {sim_cpu:.2f} s")


if __name__ == "__main__":
    main()
