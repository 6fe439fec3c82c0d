"""How the *training* trials of one goal ended, by start state, between two epochs; then the starts the
goal's record (SPEC §5.3) holds. ``why_tests_fail.py`` shows what frozen tests do; this shows what
training saw of the same starts, which is what the Sub-Goal Selector's values were learned from.

A trial ends ``in-control`` (reached by its expert), ``explored`` (reached while exploring; after an
anti-trace: ``explored-after-stall``), ``stall-fail`` (an anti-trace, not reached), ``other`` (another
flag changed) or ``timeout``. Goal names come from the run's goal map (ground truth): a diagnostic, not
part of the agent. This is how the stale G6 start of dev-624 seed 15 was seen (docs/results/dev/README.md,
the twenty-eighth):

    python benchmarks/trial_census.py --scenario docs/results/dev/dev-624.toml --seed 15 --epoch 500 \\
        --until 1000 --goal G6 --set agent.subgoal_selector.relative_values=true
"""

from __future__ import annotations

from collections import Counter, defaultdict

from expert_probe import probe_parser, trained_run  # this folder's helpers (run as a script)

import hgrail.agent.agent as agent_module

_stalled = [False]  # whether the trial running now met an anti-trace


class _WatchedAntiTrace(agent_module.AntiTrace):
    def update(self, in_control, u_now) -> bool:
        stopped = super().update(in_control, u_now)
        _stalled[0] |= stopped
        return stopped


def ending(attempt: float, changed: bool, stalled: bool) -> str:
    """How one training trial ended."""
    if attempt == 1.0:
        return "in-control"
    if attempt > 0:
        return "explored-after-stall" if stalled else "explored"
    return "stall-fail" if stalled else ("other" if changed else "timeout")


def main() -> None:
    parser = probe_parser(__doc__.splitlines()[0], "ground-truth goal, e.g. G6")
    parser.add_argument("--until", type=int, required=True, help="count the training trials up to this epoch")
    args = parser.parse_args()
    agent_module.AntiTrace = _WatchedAntiTrace  # the agent module builds one per trial
    run, goal = trained_run(args)
    goals = run.result.goal_map

    def name(flags: int) -> str:
        return "+".join(goals.get(g, f"#{g}") for g in range(len(run.agent.grm)) if flags >> g & 1) or "none"

    rows: dict[str, Counter] = defaultdict(Counter)
    run_trial = agent_module.HGrailAgent.run_trial

    def counted_trial(agent, env, subgoal, top, visited=None):
        _stalled[0] = False
        trial = run_trial(agent, env, subgoal, top, visited)
        if agent.learning and subgoal == goal:
            rows[name(trial.start)][ending(trial.attempt, trial.end != trial.start, _stalled[0])] += 1
        return trial

    agent_module.HGrailAgent.run_trial = counted_trial
    while run.epoch < args.until:
        run.step()
    print(f"{args.goal}'s training trials, epochs {args.epoch}-{args.until}, seed {args.seed}:")
    for start, ends in sorted(rows.items(), key=lambda kv: -sum(kv[1].values())):
        print(f"  {args.goal} from {start:<28} n={sum(ends.values()):4d}  "
              + ", ".join(f"{k} {n}" for k, n in ends.most_common()))
    print("starts in its record:", ", ".join(sorted(name(s) for s in run.agent.competence.reached_from[goal])))


if __name__ == "__main__":
    main()
