"""Time per epoch of the icdl2022 preset against the authors' code (issue: reference, target >= 30x faster).

Usage: python benchmarks/icdl2022_speed.py [--epochs 1000] [--seed 1]

Same protocol as the reference measurement (report/reference/README.md): the ICDL-2022 scenario,
evaluation every 50 epochs with 10 frozen test epochs per goal, phase 1 (epochs 0-999), one core.
The authors' code took about 0.95 s per epoch there, evaluation included.
"""

from __future__ import annotations

import argparse
import os

from hgrail.config import ExperimentConfig, system_config
from hgrail.experiment.driver import Run
from hgrail.report.compare import REFERENCE_SECONDS_PER_EPOCH


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epochs", type=int, default=1000, help="epochs of phase 1 to time (default 1000)")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    config = ExperimentConfig(scenario="icdl2022-reach", system="icdl2022", seed=args.seed,
                              agent=system_config("icdl2022"))
    run = Run(config)  # the full 3000-epoch schedule; only its first epochs are timed
    while run.epoch < args.epochs:
        run.step()
    per_epoch = run.result.wall_time / args.epochs
    steps = run.result.env_steps + run.result.eval_steps
    print(f"icdl2022 preset, epochs 0-{args.epochs - 1} with evaluation every 50, seed {args.seed}, one core")
    print(f"ours            {per_epoch:.4f} s per epoch ({steps:,} steps, {steps / run.result.wall_time:,.0f} steps/s)")
    print(f"authors' code   {REFERENCE_SECONDS_PER_EPOCH:.4f} s per epoch (measured on this machine)")
    print(f"speed-up        {REFERENCE_SECONDS_PER_EPOCH / per_epoch:.0f}x (target >= 30x)")


if __name__ == "__main__":
    main()
