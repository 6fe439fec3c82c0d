"""``hgrail report DIR`` on a sweep folder: each cell's own report, then one report grouped by parameter.

The sweep report reads only the cells' ``summary.json``: a table per scenario with one row per grid point
and system, the marginal effect of each grid key (mean over the other keys), and the competence curves
of every grid point side by side.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..experiment.layout import REPORT_DIR
from ..experiment.sweep import Cell, load_cells, point_label
from .build import _table, build_report, write_report
from .figures import plt

__all__ = ["build_sweep_report", "cell_row"]

CAPTIONS = {"sweep_competence": "Competence over the discoverable goals: one line per grid point (mean over seeds)"}


def _mean(values: list) -> float:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.mean(finite)) if finite else math.nan


def _column_means(rows: list[list]) -> list[float]:
    """Mean over seeds per evaluation epoch, ignoring NaN (null) entries."""
    m = np.array(rows, dtype=float)
    n = np.isfinite(m).sum(axis=0)
    total = np.where(np.isfinite(m), m, 0.0).sum(axis=0)
    return np.where(n > 0, total / np.maximum(n, 1), np.nan).round(4).tolist()


def cell_row(system: dict, goals: list[str]) -> dict:
    """The numbers of one system in one cell, from its summary.json entry."""
    disc = [system["discovery"][g]["per_seed"] for g in goals]
    every = [None if any(d[i] is None for d in disc) else max(d[i] for d in disc) for i in range(len(system["seeds"]))]
    reached = [v for v in system["first_high"] if v is not None]
    return {
        "n": len(system["seeds"]),
        "phase_end": [pe["mean"] for pe in system["phase_end"]],
        "reached": len(reached),
        "recovered": sum(v is not None for v in system["recovery"]),
        "all_discovered": sum(v is not None for v in every),
        "all_discovered_median": float(np.median([v for v in every if v is not None])) if any(
            v is not None for v in every) else None,
        "wall_time_s": _mean(system["wall_time_s"]),
        "curve": _column_means(system["competence_per_seed"]),
        "eval_epochs": system["eval_epochs"],
    }


def _cell_summaries(folder: Path, cells: list[Cell]) -> tuple[list[dict], list[str]]:
    done, missing = [], []
    for cell in cells:
        try:
            report = build_report(folder / cell.name)
        except FileNotFoundError:  # no finished run in this cell yet
            missing.append(cell.name)
            continue
        s = json.loads((report / "summary.json").read_text())
        done.append({"cell": cell.name, "scenario": s["scenario"], "params": dict(cell.params),
                     "epochs": s["epochs"], "changes": s["changes"], "threshold": s["threshold"],
                     "unfinished": s["unfinished"],
                     "systems": {k: cell_row(v, s["goals"]) for k, v in s["systems"].items()}})
    return done, missing


def _by_parameter(cells: list[dict]) -> dict:
    """For each grid key and value: each system's final competence, the mean over the cells with that
    value (each cell the mean of its finished seeds), and how many cells that is."""
    out: dict[str, dict[str, dict[str, list]]] = {}
    for cell in cells:
        for key, value in cell["params"].items():
            for system, row in cell["systems"].items():
                out.setdefault(key, {}).setdefault(value, {}).setdefault(system, []).append(row["phase_end"][-1])
    return {k: {v: {s: {"mean": _mean(x), "cells": len(x)} for s, x in by_s.items()} for v, by_s in by_v.items()}
            for k, by_v in out.items()}


def _fmt(v: float | None, digits: int = 2) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


def sweep_markdown(summary: dict) -> str:
    """The sweep's tables as Markdown."""
    out = [f"# H-GRAIL sweep: {summary['folder']}", "",
           f"{len(summary['cells'])} cells with finished runs; per-cell reports in each cell's report/ folder.", ""]
    if summary["missing"]:
        out += [f"Cells without a finished run yet: {', '.join(summary['missing'])}", ""]
    partial = [f"{c['cell']} ({', '.join(c['unfinished'])})" for c in summary["cells"] if c["unfinished"]]
    if partial:
        out += [f"Unfinished runs, not included: {'; '.join(partial)}", ""]
    for scenario in dict.fromkeys(c["scenario"] for c in summary["cells"]):
        cells = [c for c in summary["cells"] if c["scenario"] == scenario]
        n_phases = len(next(iter(cells[0]["systems"].values()))["phase_end"])
        out += [f"## {scenario}", ""]
        header = ["parameters", "system", "seeds", *(f"competence end of phase {k}" for k in range(n_phases)),
                  f"reached {cells[0]['threshold']}", "recovered", "all goals found (median epoch)", "s per run"]
        rows = []
        for c in cells:
            params = point_label(c["params"]) or "default"
            for system, r in c["systems"].items():
                n = r["n"]
                rows.append([params, system, str(n), *(_fmt(v) for v in r["phase_end"]), f"{r['reached']}/{n}",
                             f"{r['recovered']}/{n}", f"{_fmt(r['all_discovered_median'], 0)} "
                             f"({r['all_discovered']}/{n})", _fmt(r["wall_time_s"], 1)])
        out += _table(header, rows) + [""]
    for key, by_value in summary["by_parameter"].items():
        systems = list(dict.fromkeys(s for v in by_value.values() for s in v))
        out += [f"## Effect of {key} (final competence: mean over the cells with that value, n cells)", ""]
        out += _table([key, *systems], [[v, *(f"{_fmt(by_s[s]['mean'])} (n={by_s[s]['cells']})" if s in by_s else "-"
                                              for s in systems)] for v, by_s in by_value.items()])
        out += [""]
    return "\n".join(out)


def sweep_figure(summary: dict) -> Figure:
    """One row per scenario, one panel per system, one line per grid point."""
    scenarios = list(dict.fromkeys(c["scenario"] for c in summary["cells"]))
    systems = list(dict.fromkeys(s for c in summary["cells"] for s in c["systems"]))
    fig, axes = plt.subplots(len(scenarios), len(systems), figsize=(3.6 * len(systems), 2.8 * len(scenarios)),
                             squeeze=False, sharey=True)
    for i, scenario in enumerate(scenarios):
        cells = [c for c in summary["cells"] if c["scenario"] == scenario]
        for j, system in enumerate(systems):
            ax = axes[i, j]
            for k, c in enumerate(cells):
                if system in c["systems"]:
                    r = c["systems"][system]
                    label = point_label(c["params"]) or "default"
                    ax.plot(r["eval_epochs"], r["curve"], color=f"C{k}", label=label, linewidth=1.2)
            for change in cells[0]["changes"]:
                ax.axvline(change, color="0.4", linestyle="--", linewidth=1)
            ax.set(title=f"{scenario}: {system}", xlabel="epoch", ylim=(0, 1.05))
            ax.title.set_fontsize(9)
        axes[i, 0].set_ylabel("competence")
        axes[i, 0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    return fig


def build_sweep_report(folder: Path) -> Path:
    """Write every cell's report and ``folder/report/`` (the sweep grouped by parameter)."""
    cells, missing = _cell_summaries(folder, load_cells(folder))
    if not cells:
        raise FileNotFoundError(f"{folder}: no finished run yet; run `hgrail sweep` or `hgrail resume` first")
    summary = {"folder": folder.name, "cells": cells, "missing": missing, "by_parameter": _by_parameter(cells)}
    out = folder / REPORT_DIR
    out.mkdir(exist_ok=True)
    write_report(out, f"H-GRAIL sweep: {folder.name}", summary, sweep_markdown(summary),
                 {"sweep_competence": sweep_figure(summary)}, CAPTIONS)
    return out
