"""``hgrail compare-reference``: our ``icdl2022`` preset (and full H-GRAIL) against the authors' own code.

Per goal: the first evaluation with >= 8/10 successes before the change, the epochs needed to get back
to >= 8/10 after it, and the mean over goals at the end of each phase; medians and ranges over seeds;
time per epoch. The reference numbers are the measured CSV shipped in ``report/reference/``.
"""

from __future__ import annotations

import csv
import math
import warnings
from importlib import resources
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .load import load_experiment  # noqa: E402

__all__ = ["load_reference", "compare", "REFERENCE_SECONDS_PER_EPOCH"]

# The authors' code in phase 1 on this machine, evaluation included (reference/README.md).
REFERENCE_SECONDS_PER_EPOCH = 0.95
CHANGE = 1001  # the switch of the ICDL-2022 code (SPEC §4.2)
SUCCESS = 8  # of 10 test epochs


def load_reference() -> dict[int, dict[int, dict[str, int]]]:
    """``seed -> epoch -> goal (G1..G6) -> successes of 10``."""
    text = (resources.files(__package__) / "reference" / "icdl2022-authors-code.csv").read_text()
    out: dict[int, dict[int, dict[str, int]]] = {}
    for row in csv.DictReader(text.splitlines()):
        goal = "G" + row["goal"].split("_")[1]
        out.setdefault(int(row["seed"]), {}).setdefault(int(row["epoch"]), {})[goal] = int(row["successes"])
    return out


def _ours(folder: Path, system: str) -> tuple[dict[int, dict[int, dict[str, int]]], list[float]]:
    runs = load_experiment(folder).runs.get(system, [])
    table: dict[int, dict[int, dict[str, int]]] = {}
    per_epoch = []
    for run in runs:
        for r in run.evaluation:  # scores as successes of 10, like the reference
            table.setdefault(run.seed, {}).setdefault(r["epoch"], {})[r["goal"]] = round(r["score"] * 10)
        per_epoch.append(run.meta["wall_time_s"] / max(r["epoch"] for r in run.evaluation))
    return table, per_epoch


def _first(series: dict[int, dict[str, int]], goal: str, lo: int, hi: int) -> float:
    for epoch in sorted(series):
        if lo <= epoch < hi and series[epoch].get(goal, 0) >= SUCCESS:
            return float(epoch)
    return math.nan


def _metrics(table: dict[int, dict[int, dict[str, int]]], goals: list[str],
             change: int) -> dict[str, dict[str, list[float]]]:
    out: dict[str, dict[str, list[float]]] = {g: {"first": [], "recover": []} for g in goals}
    for series in table.values():
        last = max(series)
        for g in goals:
            out[g]["first"].append(_first(series, g, 0, change))
            back = _first(series, g, change, last + 1)
            out[g]["recover"].append(back - (change - 1) if not math.isnan(back) else math.nan)
    return out


def _phase_means(table: dict[int, dict[int, dict[str, int]]]) -> dict[str, list[float]]:
    before = [np.mean(list(s[1000].values())) for s in table.values() if 1000 in s]
    last = [np.mean(list(s[max(s)].values())) for s in table.values()]
    return {"epoch_1000": before, "last": last, "last_epoch": [max(s) for s in table.values()]}


def _cell(values: list[float]) -> str:
    ok = [v for v in values if not math.isnan(v)]
    if not ok:
        return f"never (0/{len(values)})"
    return f"{np.median(ok):.0f} [{min(ok):.0f}-{max(ok):.0f}] ({len(ok)}/{len(values)})"


def compare(folder: Path) -> Path:
    """Write ``folder/comparison/icdl2022.md`` and its figure; return the Markdown path."""
    reference = load_reference()
    goals = [f"G{i}" for i in range(1, 7)]
    sources = {"authors' code": (reference, [REFERENCE_SECONDS_PER_EPOCH] * len(reference))}
    for system in ("icdl2022", "hgrail"):
        table, per_epoch = _ours(folder, system)
        if table:
            sources[f"hgrail --system {system}"] = (table, per_epoch)
    out = folder / "comparison"
    out.mkdir(exist_ok=True)
    lines = ["# ICDL-2022 scenario: hgrail against the authors' code", "",
             f"Evaluation every 50 epochs, 10 frozen test epochs per goal; change at epoch {CHANGE}. Cells: median "
             f"[min-max] over seeds (seeds that got there / seeds). 'first' = first evaluation with >= {SUCCESS}/10 "
             f"before the change; 'recover' = epochs after epoch {CHANGE - 1} until the first evaluation back at "
             f">= {SUCCESS}/10.", ""]
    header = ["goal"] + [f"{name}: {kind}" for name in sources for kind in ("first", "recover")]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    # The protocol's switch is at 1001; a shorter run of ours has its schedule scaled.
    changes = {name: CHANGE if name.startswith("authors") else _change_of(folder) for name in sources}
    metrics = {name: _metrics(table, goals, changes[name]) for name, (table, _) in sources.items()}
    for g in goals:
        cells = [_cell(metrics[n][g][k]) for n in sources for k in ("first", "recover")]
        lines.append("| " + " | ".join([g, *cells]) + " |")
    lines += ["", "| source | seeds | mean successes at epoch 1000 | at the last evaluation (epoch) | s per epoch | "
              "speed-up |", "|---|---|---|---|---|---|"]
    for name, (table, per_epoch) in sources.items():
        pm = _phase_means(table)
        spe = float(np.mean(per_epoch))
        last = ", ".join(f"{v:.2f} ({e})" for v, e in zip(pm["last"], pm["last_epoch"]))
        lines.append(f"| {name} | {len(table)} | {_cell_mean(pm['epoch_1000'])} | {last} | {spe:.3f} | "
                     f"{REFERENCE_SECONDS_PER_EPOCH / spe:.0f}x |")
    lines += ["", "The authors' time per epoch is their phase-1 rate on this machine (0.95 s, evaluation included); "
              "ours is the whole run's wall time divided by its epochs.", "",
              "![per-goal test successes](icdl2022.png)"]
    fig = _figure(sources, goals)
    for ext in ("png", "svg"):
        fig.savefig(out / f"icdl2022.{ext}", dpi=110)
    plt.close(fig)
    path = out / "icdl2022.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _change_of(folder: Path) -> int:
    run = next(iter(load_experiment(folder).runs.values()))[0]
    return next((e["epoch"] for e in run.events if e["kind"] == "scenario_change" and e["phase"] > 0), CHANGE)


def _cell_mean(values: list[float]) -> str:
    return f"{np.median(values):.2f} [{min(values):.2f}-{max(values):.2f}]" if values else "-"


def _figure(sources: dict, goals: list[str]):
    fig, axes = plt.subplots(2, 3, figsize=(11, 5.5), sharex=True, sharey=True)
    colors = ["0.35", "#1b7837", "#2166ac"]
    for ax, g in zip(axes.flat, goals):
        for (name, (table, _)), color in zip(sources.items(), colors):
            epochs = sorted({e for s in table.values() for e in s})
            m = np.array([[s.get(e, {}).get(g, np.nan) for e in epochs] for s in table.values()], dtype=float)
            with warnings.catch_warnings():  # epochs that no seed reached are all-NaN columns
                warnings.simplefilter("ignore", RuntimeWarning)
                med, lo, hi = np.nanmedian(m, axis=0), np.nanmin(m, axis=0), np.nanmax(m, axis=0)
            ax.plot(epochs, med, color=color, label=name, linewidth=1.2)
            if len(table) > 1:
                ax.fill_between(epochs, lo, hi, color=color, alpha=0.15, linewidth=0)
        ax.axvline(CHANGE, color="0.5", linestyle="--", linewidth=1)
        ax.set_title(g, fontsize=9)
    axes.flat[0].legend(fontsize=7)
    fig.supxlabel("epoch")
    fig.supylabel("test successes of 10 (median, range over seeds)")
    fig.tight_layout()
    return fig
