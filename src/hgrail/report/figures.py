"""The report's figures (matplotlib): each function takes the analysed numbers and returns a Figure."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")  # files only, never a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..scenarios import Scenario  # noqa: E402
from .metrics import bootstrap_band  # noqa: E402

__all__ = ["competence_figure", "iqm_figure", "per_goal_figure", "discovery_figure", "discovery_km_figure",
           "curricula_figure", "motivation_figure"]

COLORS = {"hgrail": "#1b7837", "s-gd": "#2166ac", "rnd-gd": "#b2182b"}


def _color(system: str, i: int) -> str:
    return COLORS.get(system, f"C{i + 3}")


def _mark_changes(ax, changes: list[int]) -> None:
    for c in changes:
        ax.axvline(c, color="0.4", linestyle="--", linewidth=1)
        ax.text(c, 0.98, " change", color="0.3", fontsize=8, va="top", transform=ax.get_xaxis_transform())


def _band_figure(summary: dict, bands: list[tuple[np.ndarray, np.ndarray, np.ndarray]], ylabel: str,
                 title: str) -> Figure:
    """One line and band per system (``bands``: mean, low, high over the evaluation epochs)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for i, ((system, s), (mean, lo, hi)) in enumerate(zip(summary["systems"].items(), bands)):
        x = np.array(s["eval_epochs"])
        ax.plot(x, mean, color=_color(system, i), label=f"{system} (n={len(s['seeds'])})")
        ax.fill_between(x, lo, hi, color=_color(system, i), alpha=0.2, linewidth=0)
    _mark_changes(ax, summary["changes"])
    ax.axhline(summary["threshold"], color="0.7", linewidth=0.8)
    ax.set(xlabel="epoch", ylabel=ylabel, ylim=(0, 1.08), title=f"{summary['scenario']}: {title}")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return fig


def competence_figure(summary: dict) -> Figure:
    """Fig. 3a: mean competence over the discoverable goals, 95% bootstrap band, one line per system."""
    rng = np.random.default_rng(0)
    bands = [bootstrap_band(np.array(s["competence_per_seed"]), rng) for s in summary["systems"].values()]
    return _band_figure(summary, bands, "competence over discoverable goals", "mean over seeds, 95% bootstrap band")


def iqm_figure(summary: dict) -> Figure:
    """Fig. 3a as rliable draws it: IQM over seeds x goals, 95% stratified-bootstrap CI, one line per system."""
    bands = [(s["iqm"]["iqm"], s["iqm"]["low"], s["iqm"]["high"]) for s in summary["systems"].values()]
    return _band_figure(summary, bands, "IQM of test scores (seeds x goals)", "IQM, 95% stratified-bootstrap CI")


def _goal_grid(n: int) -> tuple[Figure, np.ndarray]:
    """One small panel per goal, three to a row."""
    cols = min(3, n)
    return plt.subplots(math.ceil(n / cols), cols, figsize=(3.3 * cols, 2.5 * math.ceil(n / cols)), sharex=True,
                        sharey=True, squeeze=False)


def _finish_goal_grid(fig: Figure, axes: np.ndarray, n: int, ylabel: str) -> Figure:
    for ax in axes.flat[n:]:
        ax.axis("off")
    fig.supxlabel("epoch")
    fig.supylabel(ylabel)
    fig.tight_layout()
    return fig


def discovery_km_figure(summary: dict) -> Figure:
    """Cumulative discovery (Kaplan-Meier) of every goal, one step curve per system, log-rank p in the title."""
    goals = summary["goals"]
    fig, axes = _goal_grid(len(goals))
    for ax, goal in zip(axes.flat, goals):
        for i, (system, s) in enumerate(summary["systems"].items()):
            km = s["discovery"][goal]["km"]
            ax.step(km["epochs"] + [summary["epochs"]], km["share"] + km["share"][-1:], where="post",
                    color=_color(system, i), label=system, linewidth=1.2)
        for c in summary["changes"]:
            ax.axvline(c, color="0.4", linestyle="--", linewidth=1)
        tests = summary.get("logrank", {}).get(goal, {})
        ps = ", ".join(f"{o}: {p:.2g}" for o, p in tests.items() if p is not None and not math.isnan(p))
        ax.set_title(goal + (f"  (log-rank p {ps})" if ps else ""), fontsize=8)
        ax.set_ylim(0, 1.05)
    axes.flat[0].legend(fontsize=7, loc="upper left")
    return _finish_goal_grid(fig, axes, len(goals), "share of seeds that discovered it")


def per_goal_figure(summary: dict, per_goal: dict[str, dict[str, np.ndarray]]) -> Figure:
    """Competence curve of every ground-truth goal (mean over seeds; gaps where the goal is absent)."""
    goals = summary["goals"]
    fig, axes = _goal_grid(len(goals))
    for ax, goal in zip(axes.flat, goals):
        for i, (system, s) in enumerate(summary["systems"].items()):
            m = per_goal[system][goal]
            with np.errstate(all="ignore"):
                mean = np.where(np.all(np.isnan(m), axis=0), np.nan, np.nanmean(np.where(np.isnan(m), 0, m), axis=0))
            ax.plot(s["eval_epochs"], mean, color=_color(system, i), label=system, linewidth=1.2)
        _mark_changes(ax, summary["changes"])
        ax.set_title(goal, fontsize=9)
        ax.set_ylim(0, 1.1)
    axes.flat[0].legend(fontsize=7)
    return _finish_goal_grid(fig, axes, len(goals), "test score")


def discovery_figure(summary: dict) -> Figure:
    """Fig. 3b: discovery epoch of each goal per system; x marks a seed that never discovered it."""
    goals, systems = summary["goals"], list(summary["systems"])
    fig, ax = plt.subplots(figsize=(max(6, 1.2 * len(goals) * len(systems) / 2), 4))
    width = 0.8 / len(systems)
    never_y = summary["epochs"] * 1.04
    for i, system in enumerate(systems):
        disc = summary["systems"][system]["discovery"]
        for j, goal in enumerate(goals):
            pos = j + (i - (len(systems) - 1) / 2) * width
            vals = [v for v in disc[goal]["per_seed"] if v is not None]
            missing = len(disc[goal]["per_seed"]) - len(vals)
            if vals:
                bp = ax.boxplot([vals], positions=[pos], widths=width * 0.8, patch_artist=True, manage_ticks=False)
                for patch in bp["boxes"]:
                    patch.set(facecolor=_color(system, i), alpha=0.5)
            if missing:
                ax.scatter([pos], [never_y], marker="x", color=_color(system, i))
                ax.text(pos, never_y * 0.985, str(missing), ha="center", va="top", fontsize=7, color=_color(system, i))
        ax.plot([], [], color=_color(system, i), linewidth=6, alpha=0.5, label=system)
    ax.axhline(never_y, color="0.8", linewidth=0.8)
    ax.text(-0.5, never_y, "never ", ha="right", va="center", fontsize=8)
    for c in summary["changes"]:
        ax.axhline(c, color="0.4", linestyle="--", linewidth=1)
    ax.set_xticks(range(len(goals)), goals)
    ax.set(ylabel="discovery epoch", title="Goal discovery epochs (boxes over seeds; x: never discovered)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


_STEP = 0.9  # data units between two boxes of a chain
_ROW_INCH, _UNIT_INCH = 0.24, 0.62  # the figure's size follows its content: no empty half-panels


def _chain_row(ax, y: float, label: str, chain: list[str], color: str) -> None:
    """One learned chain drawn as boxes and arrows."""
    ax.text(0, y, label, ha="right", va="center", fontsize=8)
    for k, node in enumerate(chain):
        ax.text(0.3 + k * _STEP, y, node, ha="center", va="center", fontsize=8,
                bbox={"boxstyle": "round", "facecolor": color, "alpha": 0.25, "edgecolor": color})
        if k:
            ax.annotate("", xy=(0.3 + k * _STEP - 0.3, y), xytext=(0.3 + (k - 1) * _STEP + 0.3, y),
                        arrowprops={"arrowstyle": "->", "color": "0.4"})


def _curricula_rows(summary: dict, scenario: Scenario, k: int) -> list[tuple]:
    """The rows of phase ``k``: a header per present goal, then one row per system that found a chain, or a
    single line when no system did."""
    rows: list[tuple] = []
    for goal in summary["goals"]:
        spec = next(g for g in scenario.goals if g.name == goal)
        if not scenario.goal_present(spec, k):
            continue
        truth = scenario.phases[k].requires_text.get(goal, "true")
        found = {system: s["curricula"][k].get(goal) if k < len(s["curricula"]) else None
                 for system, s in summary["systems"].items()}
        if not any(found.values()):
            rows.append(("none", f"{goal}  requires: {truth}  (no system learned a chain)"))
            continue
        rows.append(("goal", f"{goal}  requires: {truth}"))
        for i, (system, chain) in enumerate(found.items()):
            n = len(summary["systems"][system]["seeds"])
            rows.append(("chain", f"{system} ({chain[1] if chain else 0}/{n})", chain[0].split(">") if chain else [],
                         _color(system, i)))
    return rows


def curricula_figure(summary: dict, scenario: Scenario) -> Figure:
    """Each goal's learned curriculum (greedy sub-goal chain, most common over seeds) at the end of each
    phase, beside the scenario's true preconditions."""
    phases = [_curricula_rows(summary, scenario, k) for k in range(len(scenario.phases))]
    longest = max([len(r[2]) for rows in phases for r in rows if r[0] == "chain"] or [1])
    right = 0.3 + (longest - 1) * _STEP + 0.6
    n_rows = max(len(rows) for rows in phases)
    panel = max(4.2, (2.4 + right) * _UNIT_INCH)
    fig, axes = plt.subplots(1, len(phases), figsize=(panel * len(phases), _ROW_INCH * n_rows + 0.9), squeeze=False)
    for k, (ax, rows) in enumerate(zip(axes[0], phases)):
        for y, row in enumerate(rows):
            if row[0] == "chain":
                if row[2]:
                    _chain_row(ax, -y, row[1], row[2], row[3])
                else:
                    ax.text(0, -y, row[1], ha="right", va="center", fontsize=8)
                    ax.text(0.1, -y, "not discovered", va="center", fontsize=8, color="0.5", style="italic")
            else:
                header = row[0] == "goal"
                ax.text(-2.3, -y, row[1], ha="left", va="center", fontsize=8, weight="bold" if header else "normal",
                        color="0.0" if header else "0.45")
        ax.set_xlim(-2.4, right)
        ax.set_ylim(-n_rows + 0.4, 0.6)
        ax.axis("off")
        ax.set_title(f"phase {k}", fontsize=9)
    fig.suptitle("Learned sub-goal chains (greedy, from the all-false state; seeds with that chain)", fontsize=9)
    fig.tight_layout()
    return fig


def motivation_figure(summary: dict) -> Figure:
    """Share of discovery epochs and mean sub-goal temperature, per 50-epoch bin."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for i, (system, s) in enumerate(summary["systems"].items()):
        x = np.arange(len(s["motivation_share"])) * 50 + 25
        top.plot(x, s["motivation_share"], color=_color(system, i), label=system)
        bottom.plot(x, s["temperature"], color=_color(system, i), label=system)
    for ax in (top, bottom):
        _mark_changes(ax, summary["changes"])
    top.set(ylabel="discovery epochs (share)", ylim=(0, 1.05), title="Motivation choices and sub-goal temperatures")
    bottom.set(ylabel="sub-goal temperature", xlabel="epoch")
    top.legend(fontsize=8)
    fig.tight_layout()
    return fig
