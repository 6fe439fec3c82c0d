"""TensorBoard event files of a run (``--tensorboard``; the optional extra ``hgrail[tensorboard]``).

A side output, like the live file: it reads what the run recorded (:class:`~hgrail.experiment.live.RunRecords`)
and never changes what the run computes. Events go to ``<run folder>/tensorboard/``, the step is the epoch.
Tags, namespaced by component as in SB3 and CleanRL::

    competence/<goal>                      test score of each ground-truth goal, at every evaluation
    competence/mean                        competence over the discoverable goals (paper Fig. 3a)
    goal_discovery/found                   ground-truth goals discovered so far
    goal_discovery/goals                   goals in the agent's Goal Representation Map
    motivation_selector/discovery_share    share of discovery epochs over the last 50 epochs
    subgoal_selector/temperature           the Sub-Goal Selector's temperature, in competence epochs

A run resumed from a checkpoint purges the events of the epochs it computes again (``purge_step``); a run
started again from epoch 0 purges them all.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path

from .driver import Run
from .layout import ExperimentError
from .live import RunRecords

__all__ = ["TENSORBOARD_DIR", "TensorBoardLog", "require_tensorboard"]

TENSORBOARD_DIR = "tensorboard"
SHARE_WINDOW = 50  #: epochs, as in the progress line


def require_tensorboard():
    """tensorboardX's ``SummaryWriter``, or a one-line error naming the extra to install."""
    try:
        from tensorboardX import SummaryWriter
    except ImportError:
        raise ExperimentError("--tensorboard needs tensorboardX: pip install 'hgrail[tensorboard]'") from None
    return SummaryWriter


class TensorBoardLog:
    """Writes the scalars of every new epoch and evaluation of a run (an observer of the run)."""

    def __init__(self, folder: Path, run: Run) -> None:
        writer = require_tensorboard()
        # purge_step: TensorBoard drops the older events from this epoch on (a resumed or a replaced run)
        self.writer = writer(logdir=str(folder / TENSORBOARD_DIR), purge_step=run.epoch, flush_secs=10)
        self.records = RunRecords(run)
        self.motivations = deque((r["motivation"] for r in run.result.epochs[-SHARE_WINDOW:]), maxlen=SHARE_WINDOW)
        if run.epoch == 0:
            self.writer.add_text("config", f"```\n{run.config.to_json()}\n```", 0)

    def observe(self, run: Run) -> None:
        scalar = self.writer.add_scalar
        for r in self.records.new(run):
            step = r["epoch"]
            if r["kind"] == "evaluation":
                for goal, score in r["scores"].items():
                    scalar(f"competence/{goal}", score, step)
                scalar("competence/mean", r["competence"], step)
                continue
            self.motivations.append(r["motivation"])
            scalar("goal_discovery/found", r["found"], step)
            scalar("goal_discovery/goals", r["goals"], step)
            scalar("motivation_selector/discovery_share",
                   sum(m == "discovery" for m in self.motivations) / len(self.motivations), step)
            if r["temperature"] is not None:
                scalar("subgoal_selector/temperature", r["temperature"], step)

    def close(self, run: Run) -> None:
        self.writer.close()
