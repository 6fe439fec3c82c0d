"""Live progress of a run: an append-only JSON-lines file in the run folder, written while the run runs.

The Parquet tables are written when a run ends; ``live.jsonl`` gets one line per epoch and one per
evaluation as they happen, so that ``hgrail watch`` can show a running run and a crash loses nothing already
written. It is a side output: it reads what the run recorded and never changes what the run computes.

Lines (each a JSON object with a ``kind``)::

    start       epoch (the next one to run), epochs, system, seed, scenario, goals (ground truth), time
    epoch       epoch, phase, motivation, goal, success, trials, steps, temperature, goals, found, time
    evaluation  epoch, phase, scores {goal: score}, competence (their mean), time
    end         epoch, time

Each line is written with one ``write`` system call on a file opened in append mode, so it reaches the
kernel whole (a killed process loses no finished line) and concurrent readers see a line either whole or
not at all; :func:`read_live` also ignores a last line without its newline. A run resumed from a
checkpoint appends a new ``start`` line: lines of epochs from its ``epoch`` on, written before it, were
computed again and are superseded (:func:`read_live` drops them).
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .driver import Run
from .layout import LIVE_FILE

__all__ = ["LIVE_FILE", "RunRecords", "LiveLog", "LiveRun", "read_live"]


class RunRecords:
    """The rows a :class:`Run` recorded since the last call, as live records (evaluations before the epoch
    that follows them, as the run computed them)."""

    def __init__(self, run: Run) -> None:
        self.n_epochs, self.n_evaluations = len(run.result.epochs), len(run.result.evaluation)

    def new(self, run: Run) -> list[dict[str, Any]]:
        result, out = run.result, []
        fresh = result.evaluation[self.n_evaluations:]
        for epoch in sorted({r["epoch"] for r in fresh}):
            rows = [r for r in fresh if r["epoch"] == epoch]
            scores = {r["goal"]: r["score"] for r in rows}
            out.append({"kind": "evaluation", "epoch": epoch, "phase": rows[0]["phase"], "scores": scores,
                        "competence": sum(scores.values()) / len(scores)})
        found = len(set(result.goal_map.values()))
        for row in result.epochs[self.n_epochs:]:
            fields = {k: _finite(row[k]) for k in _EPOCH_FIELDS}
            out.append({"kind": "epoch", **fields, "goals": len(run.agent.grm), "found": found})
        self.n_epochs, self.n_evaluations = len(result.epochs), len(result.evaluation)
        return out


class LiveLog:
    """Appends the new rows of a :class:`Run` to its live file after every step (an observer of the run)."""

    def __init__(self, path: Path, run: Run, fresh: bool = False) -> None:
        flags = os.O_WRONLY | os.O_CREAT | os.O_APPEND | (os.O_TRUNC if fresh else 0)
        self.fd = os.open(path, flags, 0o644)
        self.records = RunRecords(run)
        config = run.config
        self._write({"kind": "start", "epoch": run.epoch, "epochs": run.epochs, "system": config.system,
                     "seed": config.seed, "scenario": run.scenario.name,
                     "goals": [g.name for g in run.scenario.goals]})

    def _write(self, record: dict[str, Any]) -> None:
        line = json.dumps({**record, "time": round(time.time(), 3)}, allow_nan=False) + "\n"
        os.write(self.fd, line.encode())

    def observe(self, run: Run) -> None:
        """Write the evaluation and epoch rows recorded since the last call."""
        for record in self.records.new(run):
            self._write(record)

    def close(self, run: Run) -> None:
        if run.done:
            self._write({"kind": "end", "epoch": run.epochs})
        os.close(self.fd)


def _finite(v: Any) -> Any:
    """NaN (no temperature in a discovery epoch) as null: the file stays strict JSON."""
    return None if isinstance(v, float) and math.isnan(v) else v


_EPOCH_FIELDS = ("epoch", "phase", "motivation", "goal", "success", "trials", "steps", "temperature")


@dataclass
class LiveRun:
    """A live file, parsed: the header of the latest attempt and every line still valid."""

    start: dict[str, Any] = field(default_factory=dict)  #: the latest ``start`` line
    epochs: list[dict[str, Any]] = field(default_factory=list)
    evaluations: list[dict[str, Any]] = field(default_factory=list)
    ended: bool = False
    started_at: float = 0.0  #: time of the latest start line
    updated_at: float = 0.0  #: time of the last line


def read_live(path: Path) -> LiveRun:
    """Parse a live file, complete or still being written (an unfinished last line is ignored)."""
    live = LiveRun()
    text = path.read_bytes().decode(errors="replace")
    for line in text.splitlines(keepends=True):
        if not line.endswith("\n"):
            break
        try:
            record = json.loads(line)
        except ValueError:  # never written so; a damaged file still shows what it can
            continue
        kind = record.get("kind")
        if kind == "start":
            live.start, live.started_at, live.ended = record, record["time"], False
            live.epochs = [r for r in live.epochs if r["epoch"] < record["epoch"]]
            live.evaluations = [r for r in live.evaluations if r["epoch"] < record["epoch"]]
        elif kind == "epoch":
            live.epochs.append(record)
        elif kind == "evaluation":
            live.evaluations.append(record)
        elif kind == "end":
            live.ended = True
        live.updated_at = record.get("time", live.updated_at)
    return live
