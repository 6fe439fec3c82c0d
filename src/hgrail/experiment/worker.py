"""The body of a worker: one run started, or resumed from its checkpoint, and carried to its end.

Every backend (:mod:`~hgrail.experiment.backends`) and the runs on a robot cell call :func:`execute`;
what it computes depends on none of them.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from ..config import ExperimentConfig
from .checkpoint import load_checkpoint, save_checkpoint
from .driver import Run, RunObserver, run_to_end
from .layout import CHECKPOINT_FILE, CONFIG_FILE, LIVE_FILE, has_ended
from .live import LiveLog
from .storage import config_text, write_run

__all__ = ["is_finished", "execute", "execute_with_tensorboard"]


def is_finished(folder: Path, config: ExperimentConfig) -> bool:
    """A run is finished when its meta.json (written last) exists beside its own config."""
    try:
        return has_ended(folder) and (folder / CONFIG_FILE).read_text() == config_text(config)
    except OSError:
        return False


def execute(config: ExperimentConfig, folder: Path, checkpoint_every: int, progress: Any = None,
            key: Any = None, tensorboard: bool = False, robot: str | None = None) -> str:
    """Run (or resume) one run to its end; return ``"ran"``, ``"resumed"`` or ``"skipped"`` (finished before).

    ``progress`` (a queue) receives ``(key, Run.progress())`` at most twice a second. The run's live file
    (:mod:`~hgrail.experiment.live`) gets a line per epoch and per evaluation as they happen, and with
    ``tensorboard`` its folder gets TensorBoard event files. With a ``robot`` file the run drives that
    cell; a safety stop leaves the last checkpoint as it is and propagates.
    """
    if is_finished(folder, config):
        return "skipped"
    folder.mkdir(parents=True, exist_ok=True)
    checkpoint = folder / CHECKPOINT_FILE
    run = load_checkpoint(checkpoint, config) if checkpoint.exists() else Run(config, robot)
    try:
        return _advance(run, folder, checkpoint, checkpoint_every, progress, key, tensorboard)
    finally:
        if robot is not None:
            run.env.close()


def _advance(run: Run, folder: Path, checkpoint: Path, checkpoint_every: int, progress: Any, key: Any,
             tensorboard: bool) -> str:
    config = run.config
    resumed = run.epoch > 0
    observers: list[RunObserver] = [LiveLog(folder / LIVE_FILE, run), _Checkpoints(checkpoint, checkpoint_every)]
    if tensorboard:
        from .tensorboard import TensorBoardLog

        observers.append(TensorBoardLog(folder, run))
    if progress is not None:  # at once: the backend learns that this run has started
        progress.put((key, run.progress()))
        observers.append(_Progress(progress, key))
    run_to_end(run, observers=observers)
    write_run(folder, config, run.result, run.scenario.text)
    checkpoint.unlink(missing_ok=True)
    return "resumed" if resumed else "ran"


def execute_with_tensorboard(config: ExperimentConfig, folder: Path, checkpoint_every: int, progress: Any = None,
                             key: Any = None) -> str:
    """:func:`execute` with TensorBoard event files: a plain function, as Ray's tasks must be."""
    return execute(config, folder, checkpoint_every, progress, key, tensorboard=True)


class _Checkpoints:
    """Save the run every ``every`` epochs (not at its end: the run folder is written then)."""

    def __init__(self, path: Path, every: int) -> None:
        self.path, self.every = path, every

    def observe(self, run: Run) -> None:
        if run.epoch % self.every == 0 and not run.done:
            save_checkpoint(self.path, run)

    def close(self, run: Run) -> None:
        pass


class _Progress:
    """Send ``(key, run.progress())`` to the backend's queue at most twice a second."""

    def __init__(self, queue: Any, key: Any) -> None:
        self.queue, self.key, self.last_sent = queue, key, time.monotonic()

    def observe(self, run: Run) -> None:
        if time.monotonic() - self.last_sent > 0.5:
            self.last_sent = time.monotonic()
            self.queue.put((self.key, run.progress()))

    def close(self, run: Run) -> None:
        pass
