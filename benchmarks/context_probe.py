"""How much an expert's U_g depends on objects its goal does not need: train to an epoch, then score U_g
around the goal's object in perceptions edited by hand (an object put back, another taken away).

Each row is a scene: the one of the current phase, then with every object of ``--restore`` put back at
its home (present), and with every object of ``--remove`` taken away (absent, the sentinel 0), then
both. The columns are the mean U_g over ``--samples`` end-effector positions at each distance from the
object (random direction, height 2-20 cm), with the buttons of ``--lit`` lit. It reads the env's layout
and the objects' homes (ground truth) to build the perceptions, so it is a diagnostic, not part of the
agent. This is how the collapse of the grasp expert after the change in docs/results/dev/README.md was
measured:

    python benchmarks/context_probe.py --seed 14 --epoch 800 --goal G4 --object red_cylinder \\
        --restore orange_button --remove round_box --lit green_button,blue_button
"""

from __future__ import annotations

import numpy as np
from expert_probe import probe_parser, trained_run  # this folder's helpers (run as a script)

DISTANCES = (0.3, 0.15, 0.05)


def perception(env, ee: np.ndarray, lit: set[str], absent: set[str]) -> np.ndarray:
    """The tabletop perception (``[3n] [n] [b] [1]``) of the objects at home, nothing held."""
    names = env.contract.names
    rel = np.array([[*env._home[n], 0.0] for n in names]) - ee
    rel *= env.contract.inv_extent
    present = np.array([n not in absent for n in names], dtype=np.float64)
    rel *= present[:, None]
    lights = [b in lit for b in env.contract.buttons]
    return np.concatenate([rel.ravel(), present, lights, [0.0]])


def main() -> None:
    parser = probe_parser(__doc__.splitlines()[0], "ground-truth goal whose U_g is scored, e.g. G4")
    parser.add_argument("--object", required=True, help="the goal's object, scored around")
    parser.add_argument("--restore", default="", help="objects to put back (comma-separated)")
    parser.add_argument("--remove", default="", help="objects to take away (comma-separated)")
    parser.add_argument("--lit", default="", help="buttons lit in every scene (comma-separated)")
    parser.add_argument("--samples", type=int, default=200)
    args = parser.parse_args()
    run, goal = trained_run(args)
    env, utility = run.env.unwrapped, run.agent.utilities[goal]
    split = lambda text: {s for s in text.split(",") if s}  # noqa: E731
    restore, remove, lit = split(args.restore), split(args.remove), split(args.lit)
    absent_now = set(env.scene.absent)
    scenes = {"the current phase": absent_now, f"+ {args.restore or '-'} back": absent_now - restore,
              f"- {args.remove or '-'} away": absent_now | remove, "both": (absent_now - restore) | remove}
    rng = np.random.default_rng(0)
    centre = np.array([*env._home[args.object], 0.0])
    print(f"U of {args.goal} around {args.object} at epoch {args.epoch} (seed {args.seed}), lit: {args.lit or '-'}")
    print(f"{'scene':32s}" + "".join(f"{d * 100:>8.0f} cm" for d in DISTANCES))
    for label, absent in scenes.items():
        cells = []
        for d in DISTANCES:
            angle = rng.uniform(0, 2 * np.pi, args.samples)
            ees = centre + np.column_stack([d * np.cos(angle), d * np.sin(angle), rng.uniform(0.02, 0.2, args.samples)])
            cells.append(utility(np.array([perception(env, ee, lit, absent) for ee in ees])).mean())
        print(f"{label:32s}" + "".join(f"{c:11.2f}" for c in cells))


if __name__ == "__main__":
    main()
