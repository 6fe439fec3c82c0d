"""Why a goal's frozen tests fail: train to an epoch, run test epochs of one goal, and count how each trial
of the failed ones ended, by sub-goal and start state.

A trial ends ``ok`` (its sub-goal came true), ``anti-trace`` (stopped early with no flag changed),
``timeout``, ``other: G6`` (another goal came true instead) or ``lost: G4`` (a flag went off). Goal
names come from the run's goal map (ground truth), so this is a diagnostic, not part of the agent. This
is how the wrong-box failure of G5 and G6 in the tabletop's phase 1 was seen (docs/results/dev/README.md):

    python benchmarks/why_tests_fail.py --seed 13 --epoch 1100 --goal G5 --tests 30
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


def main() -> None:
    parser = probe_parser(__doc__.splitlines()[0], "ground-truth goal to test, e.g. G5")
    parser.add_argument("--tests", type=int, default=30, help="frozen test epochs")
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
            for t in record.trials:
                counts[(goals.get(t.subgoal, "explore"), name(t.start),
                        outcome(t, name, run.agent.config.max_trial_steps))] += 1
    print(f"{args.goal} at epoch {args.epoch}, seed {args.seed}: {args.tests - failed}/{args.tests} test epochs "
          f"reached it; the trials of the {failed} failed ones:")
    for (subgoal, start, end), n in counts.most_common():
        print(f"  {n:4d}  {subgoal:>8} from {start:<16} {end}")


if __name__ == "__main__":
    main()
