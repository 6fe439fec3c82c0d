"""Where one expert's training trials end: for each trial of a goal in an epoch range, its start, outcome
and the end effector's place relative to the goal's object when it ended; then a summary by distance.

Each line: epoch, the buttons lit at the start (scenario order), reached / anti-trace / timeout, steps,
and at the last state before the trial ended (the pre-success state for a success) the distance in the
table plane, the height and the offset (x, y) of the end effector from the object, with U_g there. It
reads the env's geometry and the goal map (ground truth) to show them, so it is a diagnostic, not part of
the agent. This is how the stalls after the change in docs/results/dev/README.md were counted, with the
defaults of then (an anti-trace ended the trial; with ``explore_after_anti_trace`` the trial explores on
and a stall that finds nothing ends as a timeout):

    python benchmarks/stall_probe.py --seed 14 --epoch 750 --until 1000 --goal G4 --object red_cylinder \
        --set agent.experts.explore_after_anti_trace=false
"""

from __future__ import annotations

import collections

import numpy as np
from expert_probe import probe_parser, probe_run  # this folder's helpers (run as a script)

from hgrail.agent.agent import HGrailAgent
from hgrail.experiment.driver import Run

RINGS = (0.05, 0.12, np.inf)  # metres in the table plane: at the object, near it, elsewhere


def watch_trials(run: Run, goal: str, name: str, since: int) -> list[tuple]:
    """Wrap the agent's trials so that each learning trial of ``goal`` from epoch ``since`` is recorded."""
    env, original, rows = run.env.unwrapped, HGrailAgent.run_trial, []
    contract = env.contract
    j, n, b = contract.names.index(name), len(contract.names), len(contract.buttons)

    def run_trial(agent, env_, subgoal, top, visited=None):
        if not (run.result.goal_map.get(subgoal) == goal and agent.learning and run.epoch >= since):
            return original(agent, env_, subgoal, top, visited)
        lit = "".join(str(int(v)) for v in agent.x[4 * n:4 * n + b])
        seen, step = [agent.x], env_.step

        def traced(action):
            out = step(action)
            seen.append(np.asarray(out[0]["perception"], dtype=np.float64))
            return out

        env_.step = traced
        try:
            record = original(agent, env_, subgoal, top, visited)
        finally:
            del env_.step
        x = seen[-2] if record.attempt else seen[-1]
        offset = -x[3 * j:3 * j + 3] / contract.inv_extent  # end effector minus object, metres
        how = "reached" if record.attempt else "timeout" if record.steps == agent.config.max_trial_steps else "anti"
        u = float(agent.utilities[subgoal](x[None])[0])
        rows.append((run.epoch, lit, how, record.steps, float(np.hypot(*offset[:2])), offset, u))
        print(f"{run.epoch:5d} lit {lit} {how:7s} {record.steps:2d} steps, ended {rows[-1][4]:.3f} m away, "
              f"{offset[2]:.3f} m high, offset {offset[0]:+.3f} {offset[1]:+.3f}, U {u:.2f}", flush=True)
        return record

    HGrailAgent.run_trial = run_trial
    return rows


def summarise(rows: list[tuple]) -> None:
    """Outcomes per start (lights) and, for the failures, where they ended."""
    for lit in sorted({r[1] for r in rows}):
        mine = [r for r in rows if r[1] == lit]
        counts = collections.Counter(r[2] for r in mine)
        print(f"start lit {lit}: {len(mine)} trials, " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
        failed = [r for r in mine if r[2] != "reached"]
        inner = 0.0
        for outer in RINGS:
            k = [r for r in failed if inner <= r[4] < outer]
            if k:
                print(f"  failures ending {inner:.2f}-{outer:.2f} m away: {len(k)}, "
                      f"median height {np.median([r[5][2] for r in k]):.3f} m, mean U {np.mean([r[6] for r in k]):.2f}")
            inner = outer


def main() -> None:
    parser = probe_parser(__doc__.splitlines()[0], "ground-truth goal whose trials to follow, e.g. G4")
    parser.add_argument("--until", type=int, required=True, help="follow the trials up to this epoch")
    parser.add_argument("--object", required=True, help="object to measure the end effector against")
    args = parser.parse_args()
    run = probe_run(args)
    names = run.env.unwrapped.contract.names
    if args.object not in names:
        raise SystemExit(f"stall_probe.py: no object {args.object!r}; use one of {', '.join(names)}")
    rows = watch_trials(run, args.goal, args.object, args.epoch)
    while not run.done and run.epoch < args.until:
        run.step()
    summarise(rows)


if __name__ == "__main__":
    main()
