"""How H-GRAIL's learning time and compute grow with the number of goals N and the depth D of their
preconditions (issue 7): generated tabletop scenarios (one phase, no change), one H-GRAIL run each.

For every (N, D, seed): epochs until every goal is discovered, epochs until the mean competence over the
goals reaches 0.8 (at the protocol's evaluation epochs), wall and CPU time per epoch (evaluation included,
as in the protocol), peak memory of the run's process, and the sizes of the structures that grow with N
(Sub-Goal Selector Q-table rows, keyed by reached flag states only).

    python benchmarks/scaling.py --out docs/results/scaling            # the full study (about 30 min)
    python benchmarks/scaling.py --goals 4 6 --depths 1 2 --epochs 200 --seeds 0 --out /tmp/scaling

Each run is its own spawned process (``max_tasks_per_child=1``), so its peak RSS is its own.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from hgrail.config import ExperimentConfig, apply_overrides, system_config
from hgrail.experiment.driver import Run
from hgrail.experiment.storage import write_run
from hgrail.report.analysis import curves, discovery_epochs
from hgrail.report.load import load_experiment
from hgrail.report.metrics import first_at_least
from hgrail.scenarios.generate import generate_scenario

THRESHOLD = 0.8


def one_run(n: int, depth: int, seed: int, epochs: int, out: Path, overrides: dict[str, str]) -> dict:
    """Generate the scenario, run H-GRAIL on it, write the run folder; return the cost figures."""
    cell = out / "runs" / f"n{n}-d{depth}"
    cell.mkdir(parents=True, exist_ok=True)
    scenario = cell / f"scenario-s{seed}.toml"
    scenario.write_text(generate_scenario(n, depth, 0, seed=seed, epochs=epochs))
    config = apply_overrides(ExperimentConfig(scenario=str(scenario), system="hgrail", seed=seed, epochs=epochs,
                                              agent=system_config("hgrail")), overrides)
    wall, cpu = time.perf_counter(), time.process_time()
    run = Run(config)
    while not run.done:
        run.step()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    write_run(cell / "runs" / "hgrail" / f"seed_{seed}", config, run.result, run.scenario.text)
    return {"n": n, "depth": depth, "seed": seed, "epochs": epochs, "wall_s_per_epoch": wall / epochs,
            "cpu_s_per_epoch": cpu / epochs, "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "goals_found": len(run.agent.grm), "q_rows": len(run.agent.subgoal_selector.q),
            "steps": run.agent.steps}


def learning_times(out: Path, n: int, depth: int) -> dict[int, dict]:
    """Per seed: epoch when every ground-truth goal was discovered, and when competence first reached 0.8."""
    experiment = load_experiment(out / "runs" / f"n{n}-d{depth}")
    goals = [g.name for g in experiment.scenario.goals]
    runs = experiment.runs["hgrail"]
    c = curves(runs, goals)
    times = {}
    for run, row in zip(runs, c.mean):
        found = discovery_epochs(run)
        every = max(found.values()) if len(found) == len(goals) else None
        high = first_at_least(c.epochs, row, THRESHOLD, 0)
        times[run.seed] = {"all_discovered": every, "competent": None if math.isnan(high) else int(high),
                           "final_competence": float(row[-1])}
    return times


def _median(values: list) -> float | None:
    finite = [v for v in values if v is not None]
    return float(np.median(finite)) if finite else None


def aggregate(rows: list[dict]) -> list[dict]:
    """One line per (N, D): medians over seeds, and how many seeds got there."""
    table = []
    for n, depth in sorted({(r["n"], r["depth"]) for r in rows}):
        cell = [r for r in rows if (r["n"], r["depth"]) == (n, depth)]
        table.append({
            "n": n, "depth": depth, "seeds": len(cell),
            "all_discovered": _median([r["all_discovered"] for r in cell]),
            "n_all_discovered": sum(r["all_discovered"] is not None for r in cell),
            "competent": _median([r["competent"] for r in cell]),
            "n_competent": sum(r["competent"] is not None for r in cell),
            "final_competence": float(np.mean([r["final_competence"] for r in cell])),
            "wall_s_per_epoch": float(np.mean([r["wall_s_per_epoch"] for r in cell])),
            "cpu_s_per_epoch": float(np.mean([r["cpu_s_per_epoch"] for r in cell])),
            "peak_rss_mib": float(max(r["peak_rss_mib"] for r in cell)),
            "q_rows": int(max(r["q_rows"] for r in cell)),
        })
    return table


def markdown(table: list[dict]) -> str:
    def ep(v, k, s):
        return f"{v:.0f} ({k}/{s})" if v is not None else f"never (0/{s})"

    lines = [
        "| N | D | all goals discovered: median epoch (seeds) | competence >= 0.8: median epoch (seeds) | "
        "final competence | CPU s/epoch | wall s/epoch | peak RSS MiB | Q rows |",
        "|---|---|---|---|---|---|---|---|---|"]
    for r in table:
        s = r["seeds"]
        lines.append(f"| {r['n']} | {r['depth']} | {ep(r['all_discovered'], r['n_all_discovered'], s)} | "
                     f"{ep(r['competent'], r['n_competent'], s)} | {r['final_competence']:.2f} | "
                     f"{r['cpu_s_per_epoch']:.3f} | {r['wall_s_per_epoch']:.3f} | {r['peak_rss_mib']:.0f} | "
                     f"{r['q_rows']} |")
    return "\n".join(lines) + "\n"


def figure(table: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("final_competence", "mean test score", "competence at the last epoch (mean of seeds)"),
              ("competent", "epochs", "mean competence >= 0.8 (median; gaps: never)"),
              ("all_discovered", "epochs", "every goal discovered (median; gaps: never)"),
              ("cpu_s_per_epoch", "CPU s per epoch", "compute per epoch (evaluation included)"),
              ("peak_rss_mib", "MiB", "peak memory per run"),
              ("q_rows", "rows", "Sub-Goal Selector Q rows (top goal, state)")]
    fig, axes = plt.subplots(1, len(panels), figsize=(20, 3.4))
    for depth in sorted({r["depth"] for r in table}):
        rows = [r for r in table if r["depth"] == depth]
        for ax, (key, _, _) in zip(axes, panels):
            ax.plot([r["n"] for r in rows], [np.nan if r[key] is None else r[key] for r in rows], "o-",
                    label=f"D={depth}")
    for ax, (_, ylabel, title) in zip(axes, panels):
        ax.set(xlabel="goals N", ylabel=ylabel, title=title)
        ax.title.set_fontsize(9)
        ax.legend(fontsize=8)
    axes[0].set_ylim(0, 1.05)
    axes[3].axhline(1.0, color="0.6", linewidth=0.8)  # the target: under 1 s per epoch
    axes[5].set_yscale("log")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--goals", type=int, nargs="+", default=[4, 6, 8, 12, 16])
    parser.add_argument("--depths", type=int, nargs="+", default=[1, 2, 3, 4])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--epochs", type=int, default=1000)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override")
    parser.add_argument("--replot", action="store_true", help="only redraw the figure from OUT/scaling.json")
    args = parser.parse_args()
    if args.replot:
        figure(json.loads((args.out / "scaling.json").read_text())["table"], args.out / "scaling.png")
        return 0
    overrides = dict(item.split("=", 1) for item in args.set)
    jobs = [(n, d, s) for n in args.goals for d in args.depths if d < n for s in args.seeds]
    args.out.mkdir(parents=True, exist_ok=True)
    rows, t0 = [], time.perf_counter()
    with ProcessPoolExecutor(args.jobs, mp_context=get_context("spawn"), max_tasks_per_child=1) as pool:
        futures = [pool.submit(one_run, n, d, s, args.epochs, args.out, overrides) for n, d, s in jobs]
        for k, f in enumerate(as_completed(futures), 1):
            r = f.result()
            rows.append(r)
            print(f"[{k}/{len(jobs)}] N={r['n']} D={r['depth']} seed {r['seed']}: "
                  f"{r['cpu_s_per_epoch']:.3f} CPU s/epoch, {r['peak_rss_mib']:.0f} MiB, "
                  f"{r['goals_found']} goals found ({time.perf_counter() - t0:.0f} s)",
                  file=sys.stderr, flush=True)
    for r in rows:
        r.update(learning_times(args.out, r["n"], r["depth"])[r["seed"]])
    table = aggregate(rows)
    (args.out / "scaling.json").write_text(json.dumps({"runs": rows, "table": table}, indent=1) + "\n")
    (args.out / "table.md").write_text(markdown(table))
    figure(table, args.out / "scaling.png")
    print(markdown(table))
    fast = [n for n in {r["n"] for r in table} if all(r["wall_s_per_epoch"] < 1.0 for r in table if r["n"] == n)]
    print(f"largest N below 1 s per epoch (wall, every depth): {max(fast, default='none')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
