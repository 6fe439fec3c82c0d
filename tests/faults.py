"""Fault injection for the backend tests (a helper module, not a test file): a worker task that is
killed with SIGKILL once, part-way through its run, right after a checkpoint."""

from __future__ import annotations

import os
import signal
from pathlib import Path

from hgrail.config import ExperimentConfig
from hgrail.experiment.checkpoint import save_checkpoint
from hgrail.experiment.driver import Run
from hgrail.experiment.worker import execute

KILL_AT_EPOCH = 10


def killed_once(config: ExperimentConfig, folder: Path, checkpoint_every: int, progress=None, key=None) -> str:
    """The first call checkpoints at epoch KILL_AT_EPOCH and dies; later calls resume normally."""
    marker = folder.with_name(folder.name + ".killed")
    if not marker.exists():
        folder.mkdir(parents=True, exist_ok=True)
        run = Run(config)
        if progress is not None:  # as execute does: the backend learns that the run started
            progress.put((key, run.progress()))
        while run.epoch < KILL_AT_EPOCH:
            run.step()
        save_checkpoint(folder / "checkpoint.pkl", run)
        marker.touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return execute(config, folder, checkpoint_every, progress, key)
