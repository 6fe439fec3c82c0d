"""Speed of one whole H-GRAIL run with evaluation (issue: agent, target <= 60 s for 1500 epochs, one core).

Usage: python benchmarks/agent_speed.py [--epochs 1500] [--seed 0] [--system hgrail] [--scenario NAME]

Prints the wall time, the process's CPU time and the share of the machine's CPU time the hypervisor stole
meanwhile (on a shared VM these explain most of the spread between measurements), the steps per second of
the whole agent + env loop (training and frozen test epochs together) and the peak resident memory.
"""

from __future__ import annotations

import argparse
import os
import resource

from reproduce_speed import cpu_counters, steal_share, yardstick  # this folder's helpers (run as a script)

from hgrail.config import ExperimentConfig, system_config
from hgrail.experiment.driver import run_experiment


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epochs", type=int, default=1500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--system", default="hgrail")
    parser.add_argument("--scenario", default="rldm2025-tabletop")
    args = parser.parse_args()
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core, as the target says
    config = ExperimentConfig(scenario=args.scenario, system=args.system, seed=args.seed, epochs=args.epochs,
                              agent=system_config(args.system))
    counters, cpu0 = cpu_counters(), os.times()
    result = run_experiment(config)
    cpu = os.times()
    cpu_s = cpu.user + cpu.system - cpu0.user - cpu0.system
    steps = result.env_steps + result.eval_steps
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{args.system} on {args.scenario}, {args.epochs} epochs, evaluation every {config.eval_every}, "
          f"seed {args.seed}")
    print(f"wall time          {result.wall_time:8.1f} s   (target <= 60 s for 1500 epochs)")
    print(f"CPU time           {cpu_s:8.1f} s   (stolen by the hypervisor meanwhile: "
          f"{steal_share(counters, cpu_counters())})")
    print(f"steps              {steps:8,d}     ({result.env_steps:,} training + {result.eval_steps:,} evaluation)")
    print(f"agent+env loop     {steps / result.wall_time:8,.0f} steps/s")
    print(f"peak memory (RSS)  {peak_mib:8.0f} MiB")
    print(f"yardstick          {yardstick()}")


if __name__ == "__main__":
    main()
