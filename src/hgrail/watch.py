"""``hgrail watch DIR``: the runs of a run, experiment or sweep folder, running or finished, one line each.

It reads only the folder: the plan (``experiment.json`` or ``sweep.json``) says which runs there are, each
run's live file (:mod:`~hgrail.experiment.live`) says how far it is, and ``meta.json`` marks a finished run.
So it works from another terminal while ``hgrail run``, ``reproduce`` or ``sweep`` writes the folder.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

from .experiment.layout import (
    CONFIG_FILE,
    LIVE_FILE,
    PLAN_FILE,
    SWEEP_FILE,
    ExperimentError,
    has_ended,
    read_config,
    run_name,
    run_scenario,
)
from .experiment.live import LiveRun, read_live
from .experiment.reproduce import load_plan
from .experiment.sweep import load_cells, sweep_tasks
from .scenarios import load_scenario

__all__ = ["RunView", "find_runs", "view", "snapshot", "sparkline", "watch"]

SPARKS = "▁▂▃▄▅▆▇█"
STALE = 120.0  #: seconds without a new line after which a running run is flagged (killed? stopped?)


@dataclass
class RunView:
    """What one line of the display says about one run."""

    label: str
    epoch: int  #: epochs finished
    epochs: int
    found: int  #: ground-truth goals discovered
    n_goals: int
    competence: list[float]  #: at each evaluation so far
    discovery_share: float  #: over the last 50 epochs
    seconds_left: float | None
    status: str  #: waiting, running, finished, stale


def find_runs(folder: Path) -> list[tuple[str, Path, int]]:
    """``(label, run folder, total epochs)`` of every run a folder holds or plans."""
    if (folder / SWEEP_FILE).exists():
        tasks, _ = sweep_tasks(folder, load_cells(folder))
    elif (folder / PLAN_FILE).exists():
        tasks = load_plan(folder).tasks(folder)
    elif (folder / LIVE_FILE).exists() or (folder / CONFIG_FILE).exists():
        return [(folder.name, folder, _live_or_config_epochs(folder))]
    else:
        raise ExperimentError(f"{folder}: not a run, experiment or sweep folder (no {LIVE_FILE}, "
                              f"{PLAN_FILE} or {SWEEP_FILE}); give the folder passed to --out")
    totals: dict[tuple[str, int], int] = {}
    out = []
    for config, run_dir in tasks:
        key = (config.scenario, config.epochs)
        if key not in totals:  # each scenario parsed once, not once per run (setdefault would parse every time)
            totals[key] = config.epochs or load_scenario(config.scenario).epochs
        out.append((run_name(folder, run_dir), run_dir, totals[key]))
    return out


def _live_or_config_epochs(folder: Path) -> int:
    """A lone run folder's length: from its live file, else from its config and scenario copy."""
    if (folder / LIVE_FILE).exists() and read_live(folder / LIVE_FILE).start.get("epochs"):
        return int(read_live(folder / LIVE_FILE).start["epochs"])
    try:
        config = read_config(folder)
        return int(config["epochs"]) or run_scenario(folder, config["scenario"]).epochs
    except (OSError, ValueError, KeyError, TypeError):
        raise ExperimentError(f"{folder / CONFIG_FILE}: missing or unreadable; is {folder} a run folder?") from None


def view(label: str, folder: Path, total: int, now: float) -> RunView:
    """The state of one run folder, from its live file and its meta.json."""
    finished = has_ended(folder)
    live = read_live(folder / LIVE_FILE) if (folder / LIVE_FILE).exists() else LiveRun()
    n_goals = len(live.start.get("goals", []))
    if not live.epochs:
        return RunView(label, total if finished else 0, total, 0, n_goals, [], 0.0, None,
                       "finished" if finished else ("running" if live.start else "waiting"))
    last = live.epochs[-1]
    recent = live.epochs[-50:]
    share = sum(r["motivation"] == "discovery" for r in recent) / len(recent)
    done = last["epoch"] + 1
    since = done - live.start.get("epoch", 0)  # epochs of this attempt (a resumed run restarts the clock)
    rate = (last["time"] - live.started_at) / since if since > 0 else None
    left = None if finished or rate is None else rate * (total - done)
    status = "finished" if finished else ("stale" if now - live.updated_at > STALE else "running")
    return RunView(label, done, total, last["found"], n_goals, [e["competence"] for e in live.evaluations],
                   share, left, status)


def sparkline(values: list[float], width: int = 16) -> str:
    """Competence values in [0, 1] as block characters, the newest ``width`` of them."""
    return "".join(SPARKS[min(len(SPARKS) - 1, int(v * len(SPARKS)))] for v in values[-width:])


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "?"
    minutes, s = divmod(int(seconds), 60)
    return f"{minutes // 60}h{minutes % 60:02d}m" if minutes >= 60 else f"{minutes}m{s:02d}s"


def snapshot(folder: Path) -> tuple[str, bool]:
    """The display of every run of ``folder``, and whether all of them have finished."""
    now = time.time()
    views = [view(label, run_dir, total, now) for label, run_dir, total in find_runs(folder)]
    width = max(len(v.label) for v in views)
    lines = []
    for v in views:
        competence = f"{v.competence[-1]:.2f} {sparkline(v.competence):<16}" if v.competence else f"{'-':<21}"
        goals = f"{v.found:2d}/{v.n_goals:<2}" if v.n_goals else " -   "  # a run written before live files
        left = "-" if v.status == "finished" else _duration(v.seconds_left)
        lines.append(f"{v.label:<{width}}  epoch {v.epoch:5d}/{v.epochs:<5}  goals {goals}  competence {competence}  "
                     f"discovery {v.discovery_share:.2f}  left {left:>6}  {v.status}")
    done = sum(v.status == "finished" for v in views)
    lines.append(f"{done}/{len(views)} runs finished")
    return "\n".join(lines), done == len(views)


def watch(folder: Path, once: bool = False, interval: float = 2.0) -> None:
    """Print the snapshot of ``folder``; unless ``once``, refresh it every ``interval`` seconds until every run
    has finished: in place on a terminal, as successive snapshots in a log."""
    text, finished = snapshot(folder)
    if once or finished:
        print(text)
        return
    if not sys.stdout.isatty():
        while not finished:
            print(text + "\n", flush=True)
            time.sleep(interval)
            text, finished = snapshot(folder)
        print(text)
        return
    from rich.live import Live
    from rich.text import Text

    with Live(Text(text), refresh_per_second=4) as live:
        while not finished:
            time.sleep(interval)
            text, finished = snapshot(folder)
            live.update(Text(text))
