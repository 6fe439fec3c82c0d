"""Why a goal's frozen tests fail: train to an epoch, run test epochs of one goal, and count how each trial
of the failed ones ended, by sub-goal and start state.

A trial ends ``ok`` (its sub-goal came true), ``anti-trace`` (stopped early with no flag changed),
``timeout``, ``other: G6`` (another goal came true instead) or ``lost: G4`` (a flag went off). Goal
names come from the run's goal map (ground truth), so this is a diagnostic, not part of the agent. This
is how the wrong-box failure of G5 and G6 in the tabletop's phase 1 was seen (docs/results/dev/README.md):

    python benchmarks/why_tests_fail.py --seed 13 --epoch 1100 --goal G5 --tests 30

With ``--sequences`` it also prints each failed test epoch's trials in order, and the Sub-Goal Selector's
Q-values for the goal in the flag state the epoch ended in; this is how the stale value behind G6's
plateau on the authors' scenario was seen (docs/results/dev/README.md, "The twenty-second"):

    python benchmarks/why_tests_fail.py --scenario icdl2022-reach --seed 0 --epoch 1350 --goal G6 --sequences
"""

from __future__ import annotations

from collections import Counter

from expert_probe import probe_parser, trained_run  # this folder's helpers (run as a script)

from hgrail.agent.agent import TrialRecord


def outcome(trial: TrialRecord, name, max_steps: int) -> str:
    """How one trial ended, in goal names (``name``: agent goal -> its name)."""
    gained, lost = trial.end & ~trial.start, trial.start & ~trial.end
    if trial.subgoal is not None and gained >> trial.subgoal & 1:
        return "ok"
    if gained:
        return "other: " + name(gained)
    if lost:
        return "lost: " + name(lost)
    return "timeout" if trial.steps >= max_steps else "anti-trace"


def print_sequence(run, goal: int, trials: list[TrialRecord], name) -> None:
    """One failed test epoch: its trials in order, then Q of ``goal`` over the goals in the last flag state."""
    agent, goals = run.agent, run.result.goal_map
    steps = " | ".join(f"{goals.get(t.subgoal, 'explore')} from {name(t.start)}: "
                       f"{outcome(t, name, agent.config.max_trial_steps)}" for t in trials)
    row = agent.subgoal_selector.row(goal, trials[-1].end)
    values = ", ".join(f"{goals.get(g, f'#{g}')} {row[g]:.2f}" for g in range(len(row)) if row[g])
    print(f"  failed: {steps}\n    Q at {name(trials[-1].end)}: {values or 'all 0'}")


def main() -> None:
    parser = probe_parser(__doc__.splitlines()[0], "ground-truth goal to test, e.g. G5")
    parser.add_argument("--tests", type=int, default=30, help="frozen test epochs")
    parser.add_argument("--sequences", action="store_true",
                        help="print each failed epoch's trials and the goal's Q-values where it ended")
    args = parser.parse_args()
    run, goal = trained_run(args)
    goals = run.result.goal_map

    def name(flags: int) -> str:
        return "+".join(goals.get(g, f"#{g}") for g in range(len(run.agent.grm)) if flags >> g & 1) or "none"

    failed, counts = 0, Counter()
    with run.agent.frozen(run.eval_rngs, run.eval_candidates):
        for _ in range(args.tests):
            record = run.agent.run_epoch(run.env, args.epoch, top=goal)
            if args.goal in run.env.achieved:
                continue
            failed += 1
            if args.sequences:
                print_sequence(run, goal, record.trials, name)
            for t in record.trials:
                counts[(goals.get(t.subgoal, "explore"), name(t.start),
                        outcome(t, name, run.agent.config.max_trial_steps))] += 1
    print(f"{args.goal} at epoch {args.epoch}, seed {args.seed}: {args.tests - failed}/{args.tests} test epochs "
          f"reached it; the trials of the {failed} failed ones:")
    for (subgoal, start, end), n in counts.most_common():
        print(f"  {n:4d}  {subgoal:>8} from {start:<16} {end}")


if __name__ == "__main__":
    main()
