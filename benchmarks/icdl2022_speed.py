"""Time per epoch of the icdl2022 preset against the authors' code (issue: reference, target >= 30x faster).

Usage: python benchmarks/icdl2022_speed.py [--epochs 1000] [--seed 1] [--set agent.KEY=VALUE ...]

Same protocol as the reference measurement (report/reference/README.md): the ICDL-2022 scenario,
evaluation every 50 epochs with 10 frozen test epochs per goal, phase 1 (epochs 0-999), one core.
The authors' code took about 0.95 s per epoch there, evaluation included.
"""

from __future__ import annotations

import argparse
import os

from reproduce_speed import cpu_counters, steal_share, yardstick  # this folder's helpers (run as a script)

from hgrail.config import ExperimentConfig, apply_overrides, system_config
from hgrail.experiment.driver import Run
from hgrail.report.compare import REFERENCE_SECONDS_PER_EPOCH


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epochs", type=int, default=1000, help="epochs of phase 1 to time (default 1000)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override")
    args = parser.parse_args()
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    config = ExperimentConfig(scenario="icdl2022-reach", system="icdl2022", seed=args.seed,
                              agent=system_config("icdl2022"))
    run = Run(apply_overrides(config, dict(kv.split("=", 1) for kv in args.set)))
    counters, cpu0 = cpu_counters(), os.times()
    while run.epoch < args.epochs:  # the full 3000-epoch schedule; only its first epochs are timed
        run.step()
    cpu = os.times()
    per_epoch = run.result.wall_time / args.epochs
    steps = run.result.env_steps + run.result.eval_steps
    print(f"icdl2022 preset, epochs 0-{args.epochs - 1} with evaluation every 50, seed {args.seed}, one core")
    print(f"ours            {per_epoch:.4f} s per epoch ({steps:,} steps, {steps / run.result.wall_time:,.0f} steps/s)")
    print(f"authors' code   {REFERENCE_SECONDS_PER_EPOCH:.4f} s per epoch (measured on this machine)")
    print(f"speed-up        {REFERENCE_SECONDS_PER_EPOCH / per_epoch:.0f}x (target >= 30x)")
    print(f"CPU time        {cpu.user + cpu.system - cpu0.user - cpu0.system:.1f} s (stolen by the hypervisor "
          f"meanwhile: {steal_share(counters, cpu_counters())})")
    print(f"yardstick       {yardstick()}")


if __name__ == "__main__":
    main()
