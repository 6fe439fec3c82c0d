"""Checkpoints of a run: the whole :class:`~hgrail.experiment.driver.Run` (every component, every random
generator, the env's exact state), written atomically, refused when corrupt or from another config.

Checkpoints are pickles: load only the ones your own runs wrote.
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path

from .. import __version__
from ..config import ExperimentConfig
from .driver import Run
from .storage import atomic_write

__all__ = ["CheckpointError", "save_checkpoint", "load_checkpoint"]

_MAGIC = "hgrail-checkpoint-1"


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be used for this run."""


def save_checkpoint(path: Path, run: Run) -> None:
    """Write ``run`` to ``path`` atomically (a crash leaves the previous checkpoint intact)."""
    payload = {"magic": _MAGIC, "version": __version__, "config": run.config.to_json(), "run": run}

    def dump(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            pickle.dump(payload, f, protocol=pickle.HIGHEST_PROTOCOL)
            f.flush()
            os.fsync(f.fileno())  # on disk before the rename: a crash never leaves a renamed empty file

    atomic_write(path, dump)


def load_checkpoint(path: Path, config: ExperimentConfig) -> Run:
    """The run stored at ``path``; refuses a corrupt file, another version or another configuration."""
    try:
        with open(path, "rb") as f:
            payload = pickle.load(f)
    except Exception as err:  # any unpickling failure means the file is unusable
        raise CheckpointError(f"{path}: corrupt checkpoint ({type(err).__name__}); delete it to restart "
                              "this run from scratch") from None
    if not isinstance(payload, dict) or payload.get("magic") != _MAGIC:
        raise CheckpointError(f"{path}: not an hgrail checkpoint; delete it to restart this run")
    if payload["version"] != __version__:
        raise CheckpointError(f"{path}: written by hgrail {payload['version']}, this is {__version__}; "
                              "resume with that version or delete the checkpoint")
    if payload["config"] != config.to_json():
        raise CheckpointError(f"{path}: checkpoint of another configuration; use the original options "
                              "or another --out")
    return payload["run"]
