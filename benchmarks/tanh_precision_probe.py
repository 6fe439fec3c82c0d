"""How often would a float32 tanh in U_g's forward pass rank another candidate first? (dev/README, the nineteenth)

Usage: python benchmarks/tanh_precision_probe.py [--system icdl2022] [--scenario icdl2022-reach] [--seed 10]
       [--epochs 1300]

Runs one experiment with the float64 acting path and, at every evaluation of U_g over a candidate set,
recomputes it with the hidden tanh in float32; prints, per bucket of the best U_g, how many candidate
sets were ranked and in how many the float32 ranking would pick another candidate.
"""

from __future__ import annotations

import argparse
import collections

import numpy as np

from hgrail.agent import experts
from hgrail.config import ExperimentConfig, system_config
from hgrail.experiment.driver import run_experiment


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--system", default="icdl2022")
    parser.add_argument("--scenario", default="icdl2022-reach")
    parser.add_argument("--seed", type=int, default=10)
    parser.add_argument("--epochs", type=int, default=1300)
    args = parser.parse_args()
    ranked, differ = collections.Counter(), collections.Counter()
    forward = experts.UtilityModel.__call__

    def probed(model: experts.UtilityModel, x: np.ndarray) -> np.ndarray:
        u = forward(model, x)
        if model.trained and len(x) > 1:
            h = x @ model.w1 * model.config.input_gain + model.b1
            u32 = experts._sigmoid_of_sum(experts._tanh32_in_place(h) @ model.w2, model.b2)  # the SGD step's
            bucket = min(int(u.max() * 10), 9)
            ranked[bucket] += 1
            differ[bucket] += int(u32.argmax() != u.argmax())
        return u

    experts.UtilityModel.__call__ = probed  # this process only
    run_experiment(ExperimentConfig(scenario=args.scenario, system=args.system, seed=args.seed,
                                    epochs=args.epochs, agent=system_config(args.system)))
    print(f"{args.system} on {args.scenario}, seed {args.seed}, {args.epochs} epochs")
    for b in sorted(ranked):
        print(f"best U_g in [{b / 10:.1f}, {(b + 1) / 10:.1f}): {ranked[b]:7d} candidate sets, float32 picks "
              f"another in {differ[b]:5d} ({100 * differ[b] / ranked[b]:.2f} %)")
    print(f"all: {sum(ranked.values())} candidate sets, {sum(differ.values())} ranked otherwise")


if __name__ == "__main__":
    main()
