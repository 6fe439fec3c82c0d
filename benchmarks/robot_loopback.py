"""Steps per second of hgrail/UR5eReal-v0 through `hgrail robot simulate` (ur_rtde over TCP), beside the twin's.

Usage: python benchmarks/robot_loopback.py [--steps N]   (starts and stops its own simulator)
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hgrail.envs.tabletop_v0 import TabletopEnv


def rate(env, actions) -> tuple[float, float]:
    env.reset(seed=0)
    wall, cpu = time.perf_counter(), time.process_time()
    for i, a in enumerate(actions):
        env.step(a)
        if i % 70 == 69:
            env.reset(options={"partial": True})
    return len(actions) / (time.perf_counter() - wall), time.process_time() - cpu


def steal() -> float:
    with open("/proc/stat") as f:
        fields = [int(v) for v in f.readline().split()[1:]]
    return fields[7] / sum(fields) if len(fields) > 7 else 0.0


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
            s0 = steal()
            loop, loop_cpu = rate(real, actions)
            real.close()
        finally:
            sim.terminate()
            sim.wait()
            sim.stdout.close()
    twin, twin_cpu = rate(TabletopEnv("rldm2025-tabletop"), actions)
    print(f"{'env':<40}{'steps/s':>10}{'cpu s':>8}")
    print(f"{'UR5eReal-v0 via simulate (ur_rtde, TCP)':<40}{loop:>10,.0f}{loop_cpu:>8.2f}")
    print(f"{'Tabletop-v0 (the twin)':<40}{twin:>10,.0f}{twin_cpu:>8.2f}")
    print(f"host steal share (since boot, at start): {100 * s0:.1f}%")


if __name__ == "__main__":
    main()
