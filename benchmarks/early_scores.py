"""Phase 0 of a protocol folder up close: the early test scores per seed, and how often G3 was practised.

Usage: python benchmarks/early_scores.py exp/paper [--until 250] > docs/results/rldm2025/early-scores.txt

Reads each run's ``evaluation.parquet``, ``epochs.parquet`` and ``events.parquet`` (written by
``hgrail reproduce``). The first part prints the test scores of phase 0's goals (G1-G5 of
``rldm2025-tabletop``) at every evaluation up to ``--until``, one digit per goal in tenths ('a' = 10/10).
The second counts the practice of G3 (the blue button, pressed after the orange one, G1) in epochs
0-199: discovery epochs, those of them the State Selector started where G1 held and G3 did not (one press
from G3), and competence epochs with G3 as the top goal, with how many of those succeeded. It explains
``docs/results/README.md``'s paragraph on claim 1.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pyarrow.parquet as pq

GOALS = ("G1", "G2", "G3", "G4", "G5")
PRACTICE_UNTIL = 200


def _rows(run: Path, name: str) -> list[dict]:
    return pq.read_table(run / f"{name}.parquet").to_pylist()


def scores_line(run: Path, until: int) -> str:
    """``seed_k 50:aaa20 100:...``: each evaluation's phase-0 scores of G1-G5 in tenths."""
    score = {(r["epoch"], r["goal"]): r["score"] for r in _rows(run, "evaluation") if r["phase"] == 0}
    epochs = sorted({e for e, _ in score if 0 < e <= until})
    cells = ("".join("a" if (s := round(10 * score.get((e, g), 0.0))) == 10 else str(s) for g in GOALS)
             for e in epochs)
    return f"{run.name} " + " ".join(f"{e}:{c}" for e, c in zip(epochs, cells))


def g3_practice(run: Path) -> tuple[int, int, int, int]:
    """(discovery epochs, of them started with G1 true and G3 false, competence epochs of G3, successful)."""
    index = {r["ground_truth"]: r["goal"] for r in _rows(run, "events") if r["kind"] == "discovery"}
    g1, g3 = index.get("G1"), index.get("G3")
    discovery = near = practice = success = 0
    for r in _rows(run, "epochs"):
        if r["epoch"] >= PRACTICE_UNTIL:
            break
        if r["motivation"] == "discovery":
            discovery += 1
            start = r["start_state"]
            near += g1 is not None and g3 is not None and bool(start >> g1 & 1) and not start >> g3 & 1
        elif g3 is not None and r["goal"] == g3:
            practice += 1
            success += bool(r["success"])
    return discovery, near, practice, success


def seeds(system: Path) -> list[Path]:
    return sorted(system.iterdir(), key=lambda p: int(p.name.split("_")[1]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="a folder written by hgrail reproduce")
    parser.add_argument("--until", type=int, default=250, help="last evaluation epoch to print")
    args = parser.parse_args()
    experiment = json.loads((args.folder / "experiment.json").read_text())
    systems = [args.folder / "runs" / name for name in experiment["systems"]]
    first, last = experiment["seeds"][0], experiment["seeds"][-1]
    print(f"# {experiment['scenario']} seeds {first}-{last}: the test scores of phase 0's goals early on")
    print("# (from each run's evaluation.parquet; G1 G2 G3 G4 G5 in that order, one digit per goal in "
          "tenths, a = 10/10)")
    for system in systems:
        print(f"## {system.name}: test scores of G1-G5 (tenths, 'a' = 10/10) at epochs 50-{args.until}, per seed")
        for run in seeds(system):
            print(scores_line(run, args.until))
        print()
    print(f"## Practice of G3 in epochs 0-{PRACTICE_UNTIL - 1} (from each run's epochs.parquet and events.parquet)")
    print("# per seed: (discovery epochs; of them, started by the State Selector in a state with G1 true and G3")
    print("# false, one press from G3; competence epochs with top goal G3; of them, successful)")
    for system in systems:
        counts = [g3_practice(run) for run in seeds(system)]
        total = [sum(c[i] for c in counts) for i in range(4)]
        print(f"{system.name:6s} {counts}")
        print(f"   totals {total[0]} discovery epochs, {total[1]} from G1 true and G3 false; "
              f"{total[2]} competence epochs of G3, {total[3]} successful")


if __name__ == "__main__":
    main()
