"""What a top goal's training epochs spend their trials on: the sub-goal each trial pursued and what came true.

Trains one run up to ``--epoch`` and counts the training trials of the epochs from ``--since`` on whose top
goal is ``--goal``, by sub-goal: how many, how many reached their sub-goal, how many started with the goal
of ``--holding`` true (say the grasp before a place goal) and how many of those pursued the top goal
itself. Goal names come from the run's goal map (ground truth), so this is a diagnostic, not part of the
agent. This is how dev-622's place goal was seen to lose its epochs to the buttons (docs/results/dev/README.md,
the twenty-fourth):

    python benchmarks/subgoal_probe.py --scenario docs/results/dev/dev-622.toml --seed 10 --since 400 \\
        --epoch 600 --goal G10 --holding G9
"""

from __future__ import annotations

from collections import Counter

from expert_probe import probe_parser, probe_run  # this folder's helpers (run as a script)

from hgrail.agent.agent import HGrailAgent
from hgrail.agent.goal_matching import holds


def training_trials(run, since: int, until: int) -> list[tuple[int, int | None, int, int]]:
    """Train ``run`` up to epoch ``until``; every training trial with a top goal from epoch ``since`` on, as
    (top goal, sub-goal, start flags, end flags)."""
    trials = []
    original = HGrailAgent.run_trial

    def run_trial(agent, env, subgoal, top, visited=None):
        record = original(agent, env, subgoal, top, visited)
        if agent.learning and top is not None and run.epoch >= since:
            trials.append((top, subgoal, record.start, record.end))
        return record

    HGrailAgent.run_trial = run_trial
    try:
        while run.epoch < until:
            run.step()
    finally:
        HGrailAgent.run_trial = original
    return trials


def main() -> None:
    parser = probe_parser(__doc__.splitlines()[0], "ground-truth top goal, e.g. G10")
    parser.add_argument("--since", type=int, default=0, help="count the epochs from this one on")
    parser.add_argument("--holding", help="ground-truth goal whose truth at a trial's start splits the counts")
    args = parser.parse_args()
    if not 0 <= args.since < args.epoch:
        parser.error(f"--since {args.since} must be in [0, --epoch) = [0, {args.epoch})")
    run = probe_run(args)
    trials = training_trials(run, args.since, args.epoch)
    names = run.result.goal_map
    ids = {gt: a for a, gt in names.items()}
    for goal in (args.goal, args.holding):
        if goal is not None and goal not in ids:
            raise SystemExit(f"{goal} is not discovered by epoch {args.epoch}")
    top = ids[args.goal]
    held_goal = ids.get(args.holding)
    mine = [t for t in trials if t[0] == top]
    count, reached, held = Counter(), Counter(), Counter()
    for _, subgoal, start, end in mine:
        name = names.get(subgoal, "(exploration)")
        count[name] += 1
        reached[name] += subgoal is not None and holds(end, subgoal)
        held[name] += held_goal is not None and holds(start, held_goal)
    print(f"{args.goal} as top goal, epochs {args.since}-{args.epoch - 1}, seed {args.seed}: {len(mine)} training "
          f"trials, {sum(holds(end, top) for *_, end in mine)} reached it")
    column = f" {'from ' + args.holding:>12}" if args.holding else ""
    print(f"  {'sub-goal':14} {'trials':>7} {'reached':>8}" + column)
    for name, n in count.most_common():
        print(f"  {name:14} {n:7d} {reached[name]:8d}" + (f" {held[name]:12d}" if args.holding else ""))
    if args.holding:
        print(f"  from a start holding {args.holding}: {sum(held.values())} trials, {held[args.goal]} of them "
              f"pursued {args.goal}")


if __name__ == "__main__":
    main()
