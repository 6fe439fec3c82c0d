"""What the agent learns, measured: scenarios x seeds for one system and a set of overrides.

Prints, per scenario, the share of goal x phase pairs whose test score reaches 0.8 before the phase ends,
the mean competence at the last evaluation of each phase, the forgetting count (a goal that scored
>= 0.9 and then < 0.5 at two consecutive evaluations of the same phase), and per goal the seeds reaching
0.8 in each phase. Nothing is written to disk; runs go to a ``spawn`` pool of ``--jobs`` processes.

    python benchmarks/learning.py --scenarios rldm2025-tabletop --seeds 10-13
    python benchmarks/learning.py --scenarios my.toml --seeds 10-12 --set agent.experts.min_traces=2
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import time

import numpy as np

from hgrail.config import ExperimentConfig, apply_overrides, system_config
from hgrail.experiment.driver import run_experiment, scaled_phase_starts
from hgrail.report.metrics import forgetting
from hgrail.scenarios import load_scenario

THRESHOLD = 0.8


def parse_seeds(text: str) -> list[int]:
    """``10-13`` or ``10,12,15``."""
    try:
        if "-" in text:
            a, b = text.split("-")
            return list(range(int(a), int(b) + 1))
        return [int(s) for s in text.split(",")]
    except ValueError:
        raise ValueError(f"--seeds {text!r}: use a range (10-13) or a list (10,12,15)") from None


def one_run(job: tuple[str, str, int, int, tuple[tuple[str, str], ...]]) -> dict:
    scenario, system, seed, epochs, overrides = job
    agent = apply_overrides(system_config(system), dict(overrides))
    config = ExperimentConfig(scenario=scenario, system=system, seed=seed, epochs=epochs, agent=agent)
    t0 = time.process_time()
    result = run_experiment(config)
    return {"scenario": scenario, "seed": seed, "evaluation": result.evaluation, "events": result.events,
            "cpu": time.process_time() - t0}


def phase_stats(run: dict, starts: list[int], n_phases: int) -> tuple[dict, list[float], list[float]]:
    """Per goal x phase whether 0.8 was reached; the mean at each phase's last evaluation; epochs from
    each phase's start until the mean is at 0.8 (NaN if never): in phase 0 the first time (SPEC §8's
    claim 1), after a change the recovery."""
    reached: dict[tuple[str, int], bool] = {}
    ends, to_high = [], []
    for p in range(n_phases):
        rows = [r for r in run["evaluation"] if starts[p] <= r["epoch"] < starts[p + 1]]
        if not rows:
            continue
        means: dict[int, list[float]] = {}
        for r in rows:
            means.setdefault(r["epoch"], []).append(r["score"])
            reached[(r["goal"], p)] = reached.get((r["goal"], p), False) or r["score"] >= THRESHOLD
        ends.append(float(np.mean(means[max(means)])))
        hit = [e for e in sorted(means) if np.mean(means[e]) >= THRESHOLD]
        to_high.append(hit[0] - starts[p] if hit else np.nan)
    return reached, ends, to_high


def _epochs_line(epochs: list[float], what: str) -> str:
    """``k/n, median m epochs (what: e1, -, e3)`` for epochs that may be NaN (never)."""
    done = [e for e in epochs if np.isfinite(e)]
    return (f"{len(done)}/{len(epochs)}" + (f", median {np.median(done):.0f} epochs" if done else "")
            + f" ({what}: " + ", ".join("-" if np.isnan(e) else f"{e:.0f}" for e in epochs) + ")")


def discovery_line(sc, runs: list[dict]) -> str:
    disc: dict[str, list[str]] = {g.name: [] for g in sc.goals}
    for run in runs:
        seen: dict[str, int] = {}
        for e in run["events"]:
            if e["kind"] == "discovery" and e["ground_truth"]:
                seen.setdefault(e["ground_truth"], e["epoch"])
        for g in disc:
            disc[g].append(str(seen[g]) if g in seen else "-")
    return "  discovery epochs: " + "; ".join(f"{g} " + ",".join(v) for g, v in disc.items())


def summarise(scenario: str, epochs: int, runs: list[dict]) -> None:
    sc = load_scenario(scenario)
    epochs = epochs or sc.epochs
    starts = scaled_phase_starts(sc, epochs) + [epochs + 1]
    per_goal: dict[tuple[str, int], int] = {}
    ends: list[list[float]] = [[] for _ in sc.phases]
    first: list[float] = []
    recover: list[float] = []
    for run in runs:
        reached, run_ends, run_to_high = phase_stats(run, starts, len(sc.phases))
        for key, ok in reached.items():
            per_goal[key] = per_goal.get(key, 0) + ok
        for p, v in enumerate(run_ends):
            ends[p].append(v)
        first.append(run_to_high[0])
        recover += run_to_high[1:]
    pairs, hits = len(per_goal) * len(runs), sum(per_goal.values())
    forgotten = [forgetting(run["evaluation"]) for run in runs]
    lost = [len(f) for f in forgotten]
    print(f"\n{scenario}: {len(runs)} seeds, {epochs} epochs, {np.mean([r['cpu'] for r in runs]):.1f} CPU s per run")
    print(f"  goal x phase pairs reaching {THRESHOLD}: {hits}/{pairs} ({hits / max(pairs, 1):.0%})")
    print("  mean at the end of each phase: " + ", ".join(
        f"phase {p}: {np.mean(v):.2f} (seeds {', '.join(f'{x:.2f}' for x in v)})" for p, v in enumerate(ends) if v))
    print(f"  mean first at {THRESHOLD} in phase 0: " + _epochs_line(first, "per run"))
    if recover:
        print(f"  back to {THRESHOLD} after a change: " + _epochs_line(recover, "per run and change"))
    print(f"  forgetting (>= 0.9, then < 0.5 twice in the same phase): {sum(lost)} in {len(runs)} runs "
          f"({sum(k > 0 for k in lost)} runs lost a goal they had mastered)"
          + "".join(f"; seed {run['seed']}: {goal} in phase {p} at {epoch}"
                    for run, events in zip(runs, forgotten) for goal, p, epoch in events))
    order = sorted(per_goal.items(), key=lambda t: (t[0][1], t[0][0]))
    print("  seeds reaching 0.8: " + " ".join(f"{g}@{p}:{k}" for (g, p), k in order))
    print(discovery_line(sc, runs))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="+", default=["rldm2025-tabletop"])
    parser.add_argument("--system", default="hgrail")
    parser.add_argument("--seeds", default="10-13")
    parser.add_argument("--epochs", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="agent override without the 'agent.' prefix, e.g. experts.min_traces=2")
    args = parser.parse_args()
    overrides = tuple(tuple(kv.removeprefix("agent.").split("=", 1)) for kv in args.set)
    try:  # bad input fails here, in one line, before any run
        apply_overrides(system_config(args.system), dict(overrides))
        for sc in args.scenarios:
            load_scenario(sc)
        seeds = parse_seeds(args.seeds)
    except ValueError as error:  # ConfigError, ScenarioError, a malformed --seeds
        raise SystemExit(f"learning.py: {error}") from None
    jobs = [(sc, args.system, seed, args.epochs, overrides) for sc in args.scenarios for seed in seeds]
    t0 = time.perf_counter()
    with mp.get_context("spawn").Pool(args.jobs) as pool:
        results = pool.map(one_run, jobs, chunksize=1)
    print(f"{args.system} {' '.join(args.set)}: {len(jobs)} runs in {time.perf_counter() - t0:.0f} s")
    for sc in args.scenarios:
        summarise(sc, args.epochs, [r for r in results if r["scenario"] == sc])


if __name__ == "__main__":
    main()
