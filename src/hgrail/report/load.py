"""Reading an experiment folder into arrays: the only I/O of the report besides writing its files."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq

from ..scenarios import Scenario, load_scenario
from ..scenarios.schema import parse_scenario

__all__ = ["RunData", "Experiment", "load_experiment"]


@dataclass
class RunData:
    """The tables of one run folder."""

    system: str
    seed: int
    config: dict[str, Any]
    meta: dict[str, Any]
    epochs: list[dict[str, Any]]
    events: list[dict[str, Any]]
    evaluation: list[dict[str, Any]]


@dataclass
class Experiment:
    """Every finished run of an experiment folder, by system."""

    folder: Path
    scenario: Scenario
    runs: dict[str, list[RunData]] = field(default_factory=dict)
    unfinished: list[str] = field(default_factory=list)

    @property
    def systems(self) -> list[str]:
        return list(self.runs)


def _read(path: Path) -> list[dict[str, Any]]:
    return pq.read_table(path).to_pylist()


def load_experiment(folder: Path) -> Experiment:
    """Load the finished runs under ``folder/runs`` (a run is finished once its meta.json exists)."""
    runs_dir = folder / "runs"
    if not runs_dir.is_dir():
        raise FileNotFoundError(f"{folder}: no runs/ folder; is this an hgrail experiment folder?")
    experiment: Experiment | None = None
    for system_dir in sorted(p for p in runs_dir.iterdir() if p.is_dir()):
        for run_dir in sorted(system_dir.glob("seed_*"), key=lambda p: int(p.name.split("_")[1])):
            if not (run_dir / "meta.json").exists():
                if experiment is not None:
                    experiment.unfinished.append(f"{system_dir.name}/{run_dir.name}")
                continue
            config = json.loads((run_dir / "config.json").read_text())
            if experiment is None:  # the run folder's own copy of the scenario, when it has one
                copy = run_dir / "scenario.toml"
                scenario = (parse_scenario(copy.read_text(), str(copy)) if copy.exists()
                            else load_scenario(config["scenario"]))
                experiment = Experiment(folder, scenario)
            data = RunData(system_dir.name, config["seed"], config, json.loads((run_dir / "meta.json").read_text()),
                           _read(run_dir / "epochs.parquet"), _read(run_dir / "events.parquet"),
                           _read(run_dir / "evaluation.parquet"))
            experiment.runs.setdefault(system_dir.name, []).append(data)
    if experiment is None:
        raise FileNotFoundError(f"{folder}: no finished run yet; run `hgrail reproduce` or `hgrail resume` first")
    order = {"hgrail": 0, "s-gd": 1, "rnd-gd": 2}
    experiment.runs = dict(sorted(experiment.runs.items(), key=lambda kv: (order.get(kv[0], 9), kv[0])))
    return experiment
