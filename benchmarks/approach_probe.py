"""Where a goal's training trials take the end effector: its path relative to an object, trial by trial.

Trains one run up to ``--epoch`` and prints every training trial that pursues ``--goal`` (optionally only
those starting with the goal of ``--holding`` true, say the grasp before a place goal): its epoch, the
expert's traces and whether it was trusted, the outcome, and the end effector's path as (dx, dy, z) in
centimetres from ``--object``, every third step. Object positions and goal names come from the env and the
goal map (ground truth), so this is a diagnostic, not part of the agent. This is how dev-622's place
expert was seen to overshoot the box to the workspace's corner (docs/results/dev/README.md, the
twenty-fifth):

    python benchmarks/approach_probe.py --scenario docs/results/dev/dev-622.toml --seed 11 --epoch 450 \\
        --goal G10 --holding G9 --object box --set agent.experts.min_traces=1
"""

from __future__ import annotations

from expert_probe import probe_parser, probe_run  # this folder's helpers (run as a script)

from hgrail.agent.agent import HGrailAgent
from hgrail.agent.goal_matching import holds


def main() -> None:
    parser = probe_parser(__doc__.splitlines()[0], "ground-truth goal, e.g. G10")
    parser.add_argument("--holding", help="only trials starting with this ground-truth goal true, e.g. G9")
    parser.add_argument("--object", required=True, help="the object the path is measured from, e.g. box")
    parser.add_argument("--every", type=int, default=3, help="print every this many steps of a path")
    args = parser.parse_args()
    run = probe_run(args)
    env = run.env.unwrapped
    if args.object not in getattr(env, "_home", {}):
        raise SystemExit(f"--object {args.object}: not an object of this tabletop scenario")
    ox, oy = env._home[args.object]
    original, path = HGrailAgent.run_trial, []

    def step(action):  # the env's step, recording where the end effector went
        out = env_step(action)
        path.append(env.ee)
        return out

    def run_trial(agent, env_, subgoal, top, visited=None):
        ids = {gt: a for a, gt in run.result.goal_map.items()}
        goal, held = ids.get(args.goal), ids.get(args.holding)
        shown = agent.learning and goal is not None and subgoal == goal and (
            args.holding is None or (held is not None and holds(agent.flags, held)))
        utility = agent.utilities[goal] if shown else None
        traces, trusted = (utility.n_traces, utility.trusted) if utility is not None else (0, False)  # before the trial
        path.clear()
        record = original(agent, env_, subgoal, top, visited)
        if shown:
            steps = " ".join(f"({100 * (x - ox):.0f},{100 * (y - oy):.0f},{100 * z:.0f})"
                             for x, y, z in path[::args.every])
            print(f"epoch {run.epoch}: {traces} traces, trusted {trusted}, outcome {record.attempt}, "
                  f"{len(path)} steps; (dx, dy, z) cm: {steps}")
        return record

    env_step, env.step = env.step, step
    HGrailAgent.run_trial = run_trial
    try:
        while run.epoch < args.epoch:
            run.step()
    finally:
        HGrailAgent.run_trial, env.step = original, env_step


if __name__ == "__main__":
    main()
