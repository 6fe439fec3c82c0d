"""The run folder (SPEC §7): ``config.json``, ``meta.json`` and the three Parquet tables.

Files are written to a temporary name and renamed, so a folder never holds a half-written table.
"""

from __future__ import annotations

import json
import os
import platform
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..config import ExperimentConfig
from .driver import RunResult
from .layout import CONFIG_FILE, META_FILE, SCENARIO_COPY, table_file

__all__ = ["write_run", "config_text", "atomic_write", "make_writable_folder", "TABLES"]

TABLES = {
    "epochs": ["epoch", "phase", "motivation", "goal", "start_state", "trials", "success", "steps", "discovered",
               "temperature"],
    "events": ["epoch", "kind", "goal", "ground_truth", "motivation", "phase", "detail"],
    "evaluation": ["epoch", "phase", "goal", "agent_goal", "score"],
}


def make_writable_folder(out: Path) -> None:
    """Create ``out`` (and its parents) and check that files can be written in it; ``OSError`` if not.

    Called before a run computes anything, so that a bad ``--out`` fails at once, not after hours."""
    out.mkdir(parents=True, exist_ok=True)
    probe = out / ".write-test"  # a folder kept from an earlier run may have become read-only
    probe.write_text("")
    probe.unlink()


def atomic_write(path: Path, write) -> None:
    """Write through ``write(tmp_path)``, then rename: readers never see a half-written file."""
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)


def write_table(path: Path, rows: list[dict[str, Any]], columns: list[str]) -> None:
    """One Parquet table; columns in a fixed order, so equal rows give equal bytes."""
    table = pa.table({c: [r[c] for r in rows] for c in columns}) if rows else pa.table({c: [] for c in columns})
    atomic_write(path, lambda p: pq.write_table(table, p, compression="zstd"))


def config_text(config: ExperimentConfig) -> str:
    """The text of a run folder's config.json."""
    return config.to_json() + "\n"


def write_run(out: Path, config: ExperimentConfig, result: RunResult, scenario_text: str = "") -> None:
    """Write the run folder ``out`` (created if needed); ``meta.json`` last, as the mark of a finished run."""
    from .. import __version__

    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / CONFIG_FILE, lambda p: p.write_text(config_text(config)))
    if scenario_text:  # the report then needs nothing outside the run folder
        atomic_write(out / SCENARIO_COPY, lambda p: p.write_text(scenario_text))
    for name, columns in TABLES.items():
        write_table(table_file(out, name), getattr(result, name), columns)
    meta = {
        "hgrail": __version__, "python": sys.version.split()[0], "numpy": np.__version__,
        "pyarrow": pa.__version__, "platform": platform.platform(), "seed": config.seed,
        "wall_time_s": round(result.wall_time, 3), "env_steps": result.env_steps,
        "eval_steps": result.eval_steps, "world_model": result.world_model,
        "goal_map": {str(k): v for k, v in sorted(result.goal_map.items())},
    }
    atomic_write(out / META_FILE, lambda p: p.write_text(json.dumps(meta, indent=2) + "\n"))
