"""Reading an experiment folder into arrays: the only I/O of the report besides writing its files."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq

from ..experiment.layout import META_FILE, has_ended, read_config, run_folders, run_name, run_scenario, table_file
from ..experiment.storage import TABLES
from ..scenarios import Scenario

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
    """Load the finished runs of experiment folder ``folder`` (a run is finished once its meta.json exists)."""
    experiment: Experiment | None = None
    for system, run_dir in run_folders(folder):
        if not has_ended(run_dir):
            if experiment is not None:
                experiment.unfinished.append(run_name(folder, run_dir))
            continue
        config = read_config(run_dir)
        if experiment is None:
            experiment = Experiment(folder, run_scenario(run_dir, config["scenario"]))
        data = RunData(system, config["seed"], config, json.loads((run_dir / META_FILE).read_text()),
                       **{table: _read(table_file(run_dir, table)) for table in TABLES})
        experiment.runs.setdefault(system, []).append(data)
    if experiment is None:
        raise FileNotFoundError(f"{folder}: no finished run yet; run `hgrail reproduce` or `hgrail resume` first")
    order = {"hgrail": 0, "s-gd": 1, "rnd-gd": 2}
    experiment.runs = dict(sorted(experiment.runs.items(), key=lambda kv: (order.get(kv[0], 9), kv[0])))
    return experiment
