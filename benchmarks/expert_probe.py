"""Look inside one expert: train to an epoch, then print its frozen test epochs step by step, and where
its labelled perceptions lie around its goal's object.

Each step shows the end effector (metres), the action, U_g before and after, and the world model's
largest prediction error; then the expert's buffer binned by distance to the object (in the table plane
and in height), with the mean label, the number of zeros (anti-trace negatives) and the mean U_g of each
bin. It reads the env's state and the goal map (ground truth) to show them, so it is a diagnostic, not
part of the agent. This is how the hovering and the dips of U_g in docs/results/dev/README.md were seen.

    python benchmarks/expert_probe.py --seed 10 --epoch 100 --goal G2 --object green
    python benchmarks/expert_probe.py --seed 14 --epoch 150 --goal G3 --object blue --map
    python benchmarks/expert_probe.py --scenario docs/results/dev/dev-101.toml --seed 10 --epoch 300 \\
        --goal G1 --object button_1 --set agent.experts.lookahead=true

With ``--peaks``, U_g over the object against its maximum nearby, for each kind of the perceptions it
labelled 1 (which buttons were lit, what was present): how U_g of the unlit button_6 came to peak on a
ring outside its press radius (docs/results/dev/README.md, the twenty-ninth):

    python benchmarks/expert_probe.py --scenario docs/results/dev/dev-100.toml --seed 17 --epoch 950 \\
        --goal G6 --object button_6 --peaks --tests 0
"""

from __future__ import annotations

import argparse

import numpy as np

from hgrail.agent.agent import HGrailAgent
from hgrail.config import ExperimentConfig, apply_overrides, system_config
from hgrail.experiment.driver import Run

DISTANCES = (0.0, 0.02, 0.04, 0.06, 0.08, 0.12, 0.2, 1.0)
HEIGHTS = (0.0, 0.025, 0.05, 0.08, 0.4)


def print_steps(run: Run, names: dict[int, str], map_of: tuple[int, str] | None = None) -> None:
    """Wrap the agent's trials so that every step of the next epochs is printed; with ``map_of`` (goal,
    object), also U_g around the object at the start of the first trial of that goal's expert."""
    env, original = run.env.unwrapped, HGrailAgent.run_trial
    pending = [map_of] if map_of else []

    def run_trial(agent, env_, subgoal, top, visited=None):
        utility = agent.utilities[subgoal] if subgoal is not None else None
        print(f" trial: sub-goal {names.get(subgoal, 'explore')}, flags {agent.flags:b}, "
              f"trusted {utility is not None and utility.trusted}")
        if pending and subgoal == pending[0][0]:
            print_map(run, *pending.pop())
        step = env_.step

        def traced(action):
            x, a = agent.x.copy(), np.asarray(action, dtype=np.float64)
            predicted = agent.world_model.predict(x, a[None])[0]
            out = step(action)
            reached = np.asarray(out[0]["perception"], dtype=np.float64)
            u = (utility(x[None])[0], utility(reached[None])[0]) if utility else (0.0, 0.0)
            print(f"   ee {np.round(env.ee, 3)} a {np.round(a, 2)} U {u[0]:.3f} -> {u[1]:.3f} "
                  f"model error {np.abs(predicted - reached).max():.3f}")
            return out

        env_.step = traced
        try:
            return original(agent, env_, subgoal, top, visited)
        finally:
            del env_.step

    HGrailAgent.run_trial = run_trial


def object_index(env, name: str) -> int:
    """The row of the first object whose name contains ``name``."""
    return next(i for i, n in enumerate(env.contract.names) if name in n)


def print_buffer(run: Run, goal: int, name: str) -> None:
    """The expert's labelled perceptions binned by distance to the object ``name`` (a substring)."""
    env, utility = run.env.unwrapped, run.agent.utilities[goal]
    names = env.contract.names
    j = object_index(env, name)
    size = min(utility._n, utility.config.buffer_size)
    x, y = utility._x[:size], utility._y[:size]
    rel = x[:, 3 * j:3 * j + 3] / env.contract.inv_extent  # object minus end effector, metres
    distance, height, u = np.linalg.norm(rel[:, :2], axis=1), -rel[:, 2], utility(x)
    print(f"buffer of U_g: {size} perceptions, {int((y == 0).sum())} labelled 0; around {names[j]}:")
    for d0, d1 in zip(DISTANCES, DISTANCES[1:]):
        for h0, h1 in zip(HEIGHTS, HEIGHTS[1:]):
            k = (distance >= d0) & (distance < d1) & (height >= h0) & (height < h1)
            if k.any():
                print(f"  {d0:.2f}-{d1:.2f} m away, {h0:.3f}-{h1:.3f} m above: {k.sum():4d}, "
                      f"mean label {y[k].mean():.2f}, zeros {int((y[k] == 0).sum()):3d}, mean U {u[k].mean():.2f}")


def table_grid(centre: np.ndarray, half: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    """The offsets of a 1 cm grid within ``half`` of ``centre`` (x, y) and its points at ``height``,
    row by row (y offset, then x offset): an odd count, so the middle point is ``centre`` itself."""
    offsets = np.arange(-half, half + 1e-9, 0.01)
    return offsets, np.array([[centre[0] + dx, centre[1] + dy, height] for dy in offsets for dx in offsets])


def print_map(run: Run, goal: int, name: str, height: float = 0.005, half: float = 0.1) -> None:
    """U_g over a 1 cm grid of the table plane at ``height``, within ``half`` of the object ``name`` (a
    substring), the rest of the scene as it is now; and where U_g peaks."""
    env, utility = run.env.unwrapped, run.agent.utilities[goal]
    j = object_index(env, name)
    centre = env._obj_pos[j, :2]
    offsets, grid = table_grid(centre, half, height)
    rows = grid.reshape(len(offsets), len(offsets), 3)
    print(f"U_g x 100 at z = {height} m around {env.contract.names[j]} at {np.round(centre, 3)} "
          f"(columns: x offset, rows: y offset, cm)")
    print("      " + "".join(f"{100 * dx:4.0f}" for dx in offsets))
    best = (-1.0, 0.0, 0.0)
    for dy, ees in zip(offsets[::-1], rows[::-1]):
        u = utility(env.contract.perceptions(env._obj_pos, ees, env._scale, env._tail))
        best = max(best, (float(u.max()), float(offsets[u.argmax()]), float(dy)))
        print(f"{100 * dy:5.0f} " + "".join(f"{100 * v:4.0f}" for v in u))
    print(f"peak U_g {best[0]:.2f} at {100 * np.hypot(best[1], best[2]):.1f} cm from the object's centre")


def print_peaks(run: Run, goal: int, name: str, half: float = 0.1) -> None:
    """U_g over the object ``name`` against its maximum on a 1 cm grid within ``half`` of it (at 5 mm
    height), with the rest of the perception (presence, lit and gripper bits) as in each of the most
    frequent kinds of the expert's perceptions labelled above 0.95 (rounded to 0 / 1: the predicted-success
    perceptions hold the world model's near-binary predictions of them)."""
    env, utility = run.env.unwrapped, run.agent.utilities[goal]
    j, n = object_index(env, name), len(env.contract.names)
    size = min(utility._n, utility.config.buffer_size)
    tails, counts = np.unique(utility._x[:size][utility._y[:size] > 0.95, 3 * n:].round(), axis=0,
                              return_counts=True)
    centre = env._obj_pos[j, :2]
    _, grid = table_grid(centre, half, 0.005)
    over = len(grid) // 2  # the grid point at the centre
    print(f"U_g over {env.contract.names[j]} and its maximum within {100 * half:.0f} cm, by the rest of the "
          f"perception (presence, lit and gripper bits) of its perceptions labelled > 0.95:")
    for k in np.argsort(-counts, kind="stable")[:8]:
        u = utility(env.contract.perceptions(env._obj_pos, grid, env._scale, tails[k]))
        best = int(u.argmax())
        print(f"  {''.join(str(int(b)) for b in tails[k])} ({counts[k]:3d}): over it {u[over]:.3f}, "
              f"maximum {u[best]:.3f} at {100 * np.linalg.norm(grid[best, :2] - centre):.1f} cm")


def probe_parser(description: str, goal_help: str | None) -> argparse.ArgumentParser:
    """The options every probe takes: which run, trained up to which epoch, and which goal (none with
    ``goal_help=None``)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--scenario", default="rldm2025-tabletop")
    parser.add_argument("--system", default="hgrail")
    parser.add_argument("--seed", type=int, default=10)
    parser.add_argument("--epoch", type=int, required=True, help="train up to this epoch first")
    if goal_help is not None:
        parser.add_argument("--goal", required=True, help=goal_help)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    return parser


def probe_run(args: argparse.Namespace) -> Run:
    """The untrained run of ``args``: scenario, system, seed and ``--set`` overrides."""
    config = ExperimentConfig(scenario=args.scenario, system=args.system, seed=args.seed,
                              agent=system_config(args.system))
    return Run(apply_overrides(config, dict(kv.split("=", 1) for kv in args.set)))


def trained_run(args: argparse.Namespace) -> tuple[Run, int]:
    """The run of ``args`` trained up to ``--epoch``, and the agent goal mapped to ``--goal``."""
    run = probe_run(args)
    while run.epoch < args.epoch:
        run.step()
    goal = {gt: a for a, gt in run.result.goal_map.items()}.get(args.goal)
    if goal is None:
        raise SystemExit(f"{args.goal} is not discovered by epoch {args.epoch}")
    return run, goal


def main() -> None:
    parser = probe_parser(__doc__.splitlines()[0], "ground-truth goal to test, e.g. G2")
    parser.add_argument("--object", help="object (name or part of it) to bin the expert's buffer around")
    parser.add_argument("--tests", type=int, default=2, help="frozen test epochs to print")
    parser.add_argument("--map", action="store_true",
                        help="with --object: U_g around the object when the goal's expert first starts a trial")
    parser.add_argument("--peaks", action="store_true",
                        help="with --object: U_g over the object and its maximum nearby, by kind of labelled-1 input")
    args = parser.parse_args()
    if (args.map or args.peaks) and not args.object:
        parser.error("--map and --peaks need --object (the object to map U_g around), e.g. --object blue")
    run, goal = trained_run(args)
    names = run.result.goal_map
    if args.object:
        print_buffer(run, goal, args.object)
    if args.peaks:
        print_peaks(run, goal, args.object)
    print_steps(run, names, (goal, args.object) if args.map else None)
    with run.agent.frozen(run.eval_rngs, run.eval_candidates):
        for _ in range(args.tests):
            print("reached" if run.agent.run_epoch(run.env, args.epoch, top=goal).success else "failed")


if __name__ == "__main__":
    main()
