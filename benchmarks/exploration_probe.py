"""Where novelty exploration takes the end effector: train a run to an epoch, then run exploration trials
(learning on, as in a discovery epoch) from a full reset and measure the path.

Prints the share of steps at a bound of the workspace (floor, ceiling, the four walls), the median move,
the share of trials that changed a goal flag, and per object the share of trials that came within reach of
its event (a button's press radius and height, the cylinder's grasp, a box's release; with ``--held``
the cylinder starts in the gripper, with ``--lit`` buttons start lit). It reads the env's geometry (ground
truth), so it is a diagnostic, not part of the agent. This is how the novelty search was seen pushing
against the walls (docs/results/dev/README.md, "The fourteenth"):

    python benchmarks/exploration_probe.py --seed 10 --epoch 46 --lit orange_button
    python benchmarks/exploration_probe.py --seed 10 --epoch 46 --set agent.experts.novelty_in_seen_range=true
"""

from __future__ import annotations

import numpy as np
from expert_probe import probe_parser, probe_run  # this folder's helpers (run as a script)


def start_scene(run, lit: list[str], held: str | None) -> None:
    """Full reset, then the buttons of ``lit`` lit and ``held`` in the gripper; the agent perceives it."""
    env = run.env.unwrapped
    run.env.reset()
    snap = env.scene.get_state()
    snap["lit"], snap["held"] = sorted(lit), held
    env.scene.set_state(snap)
    env._sync()
    run.agent._observe(env._observation(), reset=True)


def traced_trial(run) -> tuple[np.ndarray, bool]:
    """One exploration trial: the end effector after each step, and whether a goal flag changed."""
    env, path, step = run.env.unwrapped, [], run.env.step

    def traced(action):
        out = step(action)
        path.append(env.ee)
        return out

    run.env.step = traced
    try:
        trial = run.agent.run_trial(run.env, None, None)
    finally:
        run.env.step = step
    return np.array(path), trial.end != trial.start


def reach(env) -> dict[str, tuple[float, float]]:
    """(radius, height) within which each object's event fires, from the env's own rule."""
    (press_r2, press_h), (grasp_r2, grasp_h), (release_r2, release_h) = env._press, env._grasp, env._release
    rule = {"button": (press_r2, press_h), "cylinder": (grasp_r2, grasp_h), "box": (release_r2, release_h)}
    return {o.name: (float(np.sqrt(rule[o.kind][0])), rule[o.kind][1]) for o in env.scenario.objects
            if o.kind in rule and o.name not in env.scene.absent}


def main() -> None:
    parser = probe_parser(__doc__.splitlines()[0], None)
    parser.add_argument("--trials", type=int, default=60)
    parser.add_argument("--lit", default="", help="comma-separated buttons lit at the start of each trial")
    parser.add_argument("--held", help="cylinder in the gripper at the start of each trial")
    args = parser.parse_args()
    run = probe_run(args)
    while run.epoch < args.epoch:
        run.step()
    env = run.env.unwrapped
    lit = [b for b in args.lit.split(",") if b]
    home = {o.name: o.position for o in env.scenario.objects}
    reaches = reach(env)
    near = {name: 0 for name in reaches}
    paths, changed = [], 0
    for _ in range(args.trials):
        start_scene(run, lit, args.held)
        path, flag = traced_trial(run)
        paths.append(path)
        changed += flag
        for name, (radius, height) in reaches.items():
            d = np.hypot(path[:, 0] - home[name][0], path[:, 1] - home[name][1])
            near[name] += bool(((d <= radius) & (path[:, 2] <= height)).any())
    p = np.concatenate(paths)
    low, high = env.contract.low, env.contract.high
    at_low, at_high = np.isclose(p, low, atol=1e-9), np.isclose(p, high, atol=1e-9)
    moves = np.concatenate([np.linalg.norm(np.diff(q, axis=0), axis=1) for q in paths])
    print(f"{args.scenario} seed {args.seed}, epoch {args.epoch}, {args.trials} exploration trials, {len(p)} steps"
          f" ({', '.join(args.set) or 'the defaults'})")
    print(f"  steps at a bound   {(at_low | at_high).any(axis=1).mean():.0%}   floor {at_low[:, 2].mean():.0%}, "
          f"ceiling {at_high[:, 2].mean():.0%}, walls x {(at_low | at_high)[:, 0].mean():.0%}, "
          f"y {(at_low | at_high)[:, 1].mean():.0%}")
    print(f"  median move        {100 * np.median(moves):.1f} cm   (moves under 1 cm: {(moves < 0.01).mean():.0%})")
    print(f"  trials that changed a goal flag: {changed}/{args.trials}")
    for name, n in near.items():
        print(f"  within reach of {name:<16} {n}/{args.trials} trials")


if __name__ == "__main__":
    main()
