"""Wall time of the full default protocol (issue: reproduce, target <= 10 minutes on 2 cores for 30 runs).

Usage: python benchmarks/reproduce_speed.py [--out DIR] [--jobs 2] [--seeds 0-9] [--epochs N]

Runs ``hgrail reproduce`` (hgrail, s-gd, rnd-gd x seeds x epochs on rldm2025-tabletop) into a fresh
folder and prints the wall time of the runs and of the report, the mean time per run by system, the CPU time
the workers used, and the share of CPU time the hypervisor stole from this machine meanwhile (``steal`` in
/proc/stat). On a shared VM the steal share explains most of the spread between repeated measurements.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from hgrail.cli import main as hgrail


def cpu_counters() -> list[int] | None:
    """The machine-wide CPU time counters of /proc/stat (None where there is no /proc, e.g. macOS)."""
    try:
        return [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    except (OSError, ValueError):
        return None


def steal_share(before: list[int] | None, after: list[int] | None) -> str:
    """The share of CPU time stolen by the hypervisor between two readings (field 8 of the cpu line)."""
    if before is None or after is None:
        return "n/a"
    delta = [b - a for a, b in zip(before, after)]
    total = sum(delta[:8])  # user nice system idle iowait irq softirq steal (guest time is inside user)
    return f"{100 * delta[7] / total:.0f}%" if total else "n/a"


def yardstick() -> str:
    """CPU seconds of a fixed workload on this core now: a pure-Python loop and small matrix products, the
    agent's two kinds of work. On a shared VM the same code ran 1.8x slower on one day than another with
    no time stolen (40.7 s against 72-88 s for one run, docs/results/README.md), so figures from two
    sessions compare only beside this."""
    x, w = np.ones((32, 30)), np.ones((30, 64))
    start = time.process_time()
    total = 0
    for i in range(3_000_000):
        total += i
    loop = time.process_time() - start
    for _ in range(50_000):
        x @ w
    matmul = time.process_time() - start - loop
    return f"{loop + matmul:.2f} CPU s (Python loop {loop:.2f} s, small matrix products {matmul:.2f} s)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="experiment folder (default: a temporary one)")
    parser.add_argument("--jobs", default="2")
    parser.add_argument("--seeds", default="0-9")
    parser.add_argument("--epochs", default=None)
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="hgrail-reproduce-")) / "exp"
    if out.exists():
        shutil.rmtree(out)
    argv = ["reproduce", "--out", str(out), "--jobs", args.jobs, "--seeds", args.seeds, "--no-report"]
    if args.epochs:
        argv += ["--epochs", args.epochs]
    counters, t0 = cpu_counters(), time.perf_counter()
    code = hgrail(argv)
    t_runs = time.perf_counter() - t0
    stolen, children = steal_share(counters, cpu_counters()), os.times()
    code = code or hgrail(["report", str(out)])
    t_all = time.perf_counter() - t0
    per_system: dict[str, list[float]] = {}
    for meta in out.glob("runs/*/seed_*/meta.json"):
        per_system.setdefault(meta.parent.parent.name, []).append(json.loads(meta.read_text())["wall_time_s"])
    n = sum(len(v) for v in per_system.values())
    print(f"{n} runs with {args.jobs} workers: runs {t_runs / 60:.1f} min, with the report {t_all / 60:.1f} min "
          f"(target <= 10 min); exit code {code}")
    for system, times in sorted(per_system.items()):
        print(f"  {system:<8} {sum(times) / len(times):6.1f} s per run (in a worker)")
    cpu = children.children_user + children.children_system
    print(f"  workers' CPU time {cpu / 60:.1f} min ({cpu / max(t_runs, 1e-9):.2f} cores busy on average); "
          f"CPU time stolen by the hypervisor during the runs: {stolen}")
    print(f"  yardstick of this machine now: {yardstick()}")
    print(f"experiment folder: {out}")


if __name__ == "__main__":
    main()
