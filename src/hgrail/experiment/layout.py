"""Where everything lives in an experiment folder (SPEC §7): the only module that knows the names.

    DIR/experiment.json                    the plan of ``hgrail reproduce`` (checked on every re-run)
    DIR/sweep.json                         the plan of a sweep; its cells DIR/<scenario>/<grid point>/
                                           (named by :mod:`~hgrail.experiment.sweep`) are experiment folders
    DIR/runs/<system>/seed_<k>/            one run folder each:
        config.json  scenario.toml  epochs.parquet  events.parquet  evaluation.parquet
        meta.json                          written last: the mark of a finished run
        live.jsonl                         one line per epoch and evaluation, while the run runs
        checkpoint.pkl                     while the run is unfinished
    DIR/report/                            written by ``hgrail report``

A lone ``hgrail run`` folder is one run folder. Writing stays with :mod:`~hgrail.experiment.storage`; the
reads that several modules share (which runs there are, a run's config and scenario) are here.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..config import ExperimentConfig
from ..scenarios import Scenario, load_scenario
from ..scenarios.schema import parse_scenario

__all__ = ["ExperimentError", "PLAN_FILE", "SWEEP_FILE", "RUNS", "CONFIG_FILE", "META_FILE", "SCENARIO_COPY",
           "CHECKPOINT_FILE", "LIVE_FILE", "REPORT_DIR", "run_folder", "run_name", "run_folders", "table_file",
           "has_ended", "read_config", "run_scenario"]

PLAN_FILE = "experiment.json"
SWEEP_FILE = "sweep.json"
RUNS = "runs"
CONFIG_FILE = "config.json"
META_FILE = "meta.json"
SCENARIO_COPY = "scenario.toml"
CHECKPOINT_FILE = "checkpoint.pkl"
LIVE_FILE = "live.jsonl"
REPORT_DIR = "report"


class ExperimentError(RuntimeError):
    """An experiment folder or plan that cannot be used (one-line message)."""


def run_folder(out: Path, config: ExperimentConfig) -> Path:
    """Where the run of ``config`` lives inside experiment folder ``out``."""
    return out / RUNS / config.system / f"seed_{config.seed}"


def run_name(out: Path, folder: Path) -> str:
    """A run folder inside ``out`` named without its ``runs/`` level: ``hgrail/seed_0``, ``<cell>/hgrail/seed_0``."""
    parts = folder.relative_to(out).parts
    if len(parts) >= 3 and parts[-3] == RUNS:
        parts = parts[:-3] + parts[-2:]
    return "/".join(parts)


def run_folders(out: Path) -> list[tuple[str, Path]]:
    """``(system, run folder)`` of every run folder present under ``out``, by system name, then seed."""
    runs = out / RUNS
    if not runs.is_dir():
        raise FileNotFoundError(f"{out}: no {RUNS}/ folder; is this an hgrail experiment folder?")
    return [(system.name, folder) for system in sorted(p for p in runs.iterdir() if p.is_dir())
            for folder in sorted(system.glob("seed_*"), key=lambda p: int(p.name.split("_")[1]))]


def table_file(folder: Path, table: str) -> Path:
    """The Parquet file of one of a run's tables (``epochs``, ``events``, ``evaluation``)."""
    return folder / f"{table}.parquet"


def has_ended(folder: Path) -> bool:
    """Whether the run folder holds a finished run (its meta.json exists: it is written last)."""
    return (folder / META_FILE).exists()


def read_config(folder: Path) -> dict[str, Any]:
    """A run folder's config.json as written (``OSError`` or ``ValueError`` when missing or broken)."""
    return json.loads((folder / CONFIG_FILE).read_text())


def run_scenario(folder: Path, name: str) -> Scenario:
    """The scenario a run folder was run on: its own copy when it has one (older folders: by ``name``)."""
    copy = folder / SCENARIO_COPY
    return parse_scenario(copy.read_text(), str(copy)) if copy.exists() else load_scenario(name)
