"""How far an expert reaches: train to an epoch, run frozen test epochs of one goal, and bin the trials of
that goal's own expert by how far the end effector started from the goal's object (in full-speed moves).

For each bin: the trials that reached the goal and the mean of the best U_g over the first step's
candidates (below ``certainty_threshold`` the expert is not in control and a frozen test walks at random).
U_g is trained on labels 1 - k / ``trace_length`` (k moves before a success), so beyond about
``trace_length`` moves it has seen no positive label. It reads the env's state and the scenario (ground
truth) to measure the distances, so it is a diagnostic, not part of the agent. This is how the slow recovery
of icdl2022's G6 was traced to that horizon (docs/results/dev/README.md, "The eighteenth"; the preset's labels
were 15 moves long then):

    python benchmarks/horizon_probe.py --scenario icdl2022-reach --system icdl2022 --seed 13 --epoch 1500 \\
        --goal G6 --set agent.experts.trace_length=15
"""

from __future__ import annotations

import math

import numpy as np
from expert_probe import probe_parser, trained_run  # this folder's helpers (run as a script)

from hgrail.agent.agent import HGrailAgent
from hgrail.agent.exploration import candidate_actions

BINS = (0, 10, 15, 20, 25, 35, 60, 1000)


def main() -> None:
    parser = probe_parser(__doc__.splitlines()[0], "ground-truth goal to test, e.g. G6")
    parser.add_argument("--tests", type=int, default=30, help="frozen test epochs")
    args = parser.parse_args()
    run, goal = trained_run(args)
    env, agent = run.env.unwrapped, run.agent
    scenario = env.scenario
    target = next(g.event[-1] for g in scenario.goals if g.name == args.goal)  # the object acted on last
    centre = next(o.position[:2] for o in scenario.objects if o.name == target)
    move = getattr(env, "move", None) or env.max_move  # Reach2D: a fixed move; tabletop: the largest one
    original, rows = HGrailAgent.run_trial, []

    def run_trial(self, env_, subgoal, top, visited=None):
        if subgoal != goal:
            return original(self, env_, subgoal, top, visited)
        moves = math.dist(env.ee[:2], centre) / move
        pool = self.candidates  # a draw of its own: the agent's pool and generators stay untouched
        probe = candidate_actions(pool.n, pool.low, pool.high, np.random.default_rng(0))
        u_best = float(self.utilities[goal](self.world_model.predict(self.x, probe)).max())
        record = original(self, env_, subgoal, top, visited)
        rows.append((moves, u_best, bool(record.end >> goal & 1)))
        return record

    HGrailAgent.run_trial = run_trial
    with agent.frozen(run.eval_rngs, run.eval_candidates):
        for _ in range(args.tests):
            agent.run_epoch(run.env, args.epoch, top=goal)
    HGrailAgent.run_trial = original
    config = agent.config.experts
    print(f"{args.goal} at epoch {args.epoch}, seed {args.seed}: {len(rows)} trials of its expert in {args.tests} "
          f"test epochs (trace_length {config.trace_length}, certainty_threshold {config.certainty_threshold})")
    print("  start (moves from the object)  reached   mean best U_g at the start")
    for lo, hi in zip(BINS, BINS[1:]):
        sel = [r for r in rows if lo <= r[0] < hi]
        if sel:
            print(f"  {lo:>4}-{hi:<4}                    {sum(r[2] for r in sel):3d}/{len(sel):<3d}   "
                  f"{np.mean([r[1] for r in sel]):.2f}")


if __name__ == "__main__":
    main()
